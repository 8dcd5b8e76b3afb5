"""Airframe variation: per-episode draws of the helicopter's parameters around nominal.

A real airframe is never the nominal one: its mass and inertia depend on the payload and battery, its
rotor on the blades and the governor, its rigging on the last set-up. `draw_airframe` scales each
parameter of `AIRFRAME_SCALED` by a factor drawn uniformly in [1 - spread, 1 + spread] and draws the
blade pitch offsets uniformly in +-spread * PITCH_OFFSET_RAD_PER_SPREAD, all from the task's RandomState,
in the order listed. Controllers are not told: action zero stays the nominal trim.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

import aero

AIRFRAME_SCALED = (
    "mass_kg",
    "ixx_kgm2",
    "iyy_kgm2",
    "izz_kgm2",
    "lift_slope_per_rad",
    "rotor_speed_radps",
    "tail_lift_slope_per_rad",
    "flap_time_constant_s",
    "hub_stiffness_nmprad",
    "fuselage_area_x_m2",
    "fuselage_area_y_m2",
    "fuselage_area_z_m2",
)
"""The parameters scaled by a factor in [1 - spread, 1 + spread], in draw order."""
AIRFRAME_OFFSETS = ("collective_offset_rad", "lateral_offset_rad", "longitudinal_offset_rad")
"""The blade pitch offsets drawn in +-spread * PITCH_OFFSET_RAD_PER_SPREAD [rad], after the factors."""
PITCH_OFFSET_RAD_PER_SPREAD = 0.05
"""Largest blade pitch offset per unit of spread [rad]: at spread 0.2, +-0.01 rad (0.6 deg) of rigging error."""
DEFAULT_SPREAD = 0.2
"""The robustness benchmark's spread (+-20 %)."""


def validated_spread(spread) -> float:
    """A spread as a float in [0, 0.9] (0.9 keeps every drawn parameter positive).

    Raises:
        ValueError: for anything else, naming the value.
    """
    if isinstance(spread, bool) or not isinstance(spread, numbers.Real) or not 0.0 <= float(spread) <= 0.9:
        raise ValueError(f"airframe spread must be a number in [0, 0.9], got {spread!r}")
    return float(spread)


def draw_airframe(random: np.random.RandomState, spread: float, nominal: aero.HeliParams) -> aero.HeliParams:
    """One airframe drawn around `nominal` (Python floats, so the single host keeps its fast path).

    A drawn inertia that breaks the triangle inequality (possible only for large spreads) is drawn again.
    """
    spread = validated_spread(spread)
    while True:
        factors = random.uniform(1.0 - spread, 1.0 + spread, size=len(AIRFRAME_SCALED))
        offsets = random.uniform(-1.0, 1.0, size=len(AIRFRAME_OFFSETS)) * spread * PITCH_OFFSET_RAD_PER_SPREAD
        changes = {f: float(getattr(nominal, f) * k) for f, k in zip(AIRFRAME_SCALED, factors, strict=True)}
        changes.update({f: float(v) for f, v in zip(AIRFRAME_OFFSETS, offsets, strict=True)})
        try:
            return dataclasses.replace(nominal, **changes)
        except ValueError:  # an impossible inertia
            continue


def stack_airframes(airframes: list[aero.HeliParams]) -> aero.HeliParams:
    """One HeliParams whose varied fields are (N,) arrays (the batched host's), the rest as the first's."""
    first = airframes[0]
    changes = {
        f: np.array([getattr(p, f) for p in airframes], dtype=float)
        for f in (*AIRFRAME_SCALED, *AIRFRAME_OFFSETS)
    }
    return dataclasses.replace(first, **changes)


def describe(params: aero.HeliParams) -> dict[str, float]:
    """The varied fields of one airframe, name -> value (for reports)."""
    return {f: float(getattr(params, f)) for f in (*AIRFRAME_SCALED, *AIRFRAME_OFFSETS)}


__all__ = [
    "AIRFRAME_OFFSETS",
    "AIRFRAME_SCALED",
    "DEFAULT_SPREAD",
    "PITCH_OFFSET_RAD_PER_SPREAD",
    "describe",
    "draw_airframe",
    "stack_airframes",
    "validated_spread",
]
