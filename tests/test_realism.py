"""Actuators, sensors, airframe variation and weather, each model alone (heli_mj.actuators, sensors,
airframe, wind)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import aero
import heli_mj
from aero.state import POSITION_NED, STATE_INDEX
from heli_mj import rules
from heli_mj.actuators import ServoActuators
from heli_mj.airframe import AIRFRAME_OFFSETS, AIRFRAME_SCALED, PITCH_OFFSET_RAD_PER_SPREAD
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.sensors import MEASURED, SensorModel
from heli_mj.wind import make_wind

CENTRE = (0.0, 0.0, 0.0)


def _hold_trim(env, steps: int):
    """Fly `steps` control steps at action zero; return the applied controls and true states per step."""
    env.reset()
    controls, states = [], []
    for _ in range(steps):
        env.step(np.zeros(env.action_spec().shape))
        controls.append(env.physics.controls())
        states.append(env.physics.state())
    return np.array(controls), np.array(states)


def test_servo_step_response_is_first_order_with_its_time_constant():
    tau = (0.05, 0.08, 0.03, 0.02)
    servo = ServoActuators(time_constant_s=tau, rate_limit_radps=(math.inf,) * 4, delay_steps=0)
    physics = heli_mj.Physics.from_scene()
    physics.servo = servo
    x_trim, u_trim = aero.hover_trim()
    physics.set_state(x_trim)
    physics.set_controls(u_trim, immediate=True)
    step = np.array([0.01, -0.02, 0.015, 0.03])
    physics.set_controls(u_trim + step)
    dt = physics.model.opt.timestep
    for k in range(1, 101):
        physics.step(1)
        expected = 1.0 - np.exp(-k * dt / np.array(tau))
        np.testing.assert_allclose((physics.controls() - u_trim) / step, expected, rtol=0.01)


def test_servo_rate_limit_caps_the_slew():
    servo = ServoActuators(time_constant_s=(1e-6,) * 4, rate_limit_radps=(1.0, 2.0, 2.0, 4.0), delay_steps=0)
    physics = heli_mj.Physics.from_scene()
    physics.servo = servo
    _, u_trim = aero.hover_trim()
    physics.set_controls(u_trim, immediate=True)
    physics.set_controls(u_trim + 0.1)
    physics.step(10)  # 30 ms
    np.testing.assert_allclose(
        physics.controls() - u_trim, np.minimum(0.1, np.array([1.0, 2.0, 2.0, 4.0]) * 0.03)
    )


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_command_delay_shifts_the_applied_control_by_exactly_k_steps(delay):
    fast = ServoActuators(time_constant_s=(1e-9,) * 4, rate_limit_radps=(math.inf,) * 4, delay_steps=delay)
    env = heli_mj.load("hover", task_kwargs={"start": CENTRE, "actuators": fast})
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.5, 0.5, (12, 4))
    applied = []
    for a in actions:
        env.step(a)
        applied.append(env.physics.controls())
    commanded = env.task.u_trim + heli_mj.rules.ACTION_SPAN_RAD * actions
    np.testing.assert_array_equal(np.array(applied)[delay:], commanded[: len(actions) - delay])
    np.testing.assert_array_equal(np.array(applied)[:delay], np.tile(env.task.u_trim, (delay, 1)))


def test_sensor_noise_has_its_sigma_and_leaves_the_state_untouched():
    sensors = SensorModel(delay_steps=0)
    noisy = heli_mj.load("hover", task_kwargs={"start": CENTRE, "sensors": sensors, "random": 1})
    clean = heli_mj.load("hover", task_kwargs={"start": CENTRE, "random": 1})
    ts_noisy, ts_clean = noisy.reset(), clean.reset()
    residuals = {k: [] for k in MEASURED}
    for _ in range(1500):
        for key in MEASURED:
            residuals[key].append(ts_noisy.observation[key] - ts_clean.observation[key])
        np.testing.assert_array_equal(ts_noisy.observation["controls"], ts_clean.observation["controls"])
        ts_noisy, ts_clean = noisy.step(np.zeros(4)), clean.step(np.zeros(4))
        np.testing.assert_array_equal(noisy.physics.state(), clean.physics.state())  # state untouched
        assert ts_noisy.reward == ts_clean.reward  # and so are the reward and metrics
        if ts_clean.last():
            ts_noisy, ts_clean = noisy.reset(), clean.reset()
    for key, sigma in sensors.sigma.items():
        std = np.array(residuals[key]).std(axis=0)
        np.testing.assert_allclose(std, sigma, rtol=0.06, err_msg=key)
        assert abs(np.array(residuals[key]).mean()) < 0.1 * sigma, key


def test_sensor_delay_shows_the_measurement_k_steps_late():
    delayed = heli_mj.load(
        "hover", task_kwargs={"start": (1.0, 0.0, 0.0), "sensors": SensorModel(sigma={}, delay_steps=2)}
    )
    clean = heli_mj.load("hover", task_kwargs={"start": (1.0, 0.0, 0.0)})
    seen, truth = (
        [delayed.reset().observation["position_error"]],
        [clean.reset().observation["position_error"]],
    )
    for a in np.random.default_rng(2).uniform(-0.3, 0.3, (10, 4)):
        seen.append(delayed.step(a).observation["position_error"])
        truth.append(clean.step(a).observation["position_error"])
    np.testing.assert_array_equal(seen[2:], truth[:-2])
    np.testing.assert_array_equal(seen[:2], [truth[0], truth[0]])


def test_a_heavier_helicopter_sinks_under_nominal_trim():
    """Flown in place of the base (an airframe the controllers are not told of), a 10 % heavier helicopter
    sinks under the base's trim; as the base airframe itself, it holds its own trim."""
    heavy = dataclasses.replace(aero.HeliParams(), mass_kg=1.1 * aero.HeliParams().mass_kg)
    sinks = BatchedEnvironment("hover", seeds=0, n=1, start=CENTRE, airframes=[heavy])
    sinks.reset()
    for _ in range(40):
        sinks.step(np.zeros((1, 4)))
    nominal = heli_mj.load("hover", task_kwargs={"start": CENTRE})
    based = heli_mj.load("hover", task_kwargs={"start": CENTRE, "airframe": heavy})
    _, nominal_states = _hold_trim(nominal, 40)
    _, based_states = _hold_trim(based, 40)
    z = STATE_INDEX["z"]
    assert sinks.physics.state()[0, z] > 0.3  # NED: down
    assert abs(nominal_states[-1, z]) < 0.01 and abs(based_states[-1, z]) < 0.01
    assert sinks.physics.model.body_mass[1] == pytest.approx(1.1 * 11.5)
    assert based.physics.model.body_mass[based.physics._body_id] == pytest.approx(1.1 * 11.5)


