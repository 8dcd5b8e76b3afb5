"""Input checks for aero's public array functions: shapes named in the message, finite values."""

from __future__ import annotations

import numpy as np


def _checked(value, size: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains a non-finite value (NaN or inf)")
    return arr


def as_batch(x, u, wind_ned=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate state (..., 16), input (..., 4) and optional wind (..., 3); return float arrays.

    Raises:
        ValueError: naming the expected shape, or a non-finite value, or leading axes that do not broadcast.
    """
    x = _checked(x, 16, "state x")
    u = _checked(u, 4, "input u")
    if wind_ned is not None:
        wind_ned = _checked(wind_ned, 3, "wind_ned")
    try:
        np.broadcast_shapes(x.shape[:-1], u.shape[:-1], () if wind_ned is None else wind_ned.shape[:-1])
    except ValueError:
        shapes = (x.shape, u.shape, None if wind_ned is None else wind_ned.shape)
        raise ValueError(f"leading (batch) axes of x, u, wind_ned do not broadcast: {shapes}") from None
    return x, u, wind_ned
