"""NED/FRD <-> MuJoCo (z-up world, x-forward/y-left/z-up body): one rotation of pi about x (docs/MODEL.md).

P = diag(1, -1, -1) maps NED to the MuJoCo world and FRD to the MuJoCo body; R_mujoco = P R_ned P.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

FLIP = np.array([1.0, -1.0, -1.0])
"""The diagonal of P: multiply a NED/FRD vector by it to get the MuJoCo world/body vector, and back."""


def euler_from_mujoco_quat(quat_wxyz: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) [rad] of the NED attitude from a MuJoCo body quaternion."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    r_ned = FLIP[:, None] * mat.reshape(3, 3) * FLIP[None, :]
    return np.array(
        [
            math.atan2(r_ned[2, 1], r_ned[2, 2]),
            -math.asin(max(-1.0, min(1.0, r_ned[2, 0]))),
            math.atan2(r_ned[1, 0], r_ned[0, 0]),
        ]
    )


def mujoco_quat_from_euler(euler_rad: np.ndarray) -> np.ndarray:
    """MuJoCo body quaternion (w, x, y, z) of the NED attitude with ZYX Euler angles (phi, theta, psi)."""
    from aero import rotation_body_to_ned

    r_mj = FLIP[:, None] * rotation_body_to_ned(euler_rad) * FLIP[None, :]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, r_mj.reshape(9))
    return quat
