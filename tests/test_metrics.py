"""Evaluation metrics on synthetic flights whose answers are known by construction."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from aero.state import POSITION_NED, PSI
from agents.metrics import (
    SUCCESS_RADIUS_M,
    SUCCESS_WINDOW_S,
    SUCCESS_YAW_DEG,
    episode_metrics,
    summarize,
)
from heli_mj.flight import FlightRecord

DT_S = 0.03
N_STEPS = 266  # 8 s at 0.03 s: 267 samples
TIME_S = np.arange(N_STEPS + 1) * DT_S
TRIM = np.array([0.1, -0.02, 0.03, 0.05])


def make_flight(
    position_ned: np.ndarray,
    psi_rad: np.ndarray | float = 0.0,
    controls: np.ndarray | None = None,
    reward: np.ndarray | None = None,
    start_ned: tuple[float, float, float] | None = None,
    crashed: bool = False,
    time_s: np.ndarray = TIME_S,
) -> FlightRecord:
    """A flight with the set-point at the origin, given positions (n + 1, 3) [m] and heading [rad]."""
    position_ned = np.asarray(position_ned, dtype=float)
    n = position_ned.shape[0] - 1
    state = np.zeros((n + 1, 16))
    state[:, POSITION_NED] = position_ned
    state[:, PSI] = psi_rad
    if controls is None:
        controls = np.tile(TRIM, (n, 1))
    if reward is None:
        reward = np.ones(n)
    start = position_ned[0] if start_ned is None else np.asarray(start_ned, dtype=float)
    return FlightRecord(
        task="hover",
        start_ned=np.array(start, dtype=float),
        time_s=np.asarray(time_s, dtype=float),
        state=state,
        setpoint_ned=np.zeros((n + 1, 3)),
        wind_ned=np.zeros((n + 1, 3)),
        controls=np.asarray(controls, dtype=float),
        actions=np.zeros((n, 4)),
        reward=np.asarray(reward, dtype=float),
        crashed=crashed,
        control_step_s=DT_S,
        trim_controls=TRIM.copy(),
    )


def along_x(x_m: np.ndarray) -> np.ndarray:
    """Positions (n + 1, 3) moving only along north [m]."""
    pos = np.zeros((len(x_m), 3))
    pos[:, 0] = x_m
    return pos


def constant(e_m: float, n: int = N_STEPS) -> np.ndarray:
    """Positions (n + 1, 3) held at distance e_m from the set-point along a diagonal in x-y [m]."""
    return np.tile([0.6 * e_m, 0.8 * e_m, 0.0], (n + 1, 1))


def test_constants() -> None:
    assert SUCCESS_RADIUS_M == 0.1
    assert SUCCESS_YAW_DEG == 5.0
    assert SUCCESS_WINDOW_S == 2.0
    assert len(TIME_S) == 267


def test_exponential_approach_settles_at_first_sample_inside() -> None:
    m = episode_metrics(make_flight(along_x(np.exp(-TIME_S))))
    k = math.ceil(math.log(10.0) / DT_S)  # first k with exp(-k dt) <= 0.1: 77
    assert k == 77
    assert m["settle_time_s"] == pytest.approx(k * DT_S)  # 2.31 s
    assert m["settle_time_s"] == pytest.approx(2.31)
    assert m["success"] is True
    assert m["crashed"] is False
    assert m["final_position_error_m"] == pytest.approx(math.exp(-TIME_S[-1]))
    assert m["overshoot_m"] == 0.0
    assert m["start"] == [1.0, 0.0, 0.0]


def test_settle_time_counts_from_first_sample_time() -> None:
    m = episode_metrics(make_flight(along_x(np.exp(-TIME_S)), time_s=TIME_S + 100.0))
    assert m["settle_time_s"] == pytest.approx(2.31)


def test_dip_inside_and_out_again_settles_at_later_entry() -> None:
    x = np.full(N_STEPS + 1, 0.5)
    x[50:60] = 0.05  # inside, then leaves again
    x[100:] = 0.05  # settles here
    m = episode_metrics(make_flight(along_x(x)))
    assert m["settle_time_s"] == pytest.approx(100 * DT_S)
    assert m["success"] is True


def test_starting_inside_settles_at_zero() -> None:
    m = episode_metrics(make_flight(constant(0.05)))
    assert m["settle_time_s"] == 0.0


def test_ending_outside_has_no_settle_time_and_no_success() -> None:
    x = np.full(N_STEPS + 1, 0.05)
    x[-1] = 0.2
    m = episode_metrics(make_flight(along_x(x)))
    assert m["settle_time_s"] is None
    assert m["success"] is False
    assert m["final_position_error_m"] == pytest.approx(0.2)


def test_success_exactly_at_the_bounds() -> None:
    m = episode_metrics(make_flight(constant(0.1), psi_rad=math.radians(5.0)))
    assert m["success"] is True
    assert m["settle_time_s"] == 0.0
    m = episode_metrics(make_flight(constant(0.1), psi_rad=-math.radians(5.0)))
    assert m["success"] is True
    assert m["max_yaw_error_deg"] == pytest.approx(5.0)


def test_failure_just_past_the_bounds() -> None:
    assert episode_metrics(make_flight(constant(0.1001)))["success"] is False
    assert episode_metrics(make_flight(constant(0.05), psi_rad=math.radians(5.01)))["success"] is False
    assert episode_metrics(make_flight(constant(0.05), psi_rad=-math.radians(5.01)))["success"] is False


def test_success_looks_only_at_the_last_two_seconds() -> None:
    # t_end - 2 s = 5.98 s: samples 200..266 (t >= 6.00 s) are in the window, sample 199 (5.97 s) is not
    first = 200
    psi = np.zeros(N_STEPS + 1)
    psi[:first] = math.radians(30.0)
    x = np.full(N_STEPS + 1, 0.05)
    x[:first] = 1.5
    m = episode_metrics(make_flight(along_x(x), psi_rad=psi))
    assert m["success"] is True
    assert m["settle_time_s"] == pytest.approx(first * DT_S)
    assert m["max_yaw_error_deg"] == pytest.approx(30.0)
    psi[first] = math.radians(6.0)
    assert episode_metrics(make_flight(along_x(x), psi_rad=psi))["success"] is False
    psi[first] = 0.0
    x[first] = 0.2
    assert episode_metrics(make_flight(along_x(x), psi_rad=psi))["success"] is False


def test_window_boundary_sample_is_in_the_window() -> None:
    # on a 0.1 s grid sample 60 falls on t_end - 2 s; put it a float-noise hair before
    time_s = np.arange(81) * 0.1
    time_s[60] -= 1e-12
    assert time_s[60] < time_s[-1] - SUCCESS_WINDOW_S
    x = np.full(81, 0.05)
    x[:60] = 1.5
    assert episode_metrics(make_flight(along_x(x), time_s=time_s))["success"] is True
    x[60] = 0.2
    assert episode_metrics(make_flight(along_x(x), time_s=time_s))["success"] is False


def test_flight_shorter_than_window_cannot_succeed() -> None:
    n = 50  # 1.5 s
    m = episode_metrics(make_flight(constant(0.0, n), time_s=np.arange(n + 1) * DT_S))
    assert m["success"] is False
    assert m["settle_time_s"] == 0.0


def test_crash_is_never_a_success_and_has_no_settle_time() -> None:
    m = episode_metrics(make_flight(constant(0.0), crashed=True))
    assert m["crashed"] is True
    assert m["success"] is False
    assert m["settle_time_s"] is None


def test_crash_with_non_finite_state_gives_no_nan() -> None:
    pos = constant(0.5, 100)
    pos[-1] = np.nan
    psi = np.zeros(101)
    psi[-1] = np.inf
    m = episode_metrics(make_flight(pos, psi_rad=psi, crashed=True, time_s=np.arange(101) * DT_S))
    assert m["final_position_error_m"] is None
    assert m["max_yaw_error_deg"] == 0.0
    json.dumps(m, allow_nan=False)


def test_overshoot_along_the_start_axis() -> None:
    # x from +1 down to -0.3 (0.3 m past the set-point), then back to 0
    x = np.concatenate([np.linspace(1.0, -0.3, 101), np.linspace(-0.3, 0.0, N_STEPS - 100)])
    m = episode_metrics(make_flight(along_x(x)))
    assert m["overshoot_m"] == pytest.approx(0.3)


def test_overshoot_from_negative_start() -> None:
    # z from -1 up to +0.2 past the set-point
    pos = np.zeros((N_STEPS + 1, 3))
    pos[:, 2] = np.concatenate([np.linspace(-1.0, 0.2, 101), np.full(N_STEPS - 100, 0.0)])
    assert episode_metrics(make_flight(pos))["overshoot_m"] == pytest.approx(0.2)


def test_overshoot_ignores_axes_started_on_the_set_point() -> None:
    pos = along_x(np.linspace(1.0, 0.0, N_STEPS + 1))  # no overshoot along x
    pos[:, 1] = 0.5 * np.sin(TIME_S)  # y started at 0: wanders +-0.5 m, not counted
    m = episode_metrics(make_flight(pos))
    assert m["overshoot_m"] == 0.0
    # from the set-point itself there is no overshoot at all
    pos = np.zeros((N_STEPS + 1, 3))
    pos[:, 0] = 0.4 * np.sin(TIME_S)
    assert episode_metrics(make_flight(pos, start_ned=(0.0, 0.0, 0.0)))["overshoot_m"] == 0.0


def test_overshoot_is_max_over_axes() -> None:
    pos = np.zeros((N_STEPS + 1, 3))
    pos[:, 0] = np.linspace(1.0, -0.1, N_STEPS + 1)
    pos[:, 1] = np.linspace(-1.0, 0.25, N_STEPS + 1)
    assert episode_metrics(make_flight(pos))["overshoot_m"] == pytest.approx(0.25)


def test_chatter_of_alternating_controls() -> None:
    controls = np.tile(TRIM, (N_STEPS, 1))
    controls[:, 1] += 0.01 * (-1.0) ** np.arange(N_STEPS)
    m = episode_metrics(make_flight(constant(0.0), controls=controls))
    assert m["chatter"] == pytest.approx(0.02)
    assert m["control_effort"] == pytest.approx(0.01)


def test_chatter_is_l1_over_channels() -> None:
    controls = np.tile(TRIM, (N_STEPS, 1))
    sign = (-1.0) ** np.arange(N_STEPS)
    controls[:, 0] += 0.01 * sign
    controls[:, 3] += 0.02 * sign
    m = episode_metrics(make_flight(constant(0.0), controls=controls))
    assert m["chatter"] == pytest.approx(0.02 + 0.04)


def test_chatter_of_short_flights_is_zero() -> None:
    one_step = episode_metrics(make_flight(constant(0.0, 1), time_s=np.array([0.0, DT_S])))
    assert one_step["chatter"] == 0.0


def test_control_effort_of_constant_offset() -> None:
    controls = np.tile(TRIM + np.array([0.03, 0.0, 0.04, 0.0]), (N_STEPS, 1))
    m = episode_metrics(make_flight(constant(0.0), controls=controls))
    assert m["control_effort"] == pytest.approx(0.05)
    assert m["chatter"] == pytest.approx(0.0)


def test_yaw_is_wrapped() -> None:
    m = episode_metrics(make_flight(constant(0.0), psi_rad=2.0 * math.pi - 0.01))
    assert m["max_yaw_error_deg"] == pytest.approx(math.degrees(0.01))
    assert m["success"] is True
    m = episode_metrics(make_flight(constant(0.0), psi_rad=-2.0 * math.pi + 0.5))
    assert m["max_yaw_error_deg"] == pytest.approx(math.degrees(0.5))


def test_return_is_sum_of_rewards() -> None:
    reward = np.linspace(0.0, 1.0, N_STEPS)
    m = episode_metrics(make_flight(constant(0.0), reward=reward))
    assert m["return"] == pytest.approx(N_STEPS / 2.0)


def test_metrics_are_json_serialisable_plain_types() -> None:
    m = episode_metrics(make_flight(along_x(np.exp(-TIME_S)), psi_rad=0.02))
    assert set(m) == {
        "start",
        "crashed",
        "success",
        "settle_time_s",
        "final_position_error_m",
        "max_yaw_error_deg",
        "overshoot_m",
        "control_effort",
        "chatter",
        "return",
        "window_max_position_error_m",
        "window_max_yaw_error_deg",
    }
    text = json.dumps(m, allow_nan=False)
    assert json.loads(text) == m
    for key, value in m.items():
        assert type(value) in (bool, float, list, type(None)), key
    assert all(type(v) is float for v in m["start"])
    crashed = episode_metrics(make_flight(constant(1.0), crashed=True))
    json.dumps(crashed, allow_nan=False)
    json.dumps(summarize([m, crashed]), allow_nan=False)


def _episode(success: bool, settle: float | None, yaw: float, chatter: float, ret: float, err: float) -> dict:
    return {
        "start": [1.0, 0.0, 0.0],
        "crashed": not success and settle is None,
        "success": success,
        "settle_time_s": settle,
        "final_position_error_m": err,
        "max_yaw_error_deg": yaw,
        "overshoot_m": 0.0,
        "control_effort": 0.0,
        "chatter": chatter,
        "return": ret,
    }


def test_summarize_hand_made_list() -> None:
    episodes = [
        _episode(True, 2.0, 3.0, 0.01, 100.0, 0.02),
        _episode(True, 4.0, 4.5, 0.03, 200.0, 0.05),
        _episode(False, None, 40.0, 0.05, -30.0, 1.2),
        _episode(False, 1.0, 8.0, 0.01, 50.0, 0.08),
    ]
    s = summarize(episodes)
    assert s["success"] == 2
    assert s["total"] == 4
    assert s["success_rate"] == pytest.approx(0.5)
    assert s["max_settle_time_s"] == pytest.approx(4.0)
    assert s["mean_settle_time_s"] == pytest.approx(7.0 / 3.0)
    assert s["max_yaw_error_deg"] == pytest.approx(40.0)
    assert s["mean_chatter"] == pytest.approx(0.025)
    assert s["mean_return"] == pytest.approx(80.0)
    assert s["median_final_position_error_m"] == pytest.approx(0.065)
    json.dumps(s, allow_nan=False)


def test_summarize_without_settle_times_or_episodes() -> None:
    s = summarize([_episode(False, None, 10.0, 0.0, 1.0, 0.5)])
    assert s["max_settle_time_s"] is None
    assert s["mean_settle_time_s"] is None
    assert s["success_rate"] == 0.0
    empty = summarize([])
    assert empty["total"] == 0
    assert empty["success"] == 0
    assert empty["success_rate"] is None
    assert empty["max_yaw_error_deg"] is None
    json.dumps(empty, allow_nan=False)


def test_summarize_of_real_metrics() -> None:
    good = episode_metrics(make_flight(along_x(np.exp(-TIME_S))))
    bad = episode_metrics(make_flight(constant(0.5), psi_rad=0.2))
    s = summarize([good, bad])
    assert s["success"] == 1
    assert s["max_settle_time_s"] == pytest.approx(2.31)
    assert s["max_yaw_error_deg"] == pytest.approx(math.degrees(0.2))
