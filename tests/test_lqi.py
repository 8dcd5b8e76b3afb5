"""`lqi`: the LQR with integral action on the observed `error_integral` (agents.controllers.LQIController)."""

from __future__ import annotations

import numpy as np
import pytest

import heli_mj
from agents.controllers import LQIController, LQRController, make_controller
from heli_mj.flight import fly
from heli_mj.wind import ConstantWind

STEADY_WIND_NED_MPS = (4.0, 2.0, 0.0)


@pytest.fixture(scope="module")
def steady_wind_flights():
    """LQR and LQI from the set-point for 8 s in a steady 4.5 m/s wind, which neither is told of."""
    flights = {}
    for name in ("lqr", "lqi"):
        env = heli_mj.load(
            "hover",
            task_kwargs={"wind": ConstantWind(STEADY_WIND_NED_MPS), "start": np.zeros(3), "random": 0},
        )
        flights[name] = fly(env, make_controller(name, env).act)
    return flights


def _last_2_s_error_m(flight) -> float:
    return float(np.linalg.norm(flight.state[-66:, 9:12], axis=1).max())


def test_lqi_removes_the_steady_offset_that_lqr_keeps(steady_wind_flights):
    # measured: LQR holds 0.110 m downwind, LQI 0.0017 m at most over the last 2 s
    assert _last_2_s_error_m(steady_wind_flights["lqr"]) > 0.05
    assert _last_2_s_error_m(steady_wind_flights["lqi"]) < 0.02
    assert abs(np.degrees(steady_wind_flights["lqi"].state[-1, 8])) < 1.0  # the heading's integral too


def test_lqi_is_the_lqr_with_four_integral_states():
    env = heli_mj.load("hover")
    lqi, lqr = make_controller("lqi", env), make_controller("lqr", env)
    assert isinstance(lqi, LQIController) and type(lqr) is LQRController
    assert lqi.gain.shape == (4, 16 + 4) and lqr.gain.shape == (4, 16)
    assert lqi.closed_loop_spectral_radius < 1.0


def test_lqi_winds_nothing_up_on_the_approach_and_starts_each_episode_from_zero():
    """Conditional integration: from the 27 starts (up to 1.7 m off) LQI settles as fast as LQR (measured:
    1.92 s both; integrating all the way, as the task's clipped error_integral does, took 4.1 s); and one
    controller flies a second episode exactly as its first (its integral restarts at the reset)."""
    from agents.evaluate import evaluate

    settle = {
        c: evaluate(c, "hover", progress=False)[0]["summary"]["max_settle_time_s"] for c in ("lqr", "lqi")
    }
    assert settle["lqi"] <= 1.25 * settle["lqr"], settle
    env = heli_mj.load("hover", task_kwargs={"start": np.array([0.3, -0.2, 0.1]), "random": 0})
    lqi = make_controller("lqi", env)
    first = fly(env, lqi.act, max_steps=100)
    assert np.any(lqi.integral != 0.0)
    second = fly(env, lqi.act, max_steps=100)
    np.testing.assert_array_equal(first.state, second.state)


def test_lqi_needs_the_direct_action_mode():
    from agents.errors import ControllerError

    with pytest.raises(ControllerError, match="lqi controller needs action_mode 'direct'"):
        make_controller("lqi", heli_mj.load("hover", task_kwargs={"action_mode": "gains"}))
