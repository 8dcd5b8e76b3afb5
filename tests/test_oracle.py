"""`lqr_oracle`: the LQR told each episode's true airframe and steady wind (agents.controllers)."""

from __future__ import annotations

import numpy as np

import aero
import heli_mj
from agents.controllers import OracleLQRController, make_controller
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import fly
from heli_mj.wind import ConstantWind


def test_the_oracle_is_the_lqr_where_there_is_nothing_to_tell():
    env = heli_mj.load("hover", task_kwargs={"random": 3})
    oracle, lqr = make_controller("lqr_oracle", env), make_controller("lqr", env)
    assert isinstance(oracle, OracleLQRController)
    obs = env.reset().observation
    np.testing.assert_allclose(oracle.act(obs), lqr.act(obs), atol=1e-9)


def test_the_oracle_designs_on_each_helicopters_true_airframe():
    env = BatchedEnvironment("hover", n=3, airframe_spread=0.2, seeds=[1, 2, 3])
    obs = env.reset()
    airframes, steady = env.truth()
    assert len({a.mass_kg for a in airframes}) == 3 and np.all(steady == 0.0)
    # the airframes the physics flies (the batched host's own record of each episode's draw)
    assert [a.mass_kg for a in airframes] == [a.mass_kg for a in env.episode_airframes]
    oracle = make_controller("lqr_oracle", env)
    action = oracle.act(obs)
    for i, params in enumerate(airframes):  # row i, by hand: its own trim and gain
        _, u_trim = aero.hover_trim(params)
        mine = OracleLQRController(oracle.action_span_rad, truth=lambda p=params: ([p], np.zeros((1, 3))),
                                   command_trim=env.definition.u_trim)  # fmt: skip
        one = {k: v[i] for k, v in obs.items()}
        np.testing.assert_allclose(action[i], mine.act(one), atol=1e-12)
        assert not np.allclose(u_trim, env.definition.u_trim)  # another airframe trims elsewhere
    assert not np.allclose(action, make_controller("lqr", env).act(obs))


def test_the_oracle_told_a_steady_wind_holds_the_set_point_where_lqr_is_blown_off():
    errors = {}
    for name in ("lqr", "lqr_oracle"):
        env = heli_mj.load("hover", task_kwargs={"wind": ConstantWind((4.0, 2.0, 0.0)), "start": np.zeros(3)})
        flight = fly(env, make_controller(name, env).act)
        errors[name] = float(np.linalg.norm(flight.state[-66:, 9:12], axis=1).max())
    # measured: LQR 0.110 m, the oracle (trimmed in the wind) 2e-7 m
    assert errors["lqr"] > 0.05 and errors["lqr_oracle"] < 0.01, errors