def test_airframe_draws_are_deterministic_per_seed_and_within_the_spread():
    def drawn(seed):
        env = heli_mj.load("hover", task_kwargs={"airframe_spread": 0.2, "random": seed})
        env.reset()
        return env.physics.params

    a, b, c = drawn(4), drawn(4), drawn(5)
    assert a == b and a != c
    nominal = aero.HeliParams()
    for params in (a, c):
        for field in AIRFRAME_SCALED:
            assert 0.8 <= getattr(params, field) / getattr(nominal, field) <= 1.2, field
        for field in AIRFRAME_OFFSETS:
            assert abs(getattr(params, field)) <= 0.2 * PITCH_OFFSET_RAD_PER_SPREAD
    assert a.mass_kg != nominal.mass_kg
    env = heli_mj.load("hover", task_kwargs={"airframe_spread": 0.2, "random": 4})
    env.reset()
    model = env.physics.model
    assert model.body_mass[env.physics._body_id] == a.mass_kg  # MuJoCo flies the same airframe
    np.testing.assert_array_equal(model.body_inertia[env.physics._body_id], a.inertia_diag_kgm2)


@pytest.mark.parametrize("task", heli_mj.TASKS)
def test_defaults_are_the_ideal_models_bit_for_bit(task):
    explicit = {
        "actuators": "ideal",
        "sensors": "perfect",
        "airframe": "evolution_ex",
        "airframe_spread": None,
    }
    envs = [heli_mj.load(task, task_kwargs={"random": 7, **kw}) for kw in ({}, explicit)]
    steps = [env.reset() for env in envs]
    rng = np.random.default_rng(1)
    for _ in range(60):
        a = rng.uniform(-0.5, 0.5, 4)
        steps = [env.step(a) for env in envs]
        for key in steps[0].observation:
            np.testing.assert_array_equal(steps[0].observation[key], steps[1].observation[key])
        assert steps[0].reward == steps[1].reward
        if steps[0].last():
            steps = [env.reset() for env in envs]


