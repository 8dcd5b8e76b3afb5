"""The dm_control domain `helicopter`: conformance (dm_env, TorchRL), determinism, task rules, bad input."""

from __future__ import annotations

import unittest

import dm_env
import numpy as np
import pytest
from dm_control import suite
from dm_env import test_utils

import heli_mj
from aero.state import EULER
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.starts import START_POINTS_NED

TASKS = heli_mj.TASKS


def test_domain_registered_and_loadable_three_ways():
    assert set(TASKS) == {"hover", "hover_wind", "track", "recover"}
    assert ("helicopter", "hover") in suite.BENCHMARKING
    for env in (suite.load("helicopter", "hover"), heli_mj.load("hover")):
        assert env.reset().first()
    from torchrl.envs import DMControlEnv

    assert "helicopter" in dict(DMControlEnv.available_envs)
    env = DMControlEnv("helicopter", "hover")
    assert env.rollout(3).batch_size[0] == 3


# -- dm_env's own conformance tests, for every task, with a crash and with the time limit ------------------


def _conformance_case(task: str, ending: str) -> type:
    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            env_kwargs = {"time_limit": 0.3} if ending == "time_limit" else None
            kwargs = {"random": 0, "start": (0.0, 0.0, 0.0)}
            return heli_mj.load(task, task_kwargs=kwargs, environment_kwargs=env_kwargs)

        def make_action_sequence(self):
            n = self.environment.action_spec().shape[0]
            action = np.zeros(n)
            if ending == "crash":
                action[0] = 1.0  # full collective: climbs out of the 2 m box
            seen_last = False
            for _ in range(400):
                yield action
                seen_last = seen_last or self.environment._reset_next_step
            assert seen_last, f"{task}: the sequence never ended an episode"

    Case.__name__ = Case.__qualname__ = f"TestConformance_{task}_{ending}"
    return Case


for _task in TASKS:
    for _ending in ("crash", "time_limit"):
        _case = _conformance_case(_task, _ending)
        globals()[_case.__name__] = _case
del _case, _task, _ending


@pytest.mark.parametrize("task", TASKS)
def test_torchrl_check_env_specs(task):
    from torchrl.envs import DMControlEnv
    from torchrl.envs.utils import check_env_specs

    check_env_specs(DMControlEnv("helicopter", task))


@pytest.mark.parametrize("task", TASKS)
def test_torchrl_gains_mode_specs(task):
    from torchrl.envs import DMControlEnv
    from torchrl.envs.utils import check_env_specs

    env = DMControlEnv("helicopter", task, action_mode="gains")
    assert env.action_spec.shape[-1] == 12
    check_env_specs(env)


def test_torchrl_terminated_on_crash_truncated_on_time_limit():
    import torch
    from torchrl.envs import DMControlEnv

    env = DMControlEnv("helicopter", "hover", start=(0.0, 0.0, 0.0))
    climb = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    td = env.rollout(400, policy=lambda td: td.set("action", climb), break_when_any_done=True)
    assert td["next", "terminated"][-1].item() and not td["next", "truncated"][-1].item()
    td = env.rollout(400, policy=lambda td: td.set("action", torch.zeros(4, dtype=torch.float64)))
    assert td.shape[0] == 266
    assert td["next", "truncated"][-1].item() and not td["next", "terminated"][-1].item()


# -- episodes ---------------------------------------------------------------------------------------------


def _rollout(env, actions):
    ts = env.reset()
    out = [np.concatenate(list(ts.observation.values()))]
    for a in actions:
        ts = env.step(a)
        out.append(np.concatenate(list(ts.observation.values())))
        if ts.last():
            break
    return np.array(out), ts


@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_actions_same_trajectory(task):
    rng = np.random.default_rng(0)
    actions = 0.3 * rng.uniform(-1, 1, (60, 4))
    a, _ = _rollout(heli_mj.load(task, task_kwargs={"random": 5}), actions)
    b, _ = _rollout(heli_mj.load(task, task_kwargs={"random": 5}), actions)
    c, _ = _rollout(heli_mj.load(task, task_kwargs={"random": 6}), actions)
    np.testing.assert_array_equal(a, b)
    if task != "track":  # track's start is fixed; every other task draws something per episode
        assert a.shape != c.shape or not np.array_equal(a, c)


