"""NED/FRD <-> MuJoCo (z-up world, x-forward/y-left/z-up body): one rotation of pi about x (docs/MODEL.md).

P = diag(1, -1, -1) maps NED to the MuJoCo world and FRD to the MuJoCo body; R_mujoco = P R_ned P.
Every function takes one helicopter or a batch along leading axes; both hosts (`heli_mj.Physics` and
`heli_mj.batched.BatchedHelicopter`) convert their MuJoCo state with these, so they agree to rounding.
"""

from __future__ import annotations

import numpy as np

from aero.state import EULER, FLAPPING, POSITION_NED, RATES_B, STATE_SIZE, VELOCITY_B

QPOS_POSITION, QPOS_QUAT = slice(0, 3), slice(3, 7)
"""Free-joint qpos: world position [m], quaternion (w, x, y, z)."""
QVEL_LINEAR, QVEL_ANGULAR = slice(0, 3), slice(3, 6)
"""Free-joint qvel: world linear velocity [m/s], body angular velocity [rad/s]."""

FLIP = np.array([1.0, -1.0, -1.0])
"""The diagonal of P: multiply a NED/FRD vector by it to get the MuJoCo world/body vector, and back."""


def euler_from_mujoco_quat(quat_wxyz: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) [rad] of the NED attitude from MuJoCo body quaternions (..., 4)."""
    q = np.asarray(quat_wxyz, dtype=float)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # Entries of mju_quat2Mat's matrix; the NED rotation is P R P.
    r_00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    r_10 = -(2 * (q1 * q2 + q0 * q3))
    r_20 = -(2 * (q1 * q3 - q0 * q2))
    r_21 = 2 * (q2 * q3 + q0 * q1)
    r_22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    return np.stack(
        [np.arctan2(r_21, r_22), -np.arcsin(np.clip(r_20, -1.0, 1.0)), np.arctan2(r_10, r_00)], axis=-1
    )


def mujoco_quat_from_euler(euler_rad: np.ndarray) -> np.ndarray:
    """MuJoCo body quaternions (w, x, y, z) (..., 4) of NED attitudes with ZYX Euler angles (..., 3) [rad]."""
    half = 0.5 * np.asarray(euler_rad, dtype=float)
    sf, cf = np.sin(half[..., 0]), np.cos(half[..., 0])
    st, ct = np.sin(half[..., 1]), np.cos(half[..., 1])
    sp, cp = np.sin(half[..., 2]), np.cos(half[..., 2])
    # q_ned = q_z(psi) q_y(theta) q_x(phi); conjugating by P (pi about x) flips the y and z parts.
    w = cf * ct * cp + sf * st * sp
    x = sf * ct * cp - cf * st * sp
    y = cf * st * cp + sf * ct * sp
    z = cf * ct * sp - sf * st * cp
    return np.stack([w, x, -y, -z], axis=-1)


def mujoco_rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    """Body -> world rotation matrices (..., 3, 3) of MuJoCo quaternions (..., 4) (mju_quat2Mat)."""
    q = np.asarray(quat_wxyz, dtype=float)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = (
        (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        (2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)),
        (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def mujoco_from_state(state16: np.ndarray, origin_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Free-joint qpos (..., 7) and qvel (..., 6) of 16-states (..., 16) (docs/MODEL.md order, NED/FRD).

    Args:
        state16: u v w p q r phi theta psi x y z a b c d (the flapping part is not MuJoCo's).
        origin_world_m: MuJoCo world position of the NED origin (the set-point) [m].
    """
    x = np.asarray(state16, dtype=float)
    quat = mujoco_quat_from_euler(x[..., EULER])
    rot = mujoco_rotation(quat)
    qpos = np.concatenate([origin_world_m + FLIP * x[..., POSITION_NED], quat], axis=-1)
    linear = (rot @ (FLIP * x[..., VELOCITY_B])[..., None])[..., 0]
    qvel = np.concatenate([linear, FLIP * x[..., RATES_B]], axis=-1)
    return qpos, qvel


def state_from_mujoco(
    xpos_m: np.ndarray,
    qpos: np.ndarray,
    xmat: np.ndarray,
    qvel: np.ndarray,
    flapping_rad: np.ndarray,
    origin_world_m: np.ndarray,
) -> np.ndarray:
    """16-states (..., 16) from MuJoCo's body position (..., 3), free-joint qpos (..., 7), body rotation
    xmat (..., 9), qvel (..., 6) and the flapping (..., 4) [rad] the host keeps."""
    xpos_m, qpos, qvel = np.asarray(xpos_m), np.asarray(qpos), np.asarray(qvel)
    rot = np.asarray(xmat).reshape(*np.shape(xmat)[:-1], 3, 3)
    out = np.empty((*np.shape(qpos)[:-1], STATE_SIZE))
    out[..., VELOCITY_B] = FLIP * (qvel[..., None, QVEL_LINEAR] @ rot)[..., 0, :]  # R^T v
    out[..., RATES_B] = FLIP * qvel[..., QVEL_ANGULAR]
    out[..., EULER] = euler_from_mujoco_quat(qpos[..., QPOS_QUAT])
    out[..., POSITION_NED] = FLIP * (xpos_m - origin_world_m)
    out[..., FLAPPING] = flapping_rad
    return out
