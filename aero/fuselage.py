"""Fuselage drag in the rotor downwash (3.38-3.41) and the empennage (3.34-3.37), body frame FRD."""

from __future__ import annotations

from aero.params import HeliParams


def fuselage_force(u_r, v_r, w_r, main_induced_velocity, params: HeliParams):
    """Fuselage drag (X_fus, Y_fus, Z_fus) at the CG in FRD [N], in the downwash w_r - K_lambda V_i.

    (3.38)-(3.41) with the downwash sign of docs/MODEL.md.
    """
    w_f = w_r - params.downwash_factor * main_induced_velocity
    speed = (u_r * u_r + v_r * v_r + w_f * w_f) ** 0.5
    half_rho_v = 0.5 * params.air_density_kgpm3 * speed
    return (
        -half_rho_v * params.fuselage_area_x_m2 * u_r,
        -half_rho_v * params.fuselage_area_y_m2 * v_r,
        -half_rho_v * params.fuselage_area_z_m2 * w_f,
    )


def empennage_force(u_r, v_r, w_r, q, r, main_induced_velocity, tail_induced_velocity, params: HeliParams):
    """Vertical fin side force Y_vt and horizontal stabilizer force Z_ht in FRD [N].

    The restoring form of the minimum-complexity model (docs/MODEL.md); both oppose the local flow and vanish
    when the areas are 0 (the default).
    """
    half_rho = 0.5 * params.air_density_kgpm3
    down = params.downwash_factor * main_induced_velocity
    w_vt = w_r + params.fin_x_m * q - down
    speed_vt = (u_r * u_r + w_vt * w_vt) ** 0.5
    v_vt = v_r + params.fin_x_m * r - tail_induced_velocity
    y_vt = -half_rho * params.fin_area_m2 * (params.fin_lift_slope_per_rad * speed_vt + abs(v_vt)) * v_vt
    w_ht = w_r - params.stab_x_m * q - down
    z_ht = -half_rho * params.stab_area_m2 * (params.stab_lift_slope_per_rad * abs(u_r) + abs(w_ht)) * w_ht
    return y_vt, z_ht
