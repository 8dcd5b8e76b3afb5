"""Induced velocity of the main and tail rotors (thesis 3.49-3.62, docs/MODEL.md)."""

from __future__ import annotations

from aero._ops import relu, where


def inflow_ratio_exact(climb_ratio):
    """Normalised induced velocity v_a(V_a), piecewise momentum theory (3.54) [-].

    Args:
        climb_ratio: V_a, axial climb speed over the hover induced velocity [-] (float or array).

    Returns:
        v_a = V_i / V_h at zero advance ratio: the momentum-theory branches for climb (V_a >= 0) and
        windmill brake (V_a <= -2), the cubic of (3.54) in the vortex-ring region between them.
    """
    va = climb_ratio
    climb = -0.5 * va + (0.25 * va * va + 1.0) ** 0.5
    ring = 1.0 - 0.5 * va + 25.0 / 12.0 * va * va + 7.0 / 6.0 * va * va * va
    brake = -0.5 * va - relu(0.25 * va * va - 1.0) ** 0.5
    return where(va >= 0.0, climb, where(va <= -2.0, brake, ring))


def inflow_ratio_fit(climb_ratio):
    """The thesis's regression fit of v_a (3.61) [-]; kept as an option (it destabilises hover heave)."""
    s = 1.28 * climb_ratio + 1.45
    return 4.055 / (s * s + 1.7) + 0.066


def inflow_ratio(climb_ratio, model: str = "exact"):
    """v_a(V_a) for the chosen inflow model, "exact" (3.54) or "fit" (3.61)."""
    return inflow_ratio_exact(climb_ratio) if model == "exact" else inflow_ratio_fit(climb_ratio)


def induced_velocity(hover_velocity, axial_velocity, inplane_speed, model: str = "exact"):
    """Rotor induced velocity V_i = V_h v_a(V_a) / sqrt(1 + mu_bar^2) (3.49 with docs/MODEL.md's V_h) [m/s].

    Args:
        hover_velocity: V_h, the hover induced velocity [m/s]; its sign sets the sign of the result.
        axial_velocity: air velocity along the rotor axis, positive in the direction of V_h [m/s]
            (for the main rotor w_r: V_a = -w_r / V_h).
        inplane_speed: air speed in the rotor plane [m/s] (mu_bar = inplane_speed / |V_h|).
        model: "exact" or "fit".
    """
    v_a = inflow_ratio(-axial_velocity / hover_velocity, model)
    mu_bar_sq = inplane_speed * inplane_speed / (hover_velocity * hover_velocity)
    return hover_velocity * v_a / (1.0 + mu_bar_sq) ** 0.5
