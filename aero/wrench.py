"""The total aerodynamic wrench on the fuselage and the flapping rates, from one body-frame state."""

from __future__ import annotations

from typing import NamedTuple

from aero.flapping import flapping_derivative
from aero.fuselage import empennage_force, fuselage_force
from aero.inflow import induced_velocity
from aero.main_rotor import main_rotor_thrust_torque
from aero.params import HeliParams
from aero.tail_rotor import tail_rotor_thrust


class AeroOutput(NamedTuple):
    """Aero forces (FRD, at the CG), moments about the CG, flapping rates and rotor quantities.

    Every field is a float or an array of the caller's batch shape.
    """

    fx_n: object
    fy_n: object
    fz_n: object
    mx_nm: object
    my_nm: object
    mz_nm: object
    a_dot: object  # rad/s
    b_dot: object
    c_dot: object
    d_dot: object
    thrust_n: object  # main rotor T, along -z_B
    torque_nm: object  # main rotor Q, about +z_B
    tail_thrust_n: object  # T_tr, along +y_B
    induced_velocity_mps: object  # V_i
    tail_induced_velocity_mps: object  # V_itr


def aero_wrench(
    u_r, v_r, w_r, p, q, r, a, b, c, d, d_col, d_lat, d_lon, d_ped, params: HeliParams
) -> AeroOutput:
    """Aerodynamic force and moment on the helicopter (3.21-3.24, 3.42-3.45) and flapping rates.

    Gravity is not included (the integrator adds it). Inputs are floats or broadcastable arrays.

    Args:
        u_r, v_r, w_r: air-relative body velocity, FRD [m/s] (body velocity minus body-frame wind).
        p, q, r: body angular rates [rad/s].
        a, b, c, d: main rotor and stabilizer bar flapping [rad].
        d_col, d_lat, d_lon, d_ped: control inputs [rad].
        params: model parameters.
    """
    tip = params.tip_speed_mps
    mu_x = u_r / tip
    mu_y = v_r / tip
    mu_z = w_r / tip
    v_i = induced_velocity(
        params.hover_induced_velocity_mps, w_r, (u_r * u_r + v_r * v_r) ** 0.5, params.inflow
    )
    lambda_0 = v_i / tip
    thrust, torque = main_rotor_thrust_torque(mu_x, mu_y, mu_z, lambda_0, d_col, d_lat, d_lon, params)
    tail_thrust, v_itr = tail_rotor_thrust(u_r, v_r, w_r, q, r, v_i, d_ped, params)
    x_fus, y_fus, z_fus = fuselage_force(u_r, v_r, w_r, v_i, params)
    y_vt, z_ht = empennage_force(u_r, v_r, w_r, q, r, v_i, v_itr, params)
    a_dot, b_dot, c_dot, d_dot = flapping_derivative(
        mu_x, mu_y, mu_z, lambda_0, p, q, a, b, c, d, d_col, d_lat, d_lon, params
    )
    hub_arm = params.hub_stiffness_nmprad - thrust * params.hub_height_m
    return AeroOutput(  # positional: this runs every physics step
        -a * thrust + x_fus,
        b * thrust + tail_thrust + y_fus + y_vt,
        -thrust + z_fus + z_ht,
        hub_arm * b - params.fin_z_m * y_vt,
        hub_arm * a - params.stab_x_m * z_ht,
        torque + tail_thrust * params.tail_arm_m + params.fin_x_m * y_vt,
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
