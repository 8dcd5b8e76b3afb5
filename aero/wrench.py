"""The total aerodynamic wrench on the fuselage and the flapping rates, from one body-frame state."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aero.flapping import flapping_derivative
from aero.fuselage import empennage_force, fuselage_force
from aero.inflow import induced_velocity
from aero.main_rotor import main_rotor_thrust_torque
from aero.params import HeliParams
from aero.tail_rotor import tail_rotor_thrust

Value = float | np.ndarray
"""One helicopter's value (a Python float) or a batch's (an array of the caller's batch shape)."""


class AeroOutput(NamedTuple):
    """Aero forces (FRD, at the CG), moments about the CG, flapping rates and rotor quantities.

    Every field is a float or an array of the caller's batch shape (Value).
    """

    fx_n: Value  # force along x_B [N]
    fy_n: Value  # force along y_B [N]
    fz_n: Value  # force along z_B [N]
    mx_nm: Value  # moment about x_B [N m]
    my_nm: Value  # moment about y_B [N m]
    mz_nm: Value  # moment about z_B [N m]
    a_dot: Value  # flapping rates [rad/s]
    b_dot: Value
    c_dot: Value
    d_dot: Value
    thrust_n: Value  # main rotor T, along -z_B [N]
    torque_nm: Value  # main rotor Q, about +z_B [N m]
    tail_thrust_n: Value  # T_tr, along +y_B [N]
    induced_velocity_mps: Value  # V_i [m/s]
    tail_induced_velocity_mps: Value  # V_itr [m/s]


def aero_wrench(
    u_r, v_r, w_r, p, q, r, a, b, c, d, d_col, d_lat, d_lon, d_ped, params: HeliParams
) -> AeroOutput:
    """Aerodynamic force and moment on the helicopter (3.21-3.24, 3.42-3.45) and flapping rates.

    Gravity is not included (the integrator adds it). Inputs are floats or broadcastable arrays. Written with
    as few array operations as the equations allow (shared subexpressions, no terms that are exact zeros):
    a batch pays numpy's fixed cost per operation, and this runs every physics step.

    Args:
        u_r, v_r, w_r: air-relative body velocity, FRD [m/s] (body velocity minus body-frame wind).
        p, q, r: body angular rates [rad/s].
        a, b, c, d: main rotor and stabilizer bar flapping [rad].
        d_col, d_lat, d_lon, d_ped: control inputs [rad], as commanded: the blade pitch offsets of params
            (rigging errors, 0 nominal) are added here, so every output is what the rotor flies.
        params: model parameters.
    """
    if params.has_blade_offsets:  # 0 nominal
        d_col = d_col + params.collective_offset_rad
        d_lat = d_lat + params.lateral_offset_rad
        d_lon = d_lon + params.longitudinal_offset_rad
    tip = params.tip_speed_mps
    mu_x = u_r / tip
    mu_y = v_r / tip
    mu_z = w_r / tip
    horizontal_sq = u_r * u_r + v_r * v_r
    mu_sq = horizontal_sq / (tip * tip)
    v_i = induced_velocity(params.hover_induced_velocity_mps, w_r, horizontal_sq, params.inflow)
    lambda_0 = v_i / tip
    thrust, torque = main_rotor_thrust_torque(mu_x, mu_y, mu_sq, mu_z - lambda_0, d_col, d_lat, d_lon, params)
    w_wake = w_r - params.downwash_factor * v_i  # the main rotor's downwash at the fuselage and the tail
    tail_thrust, v_itr = tail_rotor_thrust(u_r, v_r, w_wake, q, r, d_ped, params)
    x_fus, y_fus, z_fus = fuselage_force(u_r, v_r, w_wake, horizontal_sq, params)
    a_dot, b_dot, c_dot, d_dot = flapping_derivative(
        mu_x, mu_y, mu_z, mu_sq, lambda_0, p, q, a, b, c, d, d_col, d_lat, d_lon, params
    )
    # Flapping moment per rad of tilt [N m/rad]: hub spring K_beta plus thrust T acting at the hub (FRD z_cg).
    hub_moment_per_rad = params.hub_stiffness_nmprad - thrust * params.hub_z_m
    fy = b * thrust + tail_thrust + y_fus
    fz = z_fus - thrust
    mx = hub_moment_per_rad * b
    my = hub_moment_per_rad * a
    mz = torque + tail_thrust * params.tail_hub_x_m
    if params.has_empennage:  # off by default (areas 0): its terms would add exact zeros
        y_vt, z_ht = empennage_force(u_r, v_r, w_wake, q, r, v_itr, params)
        fy = fy + y_vt
        fz = fz + z_ht
        mx = mx - params.fin_z_m * y_vt
        my = my - params.stab_x_m * z_ht
        mz = mz + params.fin_x_m * y_vt
    return AeroOutput(  # positional: this runs every physics step
        x_fus - a * thrust,
        fy,
        fz,
        mx,
        my,
        mz,
        a_dot,
        b_dot,
        c_dot,
        d_dot,
        thrust,
        torque,
        tail_thrust,
        v_i,
        v_itr,
    )