def test_mil_dryden_intensities_and_gusty_mean():
    for name, sigma_h in (("dryden_light", 1.50), ("dryden_moderate", 3.0)):
        wind = make_wind(name)
        np.testing.assert_allclose(wind.sigma_mps[:2], sigma_h, rtol=0.01)
        random = np.random.RandomState(0)
        state = np.array([wind.reset(random) for _ in range(2000)])  # 2000 helicopters' gusts
        for _ in range(100):
            state = wind.advance(state, wind.noise(random, 2000), 0.03)
        np.testing.assert_allclose(wind.wind_ned(state).std(axis=0), wind.sigma_mps, rtol=0.08)
    gusty = make_wind("gusty")
    means = np.array([gusty.reset(np.random.RandomState(s))[3:] for s in range(300)])
    speed = np.linalg.norm(means, axis=1)
    assert speed.max() <= 5.0 and speed.max() > 4.5 and np.all(means[:, 2] == 0.0)
    env = heli_mj.load("hover", task_kwargs={"wind": "gusty", "random": 0, "start": CENTRE})
    env.reset()
    assert np.linalg.norm(env.physics.wind_ned()[:2]) > 0.1
    np.testing.assert_array_equal(env.physics.state()[POSITION_NED], 0.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"actuators": "hydraulic"}, "unknown actuators"),
    ({"sensors": [1, 2]}, "unknown sensors"),
    ({"airframe_spread": 2.0}, "airframe spread"),
    ({"airframe_spread": "big"}, "airframe spread"),
    ({"airframe": 0.2}, "now the option `airframe_spread`"),
    ({"airframe": "big"}, "airframe 'big': no such file"),
    ({"wind": [1, 2]}, "unknown wind"),
])  # fmt: skip
def test_bad_model_options_are_one_line_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        heli_mj.load("hover", task_kwargs=kwargs)


def test_error_integral_sums_the_observed_error_and_restarts_at_each_reset():
    """The integral is of what the agent sees (noisy, delayed), one control step at a time, zero at a reset."""
    env = heli_mj.load("hover", task_kwargs={"start": (0.5, -0.3, 0.2), "sensors": "typical", "random": 3})
    actions = np.random.default_rng(4).uniform(-0.3, 0.3, (40, 4))
    for _ in range(2):
        ts = env.reset()
        np.testing.assert_array_equal(ts.observation["error_integral"], np.zeros(4))
        total = np.zeros(4)
        for a in actions:
            ts = env.step(a)
            seen = np.r_[ts.observation["position_error"], ts.observation["euler"][2]]
            total += rules.CONTROL_TIMESTEP_S * seen
            np.testing.assert_allclose(ts.observation["error_integral"], total, atol=1e-12)
        assert np.all(np.abs(total) < rules.ERROR_INTEGRAL_LIMIT)  # not clipped: the sum itself was checked
        assert abs(total[0]) > 0.3  # and it did integrate the 0.5 m offset


