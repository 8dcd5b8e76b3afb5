"""Fuselage drag in the rotor downwash (3.38-3.41) and the empennage (3.34-3.37), body frame FRD."""

from __future__ import annotations

from aero.params import HeliParams


def fuselage_force(u_r, v_r, w_wake, horizontal_sq, params: HeliParams):
    """Fuselage drag (X_fus, Y_fus, Z_fus) at the CG in FRD [N], in the downwash w_wake = w_r - K_lambda V_i.

    (3.38)-(3.41) with the downwash sign of docs/MODEL.md. horizontal_sq: u_r^2 + v_r^2 [m^2/s^2] (the
    main rotor's in-plane speed squared, which the caller has).
    """
    half_rho_v = 0.5 * params.air_density_kgpm3 * (horizontal_sq + w_wake * w_wake) ** 0.5
    return (
        -params.fuselage_area_x_m2 * half_rho_v * u_r,
        -params.fuselage_area_y_m2 * half_rho_v * v_r,
        -params.fuselage_area_z_m2 * half_rho_v * w_wake,
    )


def empennage_force(u_r, v_r, w_wake, q, r, tail_induced_velocity, params: HeliParams):
    """Vertical fin side force Y_vt and horizontal stabilizer force Z_ht in FRD [N].

    The restoring form of the minimum-complexity model (docs/MODEL.md); both oppose the local flow and vanish
    when the areas are 0 (the default, where `aero_wrench` skips them). w_wake: w_r - K_lambda V_i [m/s].
    """
    half_rho = 0.5 * params.air_density_kgpm3
    w_vt = w_wake + params.fin_x_m * q
    speed_vt = (u_r * u_r + w_vt * w_vt) ** 0.5
    v_vt = v_r + params.fin_x_m * r - tail_induced_velocity
    y_vt = -half_rho * params.fin_area_m2 * (params.fin_lift_slope_per_rad * speed_vt + abs(v_vt)) * v_vt
    w_ht = w_wake - params.stab_x_m * q
    z_ht = -half_rho * params.stab_area_m2 * (params.stab_lift_slope_per_rad * abs(u_r) + abs(w_ht)) * w_ht
    return y_vt, z_ht
