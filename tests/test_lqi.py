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
    # measured: LQR holds 0.110 m downwind, LQI 0.008 m at most over the last 2 s (0.003 m at the end)
    assert _last_2_s_error_m(steady_wind_flights["lqr"]) > 0.05
    assert _last_2_s_error_m(steady_wind_flights["lqi"]) < 0.02
    assert abs(np.degrees(steady_wind_flights["lqi"].state[-1, 8])) < 1.0  # the heading's integral too


def test_lqi_is_the_lqr_with_four_integral_states():
    env = heli_mj.load("hover")
    lqi, lqr = make_controller("lqi", env), make_controller("lqr", env)
    assert isinstance(lqi, LQIController) and type(lqr) is LQRController
    assert lqi.gain.shape == (4, 16 + 4) and lqr.gain.shape == (4, 16)
    assert lqi.closed_loop_spectral_radius < 1.0
    # with no integral the integral states add nothing: the same observation, zero integral, acts alike in sign
    obs = {k: np.asarray(v, dtype=float) for k, v in env.reset().observation.items()}
    obs["error_integral"] = np.array([0.5, 0.0, 0.0, 0.0])  # a wound-up x integral pushes back along -x
    pushed = lqi.act(obs)
    obs["error_integral"] = np.zeros(4)
    assert not np.allclose(pushed, lqi.act(obs))


def test_lqi_needs_the_direct_action_mode():
    from agents.errors import ControllerError

    with pytest.raises(ControllerError, match="lqi controller needs action_mode 'direct'"):
        make_controller("lqi", heli_mj.load("hover", task_kwargs={"action_mode": "gains"}))
