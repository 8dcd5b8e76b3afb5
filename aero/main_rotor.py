"""Main rotor thrust and torque by blade-element theory (thesis 3.25-3.29, 3.46-3.48)."""

from __future__ import annotations

from aero.params import HeliParams


def main_rotor_thrust_torque(mu_x, mu_y, mu_sq, inflow, d_col, d_lat, d_lon, params: HeliParams):
    """Main rotor thrust T [N] (along -z_B) and torque Q [N m] (about +z_B on the fuselage).

    Args:
        mu_x, mu_y: air-relative body velocity over the tip speed Omega R [-] (3.15).
        mu_sq: mu_x^2 + mu_y^2 [-].
        inflow: mu_z - lambda_0, the axial flow through the disc over Omega R [-] (3.27).
        d_col, d_lat, d_lon: collective, lateral and longitudinal cyclic [rad].
        params: model parameters.
    """
    k_t = params.k_thrust_n
    k_q = params.k_torque_nm
    c_la = params.lift_slope_per_rad
    cyclic = mu_x * d_lon - mu_y * d_lat
    disc = mu_sq + 2.0 / 3.0
    thrust = k_t * (params.lift_coeff_zero * disc + c_la * inflow) + k_t * c_la * (disc * d_col + cyclic)
    torque = k_q * (params.drag_coeff_zero / c_la * (mu_sq + 1.0) - 2.0 * inflow * inflow) - k_q * inflow * (
        4.0 / 3.0 * d_col + cyclic
    )
    return thrust, torque
