"""The thesis's 27 start points (section 3.3.1): NED offsets from the set-point in {-1, 0, 1}^3 m."""

from __future__ import annotations

import itertools

import numpy as np

START_POINTS_NED = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)))
"""(27, 3) NED start offsets [m], in lexicographic (x, y, z) order; index 13 is the centre (0, 0, 0)."""
