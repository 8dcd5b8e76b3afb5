"""The batched simulator and env against N single helicopters: same seeds, same trajectories."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

import aero
import heli_mj
from aero.state import FLAPPING, POSITION_NED, RIGID_BODY
from agents.sac.torchrl_env import BatchedHelicopterEnv
from heli_mj import Physics, rules
from heli_mj.batched import BatchedHelicopter
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.tasks import TASKS
from heli_mj.wind import WIND_MODELS

SEEDS = [0, 1]
TIME_LIMIT_S = 0.9  # 30 control steps: several truncations within the run
STEPS = 65
EXPLICIT_RESET = (30, 0)  # (step, env): a reset of an env that is not done
TOL = 1e-9


def _actions(rng: np.random.Generator, size: int) -> np.ndarray:
    """Pseudo-random actions for 2 envs; env 1 pushes hard (clipped from beyond [-1, 1]) and crashes."""
    actions = rng.uniform(-0.4, 0.4, (2, size))
    actions[1] = 4.0  # full collective, cyclic and pedal (direct), or every gain at its largest (gains)
    return actions


def _assert_close(batched, singles, where: str) -> None:
    """Batched values (N, ...) against the single envs' (one per env) to TOL absolute, NaN failing: one
    comparison for all envs (numpy.testing's per-value assertions were a third of this module's time)."""
    error = np.abs(np.asarray(batched, dtype=float) - np.asarray(singles, dtype=float))
    bad = ~(error <= TOL)
    assert not bad.any(), (
        f"{where}: envs {sorted(set(np.nonzero(bad)[0].tolist()))} differ by {np.nanmax(error):.3g}"
    )


def _assert_observations(obs: dict, timesteps, where: str) -> None:
    assert list(obs) == list(timesteps[0].observation), where
    for key in obs:
        _assert_close(obs[key], [ts.observation[key] for ts in timesteps], f"{where}: {key}")


REALISM = {  # the models between the helicopter and the controller (heli_mj.actuators, sensors, airframe)
    "ideal": {},
    "servo": {"actuators": "servo"},
    "sensors": {"sensors": "typical"},
    "airframe": {"airframe_spread": 0.2},
    "all": {"actuators": "servo", "sensors": "typical", "airframe_spread": 0.2, "wind": "gusty"},
}
WINDS = [*WIND_MODELS, None]  # None: the task's own
TRIPLES = list(itertools.product(TASKS, rules.ACTION_MODES, rules.REWARDS))
CASES = [  # every task x action mode x reward, each in two winds, with drawn starts; fixed starts; realism
    *((*triple, WINDS[(i + shift) % len(WINDS)], "drawn", "ideal") for i, triple in enumerate(TRIPLES)
      for shift in (0, 3)),
    *itertools.product(TASKS, rules.ACTION_MODES, ["tolerance"], [None], ["fixed"], ["ideal"]),
    *itertools.product(TASKS, rules.ACTION_MODES, ["tolerance"], [None], ["drawn"], list(REALISM)[1:]),
]  # fmt: skip
"""The two winds of each triple are chosen so that every wind meets every task, every action mode and every
reward (test_the_cases_meet_every_wind_with_every_setting): each setting's batched rule against every other's,
in 48 cases instead of the 168 of the whole product (the settings are separate rules, heli_mj/rules.py)."""


def test_the_cases_meet_every_wind_with_every_setting() -> None:
    drawn = [case for case in CASES if case[4:] == ("drawn", "ideal")]
    assert {case[:3] for case in drawn} == set(TRIPLES)
    for k, values in enumerate((TASKS, rules.ACTION_MODES, rules.REWARDS)):
        assert {(case[k], case[3]) for case in drawn} == set(itertools.product(values, WINDS)), k


@pytest.mark.parametrize(("task", "action_mode", "reward", "wind", "start", "realism"), CASES)
def test_batched_env_matches_single_envs(task, action_mode, reward, wind, start, realism) -> None:
    """Every task x action mode x reward x wind model (None: the task's own), drawn and fixed starts, and
    servos, sensors and airframe variation: observations, rewards, reward terms, terminations and
    truncations to 1e-9, through crashes, time limits and a partial reset of an env that is not done."""
    options = {"action_mode": action_mode, "reward": reward, **REALISM[realism]}
    if wind is not None:
        options["wind"] = wind
    starts = np.array([[0.0, 0.0, 1.0], [1.0, -1.0, 0.0]]) if start == "fixed" else None
    benv = BatchedEnvironment(task, seeds=SEEDS, time_limit=TIME_LIMIT_S, start=starts, **options)
    singles = [
        heli_mj.load(
            task,
            task_kwargs={
                "random": s,
                "time_limit": TIME_LIMIT_S,
                **options,
                **({"start": starts[i]} if starts is not None else {}),
            },
        )
        for i, s in enumerate(SEEDS)
    ]
    timesteps = [env.reset() for env in singles]
    _assert_observations(benv.reset(), timesteps, "reset")
    rng = np.random.default_rng(7)
    ends = {"terminated": 0, "truncated": 0}
    for step in range(STEPS):
        actions = _actions(rng, benv.action_size)
        out = benv.step(actions)
        timesteps = [env.step(a) for env, a in zip(singles, actions, strict=True)]
        _assert_observations(out.observation, timesteps, f"step {step}")
        _assert_close(out.reward, [ts.reward for ts in timesteps], f"step {step}: reward")
        for name in singles[0].task.reward_terms:
            terms = [env.task.reward_terms[name] for env in singles]
            _assert_close(out.reward_terms[name], terms, f"step {step}: {name}")
        for i, ts in enumerate(timesteps):
            terminated, truncated = ts.last() and ts.discount == 0.0, ts.last() and ts.discount == 1.0
            assert bool(out.terminated[i]) == terminated, (step, i)
            assert bool(out.truncated[i]) == truncated, (step, i)
            ends["terminated"] += terminated
            ends["truncated"] += truncated
        done = np.flatnonzero(out.terminated | out.truncated)
        if step == EXPLICIT_RESET[0]:
            done = np.union1d(done, [EXPLICIT_RESET[1]])
        for i in done:
            timesteps[i] = singles[i].reset()
        _assert_observations(benv.reset(done), timesteps, f"after step {step}")
    assert ends["terminated"] >= 1 and sum(ends.values()) >= 2, ends


def test_torchrl_env_matches_single_envs_through_step_and_maybe_reset() -> None:
    """The TorchRL wrapper's tensors are the batched environment's, auto-reset included."""
    task, kwargs = "track", {"action_mode": "gains", "reward": "shaped"}
    env = BatchedHelicopterEnv(task, seeds=SEEDS, time_limit=TIME_LIMIT_S, **kwargs)
    singles = [
        heli_mj.load(task, task_kwargs={"random": s, "time_limit": TIME_LIMIT_S, **kwargs}) for s in SEEDS
    ]
    timesteps = [s.reset() for s in singles]
    td = env.reset()
    _assert_observations({k: td[k].numpy() for k in timesteps[0].observation}, timesteps, "reset")
    rng = np.random.default_rng(1)
    for step in range(45):
        actions = _actions(rng, 12)
        td["action"] = torch.from_numpy(actions)
        out, td = env.step_and_maybe_reset(td)
        timesteps = [s.step(a) for s, a in zip(singles, actions, strict=True)]
        nxt = out["next"]
        for i, ts in enumerate(timesteps):
            assert nxt["reward"][i].item() == pytest.approx(ts.reward, rel=0, abs=TOL), (step, i)
            assert bool(nxt["done"][i]) == ts.last(), (step, i)
            if ts.last():
                timesteps[i] = singles[i].reset()
        _assert_observations({k: td[k].numpy() for k in timesteps[0].observation}, timesteps, f"after {step}")


@pytest.mark.parametrize("task", list(TASKS))
def test_check_env_specs(task: str) -> None:
    env = BatchedHelicopterEnv(task, seeds=3, n=5, action_mode="gains" if task == "recover" else "direct")
    check_env_specs(env, seed=0)
    assert env.seeds == [0, 1, 2, 3, 4]
    assert env.batch_size == torch.Size([5])
    assert env.reward_spec.shape == (5, 1)
    assert env.action_spec.shape == (5, 12 if task == "recover" else 4)
    rollout = env.rollout(5, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([5, 5])


def test_seeds_reproduce_and_partial_reset_touches_only_the_masked_envs() -> None:
    a = BatchedHelicopterEnv("hover_wind", seeds=[5, 6, 7])
    b = BatchedHelicopterEnv("hover_wind", seeds=5, n=3)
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
    env = BatchedEnvironment("hover", seeds=[0, 1, 2, 3])
    env.reset()
    nan, inf = np.zeros((4, 4)), np.zeros((4, 4))
    nan[2, 1], inf[0, 3] = np.nan, -np.inf
    before = env.state()
    for bad in (nan, inf, np.zeros((4, 3)), np.zeros((4, 5)), "up"):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    np.testing.assert_array_equal(env.state(), before)  # nothing was stepped
    big = np.tile([3.0, -5.0, 0.5, 20.0], (4, 1))
    out = {}
    for name, action in (("big", big), ("clipped", np.clip(big, -1.0, 1.0))):
        fresh = BatchedEnvironment("hover", seeds=[0, 1, 2, 3])
        fresh.reset()
        out[name] = fresh.step(action).observation
    for key, value in out["big"].items():
        np.testing.assert_array_equal(value, out["clipped"][key], err_msg=key)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"task": "nope"}, "unknown task"),
    ({"action_mode": "thesis"}, "action_mode"),
    ({"reward": "nope"}, "reward"),
    ({"wind": [1, 2]}, "unknown wind"),
    ({"seeds": 0}, "give n"),
    ({"start": [0.0, np.nan, 0.0]}, "start"),
])  # fmt: skip
def test_bad_options_raise(kwargs: dict, message: str) -> None:
    kwargs = {"seeds": [0, 1], **kwargs}
    with pytest.raises(ValueError, match=message):
        BatchedEnvironment(**kwargs)


def test_batched_physics_matches_single_hosts() -> None:
    """Three helicopters from different perturbed states, controls and winds, 200 physics steps."""
    x_trim, u_trim = aero.hover_trim()
    rng = np.random.default_rng(3)
    n = 3
    states = np.tile(x_trim, (n, 1))
    states[:, RIGID_BODY] += 0.3 * rng.standard_normal((n, 12))
    states[:, FLAPPING] += 0.02 * rng.standard_normal((n, 4))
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
    np.testing.assert_allclose(batched.state(), states, rtol=0, atol=1e-12)  # set_state round trip
    for k in range(20):
        batched.step(10)
        for host in hosts:
            host.step(10)
        expected = np.array([h.state() for h in hosts])
        np.testing.assert_allclose(batched.state(), expected, rtol=0, atol=1e-12, err_msg=f"after {k}")
    assert not np.allclose(expected[:, POSITION_NED], states[:, POSITION_NED], atol=0.05)  # they did move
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


def test_privileged_is_what_the_sensors_hide() -> None:
    """`privileged` (the asymmetric critic's input): the true measured entries, not the noisy delayed ones the
    policy sees, then the servos' applied controls and the wind; TorchRL's checker accepts the env with it."""
    from heli_mj.batched_env import PRIVILEGED_SIZE
    from heli_mj.sensors import MEASURED

    options = {"actuators": "servo", "sensors": "typical", "wind": "gusty"}
    env = BatchedHelicopterEnv("hover", seeds=0, n=3, privileged=True, **options)
    check_env_specs(env, seed=0)
    td = env.rollout(4, break_when_any_done=False)
    b = env.batched
    assert td["next", "privileged"].shape == (3, 4, PRIVILEGED_SIZE)
    true = b.definition.observation(b.state(), b.time_s, b.physics.commands())
    expected = np.concatenate([*(true[k] for k in MEASURED), b.physics.controls(), b.physics.wind_ned()], -1)
    np.testing.assert_allclose(td["next", "privileged"][:, -1].numpy(), expected, rtol=0, atol=1e-12)
    seen = np.concatenate([td["next", k][:, -1].numpy() for k in MEASURED], -1)
    assert not np.allclose(seen, expected[:, : seen.shape[-1]], atol=1e-3)  # the policy sees noise and delay
    assert "privileged" not in BatchedHelicopterEnv("hover", seeds=0, n=2).observation_spec.keys()


def test_mixed_env_is_its_groups_side_by_side() -> None:
    """MixedHelicopterEnv (`heli train --nominal-envs`): groups with other models as one env; each group's envs
    fly as they would alone (same seeds, same actions, same observations), partial resets reach the right
    group, and TorchRL's checker accepts it."""
    from agents.sac.torchrl_env import MixedHelicopterEnv

    options = {"actuators": "servo", "sensors": "typical", "wind": "gusty"}
    mixed = MixedHelicopterEnv(
        [BatchedHelicopterEnv("hover", seeds=0, n=3, **options), BatchedHelicopterEnv("hover", seeds=3, n=2)]
    )
    check_env_specs(mixed, seed=0)
    alone = [
        BatchedHelicopterEnv("hover", seeds=0, n=3, **options),
        BatchedHelicopterEnv("hover", seeds=3, n=2),
    ]
    mixed.set_seed(0)
    td = mixed.reset()
    parts = [env.reset() for env in alone]
    actions = torch.from_numpy(np.random.RandomState(0).uniform(-1, 1, (4, 5, 4)))
    for action in actions:
        td = mixed.step(td.set("action", action))["next"]
        parts = [
            env.step(p.set("action", a))["next"]
            for env, p, a in zip(alone, parts, (action[:3], action[3:]), strict=True)
        ]
        assert torch.equal(td["position_error"], torch.cat([p["position_error"] for p in parts]))
    assert mixed.seeds == [0, 1, 2, 3, 4]
    before = td["velocity_body"].clone()
    mask = torch.tensor([[False], [False], [False], [True], [False]])
    after = mixed.reset(td.set("_reset", mask))
    assert torch.equal(after["velocity_body"][[0, 1, 2, 4]], before[[0, 1, 2, 4]])
    assert not torch.equal(after["velocity_body"][3], before[3])
    with pytest.raises(ValueError, match="same observations"):
        MixedHelicopterEnv([BatchedHelicopterEnv("hover", n=2), BatchedHelicopterEnv("track", n=2)])


@pytest.mark.parametrize("seeds", [[0.5, 1.7], [-1, 2], [2**32, 0], [True, 1]])
def test_seeds_that_are_not_random_state_seeds_are_refused(seeds):
    """0.5 and 1.7 used to become 0 and 1."""
    with pytest.raises(ValueError, match=r"a seed must be an integer in 0\.\.2"):
        BatchedEnvironment("hover", seeds=seeds)


def test_a_batched_flight_records_each_helicopters_own_rotor() -> None:
    """fly_batched recorded every helicopter's rotor quantities with the nominal parameters."""
    import dataclasses

    from heli_mj.flight import fly_batched

    rigged = dataclasses.replace(aero.HeliParams(), collective_offset_rad=0.02, mass_kg=12.0)
    env = BatchedEnvironment("hover", seeds=[0, 1], start=np.zeros((2, 3)), airframes=[None, rigged])
    flights = fly_batched(env, lambda obs: np.zeros((2, 4)), max_steps=5)
    for flight, params in zip(flights, (aero.HeliParams(), rigged), strict=True):
        wind = flight.wind_ned
        controls = np.vstack([flight.controls[:1], flight.controls])  # the controls at each sample
        expected = aero.aero_outputs(flight.state, controls, wind, params).thrust_n
        np.testing.assert_allclose(flight.aero["thrust_n"], expected, rtol=1e-12)
    assert flights[1].aero["thrust_n"][0] != flights[0].aero["thrust_n"][0]