def test_error_integral_is_clipped_at_its_limit():
    env = heli_mj.load("hover", task_kwargs={"start": (1.5, 0.0, -1.0)})
    env.reset()
    seen = np.array([env.step(np.zeros(4)).observation["error_integral"] for _ in range(100)])
    assert np.all(np.abs(seen) <= rules.ERROR_INTEGRAL_LIMIT)
    assert seen[-1, 0] == rules.ERROR_INTEGRAL_LIMIT[0] and seen[-1, 2] == -rules.ERROR_INTEGRAL_LIMIT[2]


def test_reward_penalises_the_command_not_what_the_servo_made_of_it():
    """A servo slews slowly; the reward's control-rate term must still see the full command jump, or SAC learns
    to chatter behind the servo's filter."""
    ideal = heli_mj.load("hover", task_kwargs={"start": CENTRE, "random": 0})
    servo = heli_mj.load("hover", task_kwargs={"start": CENTRE, "actuators": "servo", "random": 0})
    jump = np.array([1.0, -1.0, 1.0, -1.0])
    for env in (ideal, servo):
        env.reset()
        env.step(jump)
    assert np.all(np.abs(servo.physics.controls() - servo.physics.commands()) > 0.01)  # the servo lags
    np.testing.assert_array_equal(servo.physics.commands(), ideal.physics.controls())
    assert servo.task.reward_terms["smoothness"] == ideal.task.reward_terms["smoothness"] < 0.6


def test_controls_observation_is_the_command_in_both_hosts():
    """The `controls` entry is what the flight computer commanded (a real one knows that, not where its servos
    are): with servos it is the command, not the lagging servo position; the batched host agrees."""
    from heli_mj.batched_env import BatchedEnvironment

    jump = np.array([1.0, -1.0, 1.0, -1.0])
    servo = heli_mj.load("hover", task_kwargs={"start": CENTRE, "actuators": "servo", "random": 0})
    servo.reset()
    ts = servo.step(jump)
    assert np.all(np.abs(servo.physics.controls() - servo.physics.commands()) > 0.01)  # the servo lags
    np.testing.assert_array_equal(ts.observation["controls"], servo.physics.commands())
    batched = BatchedEnvironment("hover", seeds=[0], start=[CENTRE], actuators="servo")
    batched.reset()
    np.testing.assert_array_equal(
        batched.step(jump[None]).observation["controls"][0], ts.observation["controls"]
    )


def test_command_history_holds_the_commands_before_the_last_in_both_hosts():
    """`command_history` is (U_(k-2), U_(k-3), ...) beside `controls` U_(k-1); trim repeated after a reset."""
    from heli_mj.batched_env import BatchedEnvironment

    env = heli_mj.load("hover", task_kwargs={"start": CENTRE, "actuators": "servo", "random": 0})
    batched = BatchedEnvironment("hover", seeds=[0], start=[CENTRE], actuators="servo")
    ts, first = env.reset(), batched.reset()
    u_trim = env.task.u_trim
    np.testing.assert_array_equal(
        ts.observation["command_history"], np.tile(u_trim, rules.COMMAND_HISTORY_STEPS)
    )
    np.testing.assert_array_equal(first["command_history"][0], ts.observation["command_history"])
    actions = np.random.RandomState(0).uniform(-1, 1, (5, 4))
    commands = [u_trim]
    for action in actions:
        ts = env.step(action)
        obs = batched.step(action[None]).observation
        commands.append(env.physics.commands())
        np.testing.assert_array_equal(ts.observation["controls"], commands[-1])
        expected = [commands[max(len(commands) - 2 - j, 0)] for j in range(rules.COMMAND_HISTORY_STEPS)]
        np.testing.assert_array_equal(ts.observation["command_history"], np.concatenate(expected))
        np.testing.assert_array_equal(obs["command_history"][0], ts.observation["command_history"])
    assert not np.allclose(ts.observation["command_history"][:4], ts.observation["command_history"][4:])
