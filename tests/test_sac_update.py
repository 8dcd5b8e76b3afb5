"""The pieces of the SAC update that replace TorchRL's slower defaults keep its values (agents.sac.sac)."""

import pytest
import torch

from agents.sac import sac
from agents.sac.config import preset_config


@pytest.fixture(scope="module")
def minute():
    torch.manual_seed(0)
    cfg = preset_config("minute", envs=1, nominal_envs=0)
    env = sac.make_environment(cfg, seed=0)
    actor, qvalue, _ = sac.make_agent(cfg, env)
    return cfg, env, actor, qvalue


def _targets(loss) -> dict:
    return {k: v.clone() for k, v in loss.target_qvalue_network_params.items(True, True)}


def test_foreach_soft_update_gives_torchrl_soft_update_values(minute):
    cfg, _, actor, qvalue = minute
    loss, foreach = sac.make_loss(cfg, actor, qvalue)
    reference = sac.SoftUpdate(loss, tau=cfg.tau)
    with torch.no_grad():  # the critics move away from their targets, as after an update
        for p in loss.qvalue_network_params.values(True, True):
            p.add_(torch.randn_like(p))
    before = _targets(loss)
    reference.step()
    want = _targets(loss)
    with torch.no_grad():
        for k, v in loss.target_qvalue_network_params.items(True, True):
            v.copy_(before[k])
    foreach.step()
    foreach.step()  # the second step goes through the cached pairs
    got_once_more = _targets(loss)
    with torch.no_grad():
        for k, v in loss.target_qvalue_network_params.items(True, True):
            v.copy_(before[k])
    foreach.step()
    got = _targets(loss)
    assert len(want) == 6  # three layers, weight and bias each (the two critics stacked in each tensor)
    assert all(not torch.equal(want[k], before[k]) for k in want)
    assert all(torch.equal(got[k], want[k]) for k in want)
    assert all(not torch.equal(got_once_more[k], got[k]) for k in want)  # the cached pairs are the live ones


def test_adam_is_fused():
    opt = sac.adam([torch.nn.Parameter(torch.zeros(3))], 1e-3)
    assert opt.param_groups[0]["fused"] is True


def test_sample_batches_draws_one_phase_at_once(minute):
    cfg, env, _, _ = minute
    replay = sac.make_replay_buffer(cfg)
    replay.extend(env.rollout(50, break_when_any_done=False).reshape(-1))
    batches = list(sac.sample_batches(replay, cfg, 3))
    assert len(batches) == 3
    assert all(b.batch_size == torch.Size([cfg.batch_size]) for b in batches)
    keys = set(replay[:1].keys(True, True))
    assert all(set(b.keys(True, True)) >= keys for b in batches)
    assert not torch.equal(batches[0]["observation"], batches[1]["observation"])


def test_sample_batches_bounds_each_call(minute, monkeypatch):
    """A phase of more than SAMPLE_FRAMES frames is drawn in several calls, each at most that many."""
    cfg, env, _, _ = minute
    replay = sac.make_replay_buffer(cfg)
    replay.extend(env.rollout(50, break_when_any_done=False).reshape(-1))
    monkeypatch.setattr(sac.preflight, "SAMPLE_FRAMES", 3 * cfg.batch_size)
    calls = []
    sample = replay.sample
    monkeypatch.setattr(replay, "sample", lambda n: calls.append(n) or sample(n))
    batches = list(sac.sample_batches(replay, cfg, 7))
    assert len(batches) == 7 and calls == [3 * cfg.batch_size, 3 * cfg.batch_size, cfg.batch_size]
