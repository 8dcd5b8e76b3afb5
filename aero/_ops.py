"""Arithmetic shared by scalar and batched callers.

The aero terms are written once with Python operators so that the same function takes Python floats
(the fast path of one helicopter in the MuJoCo host, about 10x quicker than numpy on tiny arrays) and
numpy arrays of any leading shape (batches). Only the branches of the piecewise inflow need a
type-aware helper.
"""

from __future__ import annotations

import numpy as np


def relu(x):
    """max(x, 0) by arithmetic, for floats and arrays alike."""
    return 0.5 * (x + abs(x))


def where(cond, if_true, if_false):
    """Elementwise select: np.where for arrays, a plain conditional for scalars."""
    if isinstance(cond, np.ndarray):
        return np.where(cond, if_true, if_false)
    return if_true if cond else if_false
