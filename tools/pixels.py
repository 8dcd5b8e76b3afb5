"""The browser check's pixel statistics: where the 3-D view sits in a screenshot and how it differs from the
viewer's empty state."""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

THREE_D_REGION = (0.02, 0.12, 0.55, 0.85)
"""The part of the page (left, top, right, bottom as fractions) inside the 3-D view of a heli recording's
blueprint with the side panels hidden: the view spans the left 3/5 of the page, under its title bar."""

PIXEL_DIFF_LEVEL = 24
"""A pixel differs from the empty state when a colour channel differs by more than this (0-255)."""

MIN_CHANGED_FRACTION = 0.01
"""The least fraction of the 3-D view's pixels that must differ from the empty state."""

MIN_PIXEL_STD = 3.0
"""The least standard deviation of the 3-D view's grey levels (0-255): below, the view is blank."""


def png_pixels(png: bytes) -> np.ndarray:
    """The (h, w, 3) uint8 pixels of a PNG."""
    import imageio.v3 as iio

    return np.asarray(iio.imread(io.BytesIO(png)))[..., :3]


def region_pixels(pixels: np.ndarray, region: Sequence[float] = THREE_D_REGION) -> np.ndarray:
    """The part of a screenshot inside region (left, top, right, bottom as fractions)."""
    h, w = pixels.shape[:2]
    left, top, right, bottom = region
    return pixels[int(top * h) : int(bottom * h), int(left * w) : int(right * w)]


def compare(
    pixels: np.ndarray, empty: np.ndarray, region: Sequence[float] = THREE_D_REGION
) -> tuple[float, float]:
    """(fraction of region's pixels that differ from empty, std of region's grey levels in pixels)."""
    a = region_pixels(pixels, region).astype(np.int16)
    b = region_pixels(empty, region).astype(np.int16)
    if a.shape != b.shape:
        raise ValueError(f"screenshots of different sizes: {a.shape} and {b.shape}")
    changed = float(np.mean(np.any(np.abs(a - b) > PIXEL_DIFF_LEVEL, axis=-1)))
    return changed, float(a.mean(axis=-1).std())
