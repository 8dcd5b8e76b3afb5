"""RK45 reference integration of the 16-state ODE (scipy), the way the thesis stepped its model.

scipy.integrate is imported at the first integration, not with `aero`: the simulator never needs it.
"""

from __future__ import annotations

import numpy as np

from aero.params import HeliParams
from aero.rigid_body import state_derivative
from aero.validation import as_batch


def _rk45(fun, t_span, y0, **options):
    """scipy.integrate.solve_ivp with method RK45."""
    from scipy.integrate import solve_ivp

    return solve_ivp(fun, t_span, y0, method="RK45", **options)


def simulate_reference(
    x0: np.ndarray,
    u: np.ndarray,
    duration_s: float,
    times_s: np.ndarray | None = None,
    wind_ned: np.ndarray | None = None,
    params: HeliParams = HeliParams(),
    rtol: float = 1e-9,
    atol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate one helicopter from x0 under constant input u and wind with RK45.

    Args:
        x0: initial state (16,). u: constant input (4,) [rad]. duration_s: flight time [s].
        times_s: output times [s] (default: the solver's own steps).
        wind_ned: constant NED wind (3,) [m/s] or None.
        params: model parameters. rtol, atol: solver tolerances.

    Returns:
        (t[n], x[n, 16]).
    """
    x0, u, wind_ned = as_batch(x0, u, wind_ned)
    if x0.shape != (16,) or u.shape != (4,):
        raise ValueError(
            f"simulate_reference takes one state (16,) and input (4,), got {x0.shape}, {u.shape}"
        )
    sol = _rk45(
        lambda _t, x: state_derivative(x, u, wind_ned, params),
        (0.0, duration_s),
        x0,
        t_eval=times_s,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise RuntimeError(f"RK45 failed: {sol.message}")
    return sol.t, sol.y.T


def step_reference(
    x: np.ndarray,
    u: np.ndarray,
    dt_s: float,
    wind_ned: np.ndarray | None = None,
    params: HeliParams = HeliParams(),
) -> np.ndarray:
    """Advance one control step of dt_s with RK45 at scipy's default tolerances (the thesis's stepping)."""
    sol = _rk45(lambda _t, s: state_derivative(s, u, wind_ned, params), (0.0, dt_s), x)
    return sol.y[:, -1]
