"""Tip-path-plane and stabilizer-bar flapping dynamics (thesis 3.13-3.20, docs/MODEL.md)."""

from __future__ import annotations

from aero.params import HeliParams


def flapping_derivative(
    mu_x, mu_y, mu_z, mu_sq, lambda_0, p, q, a, b, c, d, d_col, d_lat, d_lon, params: HeliParams
):
    """Time derivatives (a', b', c', d') of the flapping angles [rad/s].

    Args:
        mu_x, mu_y, mu_z: air-relative advance ratios [-]; mu_sq: mu_x^2 + mu_y^2 [-].
        lambda_0: induced inflow ratio [-].
        p, q: body roll and pitch rate [rad/s].
        a, b: main rotor longitudinal / lateral flapping [rad]; c, d: stabilizer bar flapping [rad].
        d_col, d_lat, d_lon: collective and cyclic inputs [rad].
        params: model parameters.
    """
    tau_f = params.flap_time_constant_s
    tau_s = params.bar_time_constant_s
    k_u = 2.0 * params.k_mu * (4.0 / 3.0 * d_col - lambda_0)
    k_w = (
        16.0 * params.k_mu / (8.0 + params.lift_slope_per_rad * params.solidity) * mu_sq / (1.0 - 0.5 * mu_sq)
    )
    a_dot = (
        k_u * mu_x - a + k_w * mu_z + params.a_lon * (d_lon + params.k_c * c) + params.a_b * b
    ) / tau_f - q
    b_dot = (params.b_lat * (d_lat + params.k_d * d) - b - k_u * mu_y + params.b_a * a) / tau_f - p
    c_dot = (params.bar_lon_gain * d_lon - c) / tau_s - q
    d_dot = (params.bar_lat_gain * d_lat - d) / tau_s - p
    return a_dot, b_dot, c_dot, d_dot
