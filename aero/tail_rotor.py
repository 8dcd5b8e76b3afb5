"""Tail rotor thrust (thesis 3.30-3.33, 3.55-3.59 as docs/MODEL.md resolves them)."""

from __future__ import annotations

from aero.inflow import induced_velocity
from aero.params import HeliParams


def tail_rotor_thrust(u_r, v_r, w_r, q, r, main_induced_velocity, d_ped, params: HeliParams):
    """Tail rotor thrust T_tr along +y_B [N] and its induced velocity V_itr [m/s].

    Args:
        u_r, v_r, w_r: air-relative body velocity at the CG [m/s].
        q, r: body pitch and yaw rate [rad/s].
        main_induced_velocity: main rotor V_i [m/s], whose downwash reaches the tail (K_lambda).
        d_ped: pedal (tail rotor pitch) [rad].
        params: model parameters.
    """
    x_tr = params.tail_hub_x_m
    v_t = v_r + x_tr * r
    w_t = w_r - params.downwash_factor * main_induced_velocity - x_tr * q
    v_itr = induced_velocity(
        params.tail_hover_induced_velocity_mps, v_t, (u_r * u_r + w_t * w_t) ** 0.5, params.inflow
    )
    tip = params.tail_tip_speed_mps
    u_tail = u_r / tip
    v_tail = (v_t - v_itr) / tip
    w_tail = w_t / tip
    k = params.k_tail_thrust_n
    thrust = -k * v_tail - k * (u_tail * u_tail + w_tail * w_tail + 2.0 / 3.0) * d_ped
    return thrust, v_itr
