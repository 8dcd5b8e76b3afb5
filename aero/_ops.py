"""Arithmetic shared by scalar and batched callers.

The aero terms are written once with Python operators so that the same function takes Python floats
(the fast path of one helicopter in the MuJoCo host, about 10x quicker than numpy on tiny arrays) and
numpy arrays of any leading shape (batches). Only the branches of the piecewise inflow need a
type-aware helper; each helper is one numpy call on arrays (a batch pays numpy's fixed cost per call,
so the aero is written with as few operations as it can be, docs/DESIGN.md).
"""

from __future__ import annotations

import numpy as np


def relu(x):
    """max(x, 0), NaN kept: np.maximum for arrays (one call), max for a float."""
    if isinstance(x, np.ndarray):
        return np.maximum(x, 0.0)
    return max(x, 0.0)


def where(cond, if_true, if_false):
    """Elementwise select: np.where for arrays, a plain conditional for scalars."""
    if isinstance(cond, np.ndarray):
        return np.where(cond, if_true, if_false)
    return if_true if cond else if_false
