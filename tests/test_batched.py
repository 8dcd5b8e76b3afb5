"""The batched simulator and env against N single helicopters: same seeds, same trajectories."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

import aero
import heli_mj
from heli_mj import Physics
from heli_mj.batched import OBSERVATION_KEYS, BatchedHelicopter, BatchedHoverEnv

SEEDS = [0, 1, 2, 3]
TIME_LIMIT_S = 0.9  # 30 control steps: several truncations within the run
STEPS = 150
EXPLICIT_RESET = (70, 2)  # (step, env): a reset of an env that is not done
TOL = 1e-9


def _actions(rng: np.random.Generator) -> np.ndarray:
    """Pseudo-random actions for 4 envs; env 1 holds full lateral cyclic and crashes, env 3 is clipped."""
    actions = rng.uniform(-0.4, 0.4, (4, 4))
    actions[1] = (0.0, 1.0, 0.0, 0.0)
    actions[3] *= 4.0
    return actions


def _assert_observations(td, timesteps, where: str) -> None:
    for i, ts in enumerate(timesteps):
        for key in OBSERVATION_KEYS:
            np.testing.assert_allclose(
                td[key][i].numpy(), ts.observation[key], rtol=0, atol=TOL, err_msg=f"{where}: env {i} {key}"
            )


@pytest.mark.parametrize("task", ["hover_wind", "hover"])
def test_batched_env_matches_single_envs(task: str) -> None:
    benv = BatchedHoverEnv(task, seeds=SEEDS, time_limit=TIME_LIMIT_S)
    singles = [heli_mj.load(task, task_kwargs={"random": s, "time_limit": TIME_LIMIT_S}) for s in SEEDS]
    timesteps = [env.reset() for env in singles]
    td = benv.reset()
    _assert_observations(td, timesteps, "reset")
    rng = np.random.default_rng(7)
    ends = {"terminated": 0, "truncated": 0}
    for step in range(STEPS):
        actions = _actions(rng)
        td["action"] = torch.from_numpy(actions)
        out, td = benv.step_and_maybe_reset(td)
        timesteps = [env.step(a) for env, a in zip(singles, actions, strict=True)]
        nxt = out["next"]
        _assert_observations(nxt, timesteps, f"step {step}")
        for i, ts in enumerate(timesteps):
            assert nxt["reward"][i].item() == pytest.approx(ts.reward, rel=0, abs=TOL), (step, i)
            terminated, truncated = ts.last() and ts.discount == 0.0, ts.last() and ts.discount == 1.0
            assert bool(nxt["done"][i]) == ts.last(), (step, i)
            assert bool(nxt["terminated"][i]) == terminated, (step, i)
            assert bool(nxt["truncated"][i]) == truncated, (step, i)
            ends["terminated"] += terminated
            ends["truncated"] += truncated
            if ts.last():  # step_and_maybe_reset has reset this env
                timesteps[i] = singles[i].reset()
        if step == EXPLICIT_RESET[0]:
            mask = torch.zeros(4, 1, dtype=torch.bool)
            mask[EXPLICIT_RESET[1]] = True
            td = benv.reset(td.set("_reset", mask))
            timesteps[EXPLICIT_RESET[1]] = singles[EXPLICIT_RESET[1]].reset()
        _assert_observations(td, timesteps, f"after step {step}")
    assert ends["terminated"] >= 2 and ends["truncated"] >= 4, ends


def test_check_env_specs() -> None:
    env = BatchedHoverEnv("hover_wind", seeds=3, n=5)
    check_env_specs(env, seed=0)
    assert env.seeds == [0, 1, 2, 3, 4]
    assert env.batch_size == torch.Size([5])
    assert env.action_spec.shape == (5, 4) and env.reward_spec.shape == (5, 1)
    rollout = env.rollout(5, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([5, 5])


def test_seeds_reproduce_and_partial_reset_touches_only_the_masked_envs() -> None:
    a = BatchedHoverEnv("hover_wind", seeds=[5, 6, 7])
    b = BatchedHoverEnv("hover_wind", seeds=5, n=3)
    ta, tb = a.reset(), b.reset()
    for _ in range(3):
        ta["action"] = tb["action"] = torch.full((3, 4), 0.1, dtype=torch.float64)
        ta, tb = a.step(ta)["next"], b.step(tb)["next"]
        assert torch.equal(ta["position_error"], tb["position_error"])
    before = ta["velocity_body"].clone()
    mask = torch.tensor([[False], [True], [False]])
    after = a.reset(ta.set("_reset", mask))
    assert torch.equal(after["velocity_body"][[0, 2]], before[[0, 2]])
    assert torch.equal(after["controls"][1], torch.from_numpy(a.u_trim))


def test_bad_actions_raise_and_out_of_range_is_clipped() -> None:
    env = BatchedHoverEnv("hover", seeds=SEEDS)
    td = env.reset()
    nan, inf = np.zeros((4, 4)), np.zeros((4, 4))
    nan[2, 1], inf[0, 3] = np.nan, -np.inf
    for bad in (nan, inf, np.zeros((4, 3)), np.zeros((4, 5))):
        with pytest.raises(ValueError, match="action"):
            env.step(td.clone().set("action", torch.from_numpy(bad)))
    big = np.tile([3.0, -5.0, 0.5, 20.0], (4, 1))
    out = {}
    for name, action in (("big", big), ("clipped", np.clip(big, -1.0, 1.0))):
        fresh = BatchedHoverEnv("hover", seeds=SEEDS)
        out[name] = fresh.step(fresh.reset().set("action", torch.from_numpy(action)))["next"]
    for key in OBSERVATION_KEYS:
        assert torch.equal(out["big"][key], out["clipped"][key]), key


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"task": "track"}, "tasks"),
    ({"action_mode": "gains"}, "direct"),
    ({"reward": "tolerance"}, "rewards"),
    ({"seeds": 0}, "give n"),
])  # fmt: skip
def test_unsupported_options_raise(kwargs: dict, message: str) -> None:
    kwargs = {"seeds": [0, 1], **kwargs}
    with pytest.raises(ValueError, match=message):
        BatchedHoverEnv(**kwargs)


def test_batched_physics_matches_single_hosts() -> None:
    """Three helicopters from different perturbed states, controls and winds, 200 physics steps."""
    x_trim, u_trim = aero.hover_trim()
    rng = np.random.default_rng(3)
    n = 3
    states = np.tile(x_trim, (n, 1))
    states[:, :12] += 0.3 * rng.standard_normal((n, 12))
    states[:, 12:] += 0.02 * rng.standard_normal((n, 4))
    controls = u_trim + 0.05 * rng.standard_normal((n, 4))
    winds = rng.standard_normal((n, 3))
    batched = BatchedHelicopter(n)
    batched.set_state(None, states)
    batched.set_controls(controls)
    batched.set_wind_ned(winds)
    hosts = [Physics.from_scene() for _ in range(n)]
    for host, x, u, w in zip(hosts, states, controls, winds, strict=True):
        host.set_state(x)
        host.set_controls(u)
        host.set_wind_ned(w)
    np.testing.assert_allclose(batched.state(), [h.state() for h in hosts], rtol=0, atol=1e-12)
    for k in range(20):
        batched.step(10)
        for host in hosts:
            host.step(10)
        expected = np.array([h.state() for h in hosts])
        np.testing.assert_allclose(batched.state(), expected, rtol=0, atol=1e-12, err_msg=f"after {k}")
    assert not np.allclose(expected[:, 9:12], states[:, 9:12], atol=0.05)  # they did move
    np.testing.assert_allclose(batched.controls(), [h.controls() for h in hosts], rtol=0, atol=0)
    np.testing.assert_allclose(batched.wind_ned(), winds, rtol=0, atol=0)
    assert not batched.warnings().any()


def test_blown_up_helicopter_is_flagged_without_touching_the_others() -> None:
    x_trim, u_trim = aero.hover_trim()
    batched = BatchedHelicopter(20)
    batched.set_state(None, x_trim)
    batched.set_controls(u_trim)
    batched._flap[0, 4] = np.nan  # a non-finite flapping state makes a non-finite wrench
    batched.step(10)
    flagged = batched.warnings()
    assert flagged[4] and flagged.sum() == 1
    assert np.all(np.isfinite(np.delete(batched.state(), 4, axis=0)))
