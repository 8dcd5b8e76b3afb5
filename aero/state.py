"""The 16-state and 4-input layouts (docs/MODEL.md "Frames and states"): names and named slices.

Index a state array of shape (..., 16) with these instead of raw numbers: `x[..., POSITION_NED]` is the
NED position [m] of one helicopter or of a batch along leading axes.
"""

from __future__ import annotations

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "x", "y", "z", "a", "b", "c", "d")
"""State order: body velocity [m/s], body rates [rad/s], ZYX Euler [rad], NED position [m], flapping [rad]."""
INPUT_NAMES = ("d_col", "d_lat", "d_lon", "d_ped")
"""Input order: collective, lateral cyclic, longitudinal cyclic, pedal [rad]."""
STATE_SIZE = len(STATE_NAMES)
INPUT_SIZE = len(INPUT_NAMES)

VELOCITY_B = slice(0, 3)
"""(u, v, w): CG velocity in the body frame FRD [m/s]."""
RATES_B = slice(3, 6)
"""(p, q, r): body angular rates in FRD [rad/s]."""
VELOCITIES_B = slice(0, 6)
"""(u, v, w, p, q, r): body velocity [m/s] and rates [rad/s] together."""
EULER = slice(6, 9)
"""(phi, theta, psi): ZYX Euler angles of the body in NED [rad]."""
TILT = slice(6, 8)
"""(phi, theta): roll and pitch [rad]."""
PSI = 8
"""psi: heading [rad] (an index, so x[..., PSI] has the batch shape)."""
POSITION_NED = slice(9, 12)
"""(x, y, z): CG position relative to the set-point in NED [m]."""
FLAPPING = slice(12, 16)
"""(a, b, c, d): main-rotor and stabilizer-bar flapping [rad]."""
RIGID_BODY = slice(0, 12)
"""The rigid-body part of the state (velocity, rates, attitude, position)."""

STATE_INDEX = {name: i for i, name in enumerate(STATE_NAMES)}
"""Column of each named state."""

__all__ = [
    "EULER",
    "FLAPPING",
    "INPUT_NAMES",
    "INPUT_SIZE",
    "POSITION_NED",
    "PSI",
    "RATES_B",
    "RIGID_BODY",
    "STATE_INDEX",
    "STATE_NAMES",
    "STATE_SIZE",
    "TILT",
    "VELOCITIES_B",
    "VELOCITY_B",
]
