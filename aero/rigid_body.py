"""The 16-state reference ODE (MODEL.md): aero wrench + 6-DOF rigid body in NED/FRD, batched."""

from __future__ import annotations

import numpy as np

from aero.params import HeliParams
from aero.state import EULER, FLAPPING, RATES_B, VELOCITY_B
from aero.validation import as_batch
from aero.wrench import AeroOutput, aero_wrench


def rotation_body_to_ned(euler: np.ndarray) -> np.ndarray:
    """R_bI from ZYX Euler angles (phi, theta, psi) [rad], shape (..., 3) -> (..., 3, 3)."""
    euler = np.asarray(euler, dtype=float)
    sf, cf = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    st, ct = np.sin(euler[..., 1]), np.cos(euler[..., 1])
    sp, cp = np.sin(euler[..., 2]), np.cos(euler[..., 2])
    rows = (
        (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        (-st, sf * ct, cf * ct),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def _air_velocity_body(x: np.ndarray, wind_ned: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame air-relative velocity (..., 3) and R_bI (..., 3, 3)."""
    rot = rotation_body_to_ned(x[..., EULER])
    vel_b = x[..., VELOCITY_B]
    if wind_ned is None:
        return vel_b, rot
    wind_b = np.einsum("...ji,...j->...i", rot, wind_ned)  # R_bI^T W_I
    return vel_b - wind_b, rot


def aero_outputs(
    x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray | None = None, params: HeliParams = HeliParams()
) -> AeroOutput:
    """The aero wrench, flapping rates and rotor quantities at state x, input u (batched like x)."""
    x, u, wind_ned = as_batch(x, u, wind_ned)
    vel_air_b, _ = _air_velocity_body(x, wind_ned)
    return aero_wrench(
        vel_air_b[..., 0], vel_air_b[..., 1], vel_air_b[..., 2],
        *np.moveaxis(x[..., RATES_B], -1, 0),
        *np.moveaxis(x[..., FLAPPING], -1, 0),
        *(u[..., i] for i in range(4)),
        params,
    )  # fmt: skip


def state_derivative(
    x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray | None = None, params: HeliParams = HeliParams()
) -> np.ndarray:
    """dx/dt of the 16-state model (MODEL.md state order), batched over leading axes.

    Args:
        x: state (..., 16) in the order of STATE_NAMES.
        u: input (..., 4) [rad] in the order of INPUT_NAMES.
        wind_ned: wind velocity in NED (..., 3) [m/s], or None for still air.
        params: model parameters.

    Returns:
        x_dot with the broadcast leading shape of the arguments and last axis 16.

    Raises:
        ValueError: on a wrong shape or a non-finite value.
    """
    x, u, wind_ned = as_batch(x, u, wind_ned)
    vel_air_b, rot = _air_velocity_body(x, wind_ned)
    uu, vv, ww = np.moveaxis(x[..., VELOCITY_B], -1, 0)
    p, q, r = np.moveaxis(x[..., RATES_B], -1, 0)
    phi, theta, _ = np.moveaxis(x[..., EULER], -1, 0)
    out = aero_wrench(
        vel_air_b[..., 0], vel_air_b[..., 1], vel_air_b[..., 2],
        p, q, r, *np.moveaxis(x[..., FLAPPING], -1, 0),
        u[..., 0], u[..., 1], u[..., 2], u[..., 3], params,
    )  # fmt: skip
    m = params.mass_kg
    g = params.gravity_mps2
    ixx, iyy, izz = params.inertia_diag_kgm2
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    # Translational: V' = (F + R_bI^T (0, 0, m g)) / m - omega x V.
    u_dot = out.fx_n / m - g * st + r * vv - q * ww
    v_dot = out.fy_n / m + g * sf * ct + p * ww - r * uu
    w_dot = out.fz_n / m + g * cf * ct + q * uu - p * vv
    # Rotational: omega' = I^-1 (M - omega x I omega), I diagonal.
    p_dot = (out.mx_nm - (izz - iyy) * q * r) / ixx
    q_dot = (out.my_nm - (ixx - izz) * r * p) / iyy
    r_dot = (out.mz_nm - (iyy - ixx) * p * q) / izz
    # ZYX Euler kinematics.
    yaw_rate_term = q * sf + r * cf
    phi_dot = p + yaw_rate_term * st / ct
    theta_dot = q * cf - r * sf
    psi_dot = yaw_rate_term / ct
    pos_dot = np.einsum("...ij,...j->...i", rot, x[..., VELOCITY_B])
    shape = np.broadcast_shapes(np.shape(u_dot), np.shape(out.a_dot))
    cols = [u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, phi_dot, theta_dot, psi_dot,
            pos_dot[..., 0], pos_dot[..., 1], pos_dot[..., 2], out.a_dot, out.b_dot, out.c_dot, out.d_dot]  # fmt: skip
    return np.stack([np.broadcast_to(c, shape) for c in cols], axis=-1)
