"""Control signs from hover trim, in the reference ODE and in the MuJoCo host (issue: flight-dynamics core)."""

from __future__ import annotations

import numpy as np
import pytest

import aero

STEP_RAD = 0.02
DURATION_S = 1.0
U, V, W, P, Q, R, PHI, THETA, PSI, X, Y, Z = range(12)


def _both(trim, input_index: int, fly_host) -> list[tuple[str, np.ndarray]]:
    """Final state deviation from trim after a +STEP_RAD step on one input, ODE and host."""
    x, u = trim
    du = np.zeros(4)
    du[input_index] = STEP_RAD
    _, xr = aero.simulate_reference(x, u + du, DURATION_S, times_s=[DURATION_S])
    _, xh = fly_host(x, u + du, DURATION_S)
    return [("reference", xr[-1] - x), ("mujoco", xh - x)]


def test_collective_climbs_and_yaws_right(trim, fly_host):
    for name, d in _both(trim, 0, fly_host):
        assert d[W] < -0.5, name  # climbing: body w < 0
        assert d[Z] < -0.5, name  # NED z falls
        assert d[R] > 0.1 and d[PSI] > 0.05, name  # main rotor torque reaction: nose right


def test_lateral_cyclic_rolls_right_and_drifts_right(trim, fly_host):
    for name, d in _both(trim, 1, fly_host):
        assert d[PHI] > 0.1 and d[P] > 0.05, name
        assert d[Y] > 0.2, name


def test_longitudinal_cyclic_pitches_up_and_drifts_back(trim, fly_host):
    for name, d in _both(trim, 2, fly_host):
        assert d[THETA] > 0.1 and d[Q] > 0.05, name
        assert d[X] < -0.2, name


def test_pedal_yaws_right(trim, fly_host):
    for name, d in _both(trim, 3, fly_host):
        assert d[R] > 0.3 and d[PSI] > 0.1, name


@pytest.mark.parametrize("i", range(4))
def test_negative_steps_reverse_the_response(trim, i):
    x, u = trim
    du = np.zeros(4)
    du[i] = STEP_RAD
    up = aero.simulate_reference(x, u + du, 0.3, times_s=[0.3])[1][-1] - x
    down = aero.simulate_reference(x, u - du, 0.3, times_s=[0.3])[1][-1] - x
    k = [R, P, Q, R][i]
    assert np.sign(up[k]) == -np.sign(down[k]) != 0
