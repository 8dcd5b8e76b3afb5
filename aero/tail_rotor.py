"""Tail rotor thrust (thesis 3.30-3.33, 3.55-3.59 as docs/MODEL.md resolves them)."""

from __future__ import annotations

from aero.inflow import induced_velocity
from aero.params import HeliParams


def tail_rotor_thrust(u_r, v_r, w_wake, q, r, d_ped, params: HeliParams):
    """Tail rotor thrust T_tr along +y_B [N] and its induced velocity V_itr [m/s].

    Args:
        u_r, v_r: air-relative body velocity at the CG [m/s].
        w_wake: air-relative w at the CG in the main rotor's downwash, w_r - K_lambda V_i [m/s].
        q, r: body pitch and yaw rate [rad/s].
        d_ped: pedal (tail rotor pitch) [rad].
        params: model parameters.
    """
    x_tr = params.tail_hub_x_m
    v_t = v_r + x_tr * r
    w_t = w_wake - x_tr * q
    inplane_sq = u_r * u_r + w_t * w_t  # the tail disc's plane is x-z
    v_itr = induced_velocity(params.tail_hover_induced_velocity_mps, v_t, inplane_sq, params.inflow)
    tip = params.tail_tip_speed_mps
    k = params.k_tail_thrust_n
    # -k (v_t - V_itr) / tip - k ((u^2 + w_t^2) / tip^2 + 2/3) d_ped, the advance ratios over Omega_tr R_tr.
    thrust = k / tip * (v_itr - v_t) - k * (inplane_sq / (tip * tip) + 2.0 / 3.0) * d_ped
    return thrust, v_itr
