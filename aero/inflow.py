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
    half = 0.5 * va
    quarter_sq = half * half  # V_a^2 / 4, shared by the two momentum-theory branches
    climb = (quarter_sq + 1.0) ** 0.5 - half
    ring = 1.0 - half + (25.0 / 12.0 + 7.0 / 6.0 * va) * (va * va)
    brake = -half - relu(quarter_sq - 1.0) ** 0.5
    return where(va >= 0.0, climb, where(va <= -2.0, brake, ring))


def inflow_ratio_fit(climb_ratio):
    """The thesis's regression fit of v_a (3.61) [-]; kept as an option (it destabilises hover heave)."""
    s = 1.28 * climb_ratio + 1.45
    return 4.055 / (s * s + 1.7) + 0.066


def inflow_ratio(climb_ratio, model: str = "exact"):
    """v_a(V_a) for the chosen inflow model, "exact" (3.54) or "fit" (3.61)."""
    return inflow_ratio_exact(climb_ratio) if model == "exact" else inflow_ratio_fit(climb_ratio)


def induced_velocity(hover_velocity, axial_velocity, inplane_speed_sq, model: str = "exact"):
    """Rotor induced velocity V_i = V_h v_a(V_a) / sqrt(1 + mu_bar^2) (3.49 with docs/MODEL.md's V_h) [m/s].

    Args:
        hover_velocity: V_h, the hover induced velocity [m/s]; its sign sets the sign of the result.
        axial_velocity: air velocity along the rotor axis, positive in the direction of V_h [m/s]
            (for the main rotor w_r: V_a = -w_r / V_h).
        inplane_speed_sq: square of the air speed in the rotor plane [m^2/s^2]
            (mu_bar^2 = inplane_speed_sq / V_h^2); squared, as every caller has it.
        model: "exact" or "fit".
    """
    v_a = inflow_ratio(axial_velocity / -hover_velocity, model)
    return hover_velocity * v_a / (1.0 + inplane_speed_sq / (hover_velocity * hover_velocity)) ** 0.5