def test_all_27_starts_drawn_and_each_selectable():
    env = heli_mj.load("hover", task_kwargs={"random": 0})
    seen = set()
    for _ in range(300):
        env.reset()
        seen.add(tuple(env.physics.position_ned().round(9)))
    assert seen == {tuple(s) for s in START_POINTS_NED}
    for start in START_POINTS_NED:
        env = heli_mj.load("hover", task_kwargs={"start": start})
        env.reset()
        np.testing.assert_allclose(env.physics.position_ned(), start, atol=1e-12)
        np.testing.assert_allclose(env.physics.controls(), env.task.u_trim)


def test_episode_is_266_control_steps_of_30_ms():
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 0.0)})
    _, ts = _rollout(env, np.zeros((400, 4)))
    assert ts.last() and ts.discount == 1.0
    assert env.physics.data.time == pytest.approx(266 * 0.03)


def test_crash_ends_with_discount_zero():
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 0.0)})
    climb = np.tile([1.0, 0.0, 0.0, 0.0], (400, 1))
    obs, ts = _rollout(env, climb)
    assert ts.last() and ts.discount == 0.0
    assert len(obs) < 267
    assert env.physics.position_ned()[2] < -2.0  # it left the box upwards


def test_mujoco_warning_is_a_crash():
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 0.0)})
    env.reset()
    env.physics.data.warning[0].number = 1  # as if MuJoCo had warned during the step
    ts = env.step(np.zeros(4))
    assert ts.last() and ts.discount == 0.0


@pytest.mark.parametrize("reward", ["thesis", "tolerance"])
def test_reward_terms_sum_to_reward(reward):
    env = heli_mj.load("hover_wind", task_kwargs={"random": 1, "reward": reward})
    env.reset()
    rng = np.random.default_rng(2)
    for _ in range(50):
        ts = env.step(0.2 * rng.uniform(-1, 1, 4))
        terms = env.task.reward_terms
        if reward == "thesis":
            assert set(terms) == {"flying", "position", "heading", "control", "control_rate"}
            assert ts.reward == pytest.approx(sum(terms.values()), abs=1e-12)
        else:
            assert 0.0 <= ts.reward <= 1.0
            assert ts.reward == pytest.approx(np.prod(list(terms.values())), abs=1e-12)
        if ts.last():
            break


def test_thesis_reward_values():
    env = heli_mj.load("hover", task_kwargs={"start": (1.0, 0.0, 0.0), "reward": "thesis"})
    env.reset()
    ts = env.step(np.zeros(4))
    terms = env.task.reward_terms
    u = env.physics.controls()
    assert terms["flying"] == 18.8
    assert terms["position"] == pytest.approx(-10 * np.linalg.norm(env.physics.position_ned()))
    assert terms["position"] == pytest.approx(-10.0, abs=1e-3)
    assert terms["control"] == pytest.approx(-0.015 * np.linalg.norm(u))
    assert terms["control_rate"] == 0.0  # trim held: no change from the trim the episode started with
    ts = env.step(np.array([0.0, 0.5, 0.0, 0.0]))
    assert env.task.reward_terms["control_rate"] == pytest.approx(-0.08 * 0.5 * 0.2)
    assert ts.reward < 18.8


def test_trim_from_centre_stays_within_5_cm():
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 0.0)})
    env.reset()
    worst = 0.0
    ts = None
    while ts is None or not ts.last():
        ts = env.step(np.zeros(4))
        worst = max(worst, float(np.linalg.norm(env.physics.position_ned())))
    assert ts.discount == 1.0 and worst < 0.05


