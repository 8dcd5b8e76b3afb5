"""Hover trim and linearisation of the reference ODE."""

from __future__ import annotations

import numpy as np
from scipy.optimize import root

from aero.params import HeliParams
from aero.rigid_body import state_derivative
from aero.state import FLAPPING, STATE_SIZE, TILT, VELOCITIES_B
from aero.validation import as_batch

# Unknowns of the hover trim: the 4 inputs, roll and pitch, and the 4 flapping angles.
_TRIM_STATE_IDX = (*range(STATE_SIZE)[TILT], *range(STATE_SIZE)[FLAPPING])
# Residuals: translational and rotational accelerations and flapping rates.
_TRIM_RESIDUAL_IDX = (*range(STATE_SIZE)[VELOCITIES_B], *range(STATE_SIZE)[FLAPPING])


def hover_trim(
    params: HeliParams = HeliParams(), wind_ned: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Hover trim: the state and input that hold the helicopter still at the origin, heading north, in
    still air or in a steady wind_ned (3,) [m/s].

    Solves for (d_col, d_lat, d_lon, d_ped, phi, theta, a, b, c, d) with all velocities and rates zero
    and psi = 0 so that every acceleration and flapping rate vanishes.

    Returns:
        (x_trim[16], u_trim[4]).

    Raises:
        RuntimeError: if the solver does not converge.
    """

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.zeros(STATE_SIZE)
        x[list(_TRIM_STATE_IDX)] = z[4:]
        return x, z[:4]

    def residual(z: np.ndarray) -> np.ndarray:
        x, u = unpack(z)
        return state_derivative(x, u, wind_ned, params=params)[list(_TRIM_RESIDUAL_IDX)]

    z0 = np.zeros(10)
    z0[0] = params.hover_collective_rad
    z0[3] = -0.14
    sol = root(residual, z0, method="hybr", options={"xtol": 1e-13})
    if np.max(np.abs(residual(sol.x))) > 1e-9:
        raise RuntimeError(f"hover trim did not converge: {sol.message}")
    return unpack(sol.x)


def linearize(
    x: np.ndarray,
    u: np.ndarray,
    params: HeliParams = HeliParams(),
    step: float = 1e-6,
    wind_ned: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A = d f / d x (..., 16, 16) and B = d f / d u (..., 16, 4) by central differences.

    Args:
        x: state (..., 16); u: input (..., 4) [rad].
        params: model parameters.
        step: finite-difference step in each coordinate [state/input units].
        wind_ned: a steady wind (3,) [m/s] the helicopter flies in (None: still air).
    """
    x, u, _ = as_batch(x, u)
    lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    x = np.broadcast_to(x, (*lead, 16))[..., None, :]
    u = np.broadcast_to(u, (*lead, 4))[..., None, :]

    def jacobian(perturb_x: bool, n: int) -> np.ndarray:
        delta = step * np.eye(n)
        xp, xm = (x + delta, x - delta) if perturb_x else (x, x)
        up, um = (u, u) if perturb_x else (u + delta, u - delta)
        cols = (
            state_derivative(xp, up, wind_ned, params=params)
            - state_derivative(xm, um, wind_ned, params=params)
        ) / (2 * step)
        return np.swapaxes(cols, -1, -2)

    return jacobian(True, 16), jacobian(False, 4)