def test_hover_wind_matches_eq_4_1():
    """Per control step each NED component steps uniformly in [-0.1, 0.1] m/s from 0: variance k * 0.01/3.

    400 episodes of the task, flown as one batched environment: its wind is the dm_control env's, seed for
    seed (tests/test_batched.py), and 400 single envs took 25 s here."""
    seeds, steps = 400, 40
    env = BatchedEnvironment("hover_wind", seeds=range(seeds), start=np.zeros(3))
    env.reset()
    winds = np.empty((seeds, steps + 1, 3))
    winds[:, 0] = env.physics.wind_ned()
    for k in range(steps):
        env.step(np.zeros((seeds, 4)))
        winds[:, k + 1] = env.physics.wind_ned()
    np.testing.assert_array_equal(winds[:, 0], 0.0)
    increments = np.diff(winds, axis=1)
    assert np.max(np.abs(increments)) <= 0.1
    assert np.max(np.abs(increments)) > 0.099  # uses the whole range
    assert abs(increments.mean()) < 0.003
    assert increments.var() == pytest.approx(0.01 / 3, rel=0.05)
    var_k = (winds**2).mean(axis=(0, 2))  # variance (about the known mean 0) across seeds at step k
    k = np.arange(steps + 1)
    slope = np.polyfit(k[1:], var_k[1:], 1)[0]
    assert slope == pytest.approx(0.01 / 3, rel=0.15)  # variance grows linearly at the step variance
    # Steps are independent: lag-1 autocorrelation of the increments is near zero.
    inc = increments.reshape(-1, 3)
    assert abs(np.corrcoef(inc[:-1, 0], inc[1:, 0])[0, 1]) < 0.05


def test_dryden_and_constant_wind_options():
    env = heli_mj.load("hover", task_kwargs={"wind": "constant", "start": (0.0, 0.0, 0.0)})
    env.reset()
    env.step(np.zeros(4))
    np.testing.assert_allclose(env.physics.wind_ned(), [2.0, 0.0, 0.0])
    env = heli_mj.load("hover", task_kwargs={"wind": "dryden", "random": 0})
    env.reset()
    winds = []
    for _ in range(200):
        env.step(np.zeros(4))
        winds.append(env.physics.wind_ned())
        if env._reset_next_step:
            env.reset()
    winds = np.array(winds)
    assert 0.3 < winds[:, 0].std() < 2.0  # about 1 m/s horizontal intensity
    assert np.corrcoef(winds[:-1, 0], winds[1:, 0])[0, 1] > 0.9  # correlated, not white
    with pytest.raises(ValueError, match="unknown wind"):
        heli_mj.load("hover", task_kwargs={"wind": "tornado"})


# -- actions --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_action_raises_and_env_recovers(bad):
    env = heli_mj.load("hover", task_kwargs={"random": 0})
    env.reset()
    action = np.zeros(4)
    action[2] = bad
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    assert env.reset().first()
    assert env.step(np.zeros(4)).mid()


def test_wrong_shape_action_raises_and_names_the_shape():
    env = heli_mj.load("hover", task_kwargs={"random": 0})
    env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(4,\)"):
        env.step(np.zeros(3))
    env.reset()
    env = heli_mj.load("hover", task_kwargs={"random": 0, "action_mode": "gains"})
    env.reset()
    with pytest.raises(ValueError, match=r"\(12,\)"):
        env.step(np.zeros(4))
    assert env.step(np.zeros(12)).mid()


def test_out_of_range_actions_are_clipped():
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 0.0)})
    env.reset()
    env.step(np.array([5.0, -7.0, 0.0, 0.0]))
    big = env.physics.controls()
    env.reset()
    env.step(np.array([1.0, -1.0, 0.0, 0.0]))
    np.testing.assert_array_equal(env.physics.controls(), big)
    np.testing.assert_allclose(big - env.task.u_trim, [0.15, -0.2, 0.0, 0.0])


def test_direct_zero_action_is_trim_and_gains_zero_is_trim():
    for mode, n in (("direct", 4), ("gains", 12)):
        env = heli_mj.load("hover", task_kwargs={"random": 0, "action_mode": mode})
        env.reset()
        env.step(np.zeros(n))
        np.testing.assert_allclose(env.physics.controls(), env.task.u_trim, atol=1e-15)


def test_gains_mode_is_feedback_on_the_state():
    """Each gain acts on its own state: a collective gain on z moves collective only, with the sign of z."""
    env = heli_mj.load("hover", task_kwargs={"start": (0.0, 0.0, 1.0), "action_mode": "gains"})
    env.reset()
    action = np.zeros(12)
    action[0] = 0.2  # a1: collective on z
    u = env.task.definition.controls(action, env.task.get_observation(env.physics))
    du = u - env.task.u_trim
    assert du[0] == pytest.approx(0.15 * np.tanh(5.0 * 0.2 * 1.0))
    np.testing.assert_allclose(du[1:], 0.0)
    # and with that gain the helicopter, 1 m low, climbs back.
    for _ in range(60):
        env.step(action)
    assert env.physics.position_ned()[2] < 0.9


# -- suite-style property tests -----------------------------------------------------------------------------


@pytest.mark.parametrize("task", TASKS)
def test_observations_finite_match_spec_and_vary(task):
    env = heli_mj.load(task, task_kwargs={"random": 3})
    spec = env.observation_spec()
    rng = np.random.default_rng(4)
    history = []
    ts = env.reset()
    for _ in range(80):
        for name, value in ts.observation.items():
            spec[name].validate(value)
            assert np.all(np.isfinite(value)), name
        history.append(np.concatenate(list(ts.observation.values())))
        ts = env.step(0.3 * rng.uniform(-1, 1, env.action_spec().shape))
        if ts.last():
            ts = env.reset()
    history = np.array(history)
    constant = np.flatnonzero(np.ptp(history, axis=0) == 0)
    assert constant.size == 0, f"{task}: constant observation elements {constant}"
    if task == "track":
        assert {"reference_position", "reference_velocity"} <= set(spec)


def test_recover_starts_upset_within_limits():
    env = heli_mj.load("recover", task_kwargs={"random": 0})
    tilts, rates, speeds = [], [], []
    for _ in range(50):
        env.reset()
        phi, theta, _ = env.physics.euler() - env.task.x_trim[EULER] * (1, 0, 0)
        tilts.append(np.hypot(phi, theta))
        rates.append(np.linalg.norm(env.physics.angular_velocity_body()))
        speeds.append(np.linalg.norm(env.physics.velocity_body()))
        np.testing.assert_allclose(env.physics.position_ned(), 0.0, atol=1e-12)
    assert max(tilts) <= np.radians(30) + 1e-9 and max(tilts) > np.radians(20)
    assert max(rates) <= 1.0 + 1e-9 and max(rates) > 0.7
    assert max(speeds) <= 2.0 + 1e-9 and max(speeds) > 1.5


def test_track_reference_moves_and_is_observed():
    env = heli_mj.load("track", task_kwargs={"random": 3})
    ts = env.reset()  # the lap starts at a phase drawn from the seed, the helicopter off its start point
    start_point = env.task.setpoint_ned(env.physics)
    np.testing.assert_allclose(ts.observation["reference_position"], start_point)
    np.testing.assert_allclose(env.physics.position_ned() - start_point, env.task.start_ned, atol=1e-12)
    env.physics.set_state(env.task.x_trim)  # trim at the origin: never more than 1.2 m from the reference
    refs = []
    for _ in range(300):
        ts = env.step(np.zeros(4))
        refs.append(ts.observation["reference_position"])
        np.testing.assert_allclose(
            ts.observation["position_error"], env.physics.position_ned() - refs[-1], atol=1e-12
        )
    refs = np.array(refs)
    assert np.ptp(refs[:, 0]) > 1.5 and np.ptp(refs[:, 1]) > 0.8 and np.ptp(refs[:, 2]) > 0.2
    assert ts.step_type == dm_env.StepType.MID


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"action_mode": "torque"}, "action_mode"),
        ({"reward": "fun"}, "reward"),
        ({"start": (1.0, 2.0)}, "start"),
        ({"start": (np.nan, 0.0, 0.0)}, "start"),
    ],
)
def test_bad_task_kwargs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        heli_mj.load("hover", task_kwargs=kwargs)


@pytest.mark.parametrize(
    "task_kwargs, message",
    [({"random": "x"}, "random must be a seed"), ({"random": 1.5}, "random must be a seed"),
     ({"random": True}, "random must be a seed"), ({"params": "x"}, "params must be an aero.HeliParams")],
)  # fmt: skip
def test_a_bad_random_or_params_option_names_itself(task_kwargs, message):
    """They were a numpy casting TypeError and an AttributeError naming neither."""
    with pytest.raises(ValueError, match=message):
        heli_mj.load("hover", task_kwargs=task_kwargs)


def test_both_hosts_carry_their_task_definition_as_definition():
    """A controller is built from env.definition on either host (no duck typing of the two)."""
    from heli_mj.batched_env import BatchedEnvironment

    env = suite.load("helicopter", "track")
    assert env.definition is env.task.definition and env.definition.name == "track"
    assert BatchedEnvironment("track", seeds=[0]).definition.name == "track"
