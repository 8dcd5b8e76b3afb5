"""The MuJoCo host: a dm_control Physics that applies the `aero` wrench at every physics step."""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np
from dm_control.mujoco import engine

import aero
from aero.state import FLAPPING, STATE_SIZE
from heli_mj.actuators import ServoActuators, servo_step
from heli_mj.frames import (
    FLIP,
    QPOS_QUAT,
    QVEL_ANGULAR,
    QVEL_LINEAR,
    euler_from_mujoco_quat,
    mujoco_from_state,
    state_from_mujoco,
)
from heli_mj.model_build import (  # MODELS_DIR and SCENE_XML re-exported: their home is model_build
    BODY,
    MODELS_DIR,  # noqa: F401
    SCENE_XML,  # noqa: F401
    resolve,
    scene_physics_model,
)

ROOT_JOINT = "root"
"""Its free joint."""
SETPOINT_SITE = "setpoint"
"""The hover set-point site of models/scene.xml: NED positions are offsets from it (heli_mj/frames.py)."""
_FLAP = slice(0, 4)  # userdata: a, b, c, d [rad]
_WIND = slice(4, 7)  # userdata: NED wind [m/s]


def named_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of a named model element, failing loudly: mj_name2id returns -1 for a missing name, which used
    as an index silently picks the last element.

    Raises:
        KeyError: the model has no element of that kind and name.
    """
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise KeyError(f"the model has no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return index


def setpoint_world(model: mujoco.MjModel) -> np.ndarray:
    """The set-point site's position in the MuJoCo world [m] (3,), a copy (the one lookup of the site)."""
    return model.site_pos[named_id(model, mujoco.mjtObj.mjOBJ_SITE, SETPOINT_SITE)].copy()


def check_cg_at_origin(model: mujoco.MjModel, body_id: int) -> None:
    """Refuse a helicopter body whose CG is not its frame's origin: `joint_force` puts the aero moment on the
    free joint as it stands, which is the moment about the CG only there.

    Raises:
        ValueError: the body's inertial pos is not (0, 0, 0).
    """
    if np.any(model.body_ipos[body_id] != 0.0):
        raise ValueError(
            f"the helicopter's <inertial pos> must be 0 0 0 (its CG at the body frame's origin), got "
            f"{model.body_ipos[body_id].tolist()}: the aero wrench goes in as the free joint's generalized force"
        )


def set_free_body_inertia(model, body_ids: np.ndarray, mass_kg: np.ndarray, inertia_kgm2: np.ndarray) -> None:
    """Write mass (k,) [kg] and principal inertia (k, 3) [kg m^2] of free bodies whose CG is their frame's
    origin (check_cg_at_origin), and the constants MuJoCo derives from them at compile time.

    MuJoCo's dynamics read those derived constants (dof_M0, body_subtreemass, the inverse weights), so a
    mass or inertia written at run time alone changes nothing; `mj_setConst` derives them again but costs
    seconds for the batched model's thousands of bodies. For a free body they are plain: its dofs' M0 is
    (m, m, m, I1, I2, I3), its subtree's mass its own, its inverse weights 1/m and the mean of 1/I
    (tests/test_host.py checks this against mj_setConst).
    """
    ids = np.asarray(body_ids, dtype=int)
    mass = np.asarray(mass_kg, dtype=float).reshape(len(ids))
    inertia = np.asarray(inertia_kgm2, dtype=float).reshape(len(ids), 3)
    model.body_mass[ids] = mass
    model.body_inertia[ids] = inertia
    dofs = model.body_dofadr[ids][:, None] + np.arange(6)
    model.dof_M0[dofs] = np.concatenate([np.repeat(mass[:, None], 3, axis=1), inertia], axis=1)
    rotational = np.mean(1.0 / inertia, axis=1)
    model.body_invweight0[ids] = np.stack([1.0 / mass, rotational], axis=1)
    model.dof_invweight0[dofs] = np.concatenate(
        [np.repeat(1.0 / mass[:, None], 3, axis=1), np.repeat(rotational[:, None], 3, axis=1)], axis=1
    )
    model.body_subtreemass[ids] = mass
    model.body_subtreemass[0] = model.body_mass.sum()


def joint_force(xmat, qvel, flapping, wind_ned, controls, params: aero.HeliParams):
    """The aero wrench as the free joint's generalized force (qfrc_applied), and the flapping rates.

    A free joint's 6 degrees of freedom are the world-frame translation and the body-frame rotation, and the
    body's CG is its frame's origin (models/heli.xml), so the force goes in as the world-frame force and the
    moment as the body-frame moment: no Jacobian for MuJoCo to apply (xfrc_applied's path) and no rotation
    of the moment here. Written with plain operators so that it takes one helicopter as Python floats (the
    single host) or N helicopters as (N,) arrays per component (the batched host), with the same operations
    in the same order.

    Args:
        xmat: the 9 entries of the body rotation (MuJoCo body -> world), row-major.
        qvel: the free joint's 6 velocities (world linear [m/s], body angular [rad/s]).
        flapping: (a, b, c, d) [rad]. wind_ned: NED wind (3) [m/s]. controls: U (4) [rad].
        params: aero parameters.

    Returns:
        ((fx, fy, fz) in the MuJoCo world [N] and (mx, my, mz) in the MuJoCo body [N m], (a', b', c', d')
        [rad/s]).
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = xmat
    vx, vy, vz, wx, wy, wz = qvel
    a, b, c, d = flapping
    wind_n, wind_e, wind_d = wind_ned
    d_col, d_lat, d_lon, d_ped = controls  # as commanded: aero adds the airframe's blade pitch offsets
    # Air-relative velocity in the MuJoCo world, then in the MuJoCo body (R^T v), then FRD.
    ax, ay, az = vx - wind_n, vy + wind_e, vz + wind_d
    u_r = r00 * ax + r10 * ay + r20 * az
    v_r = -(r01 * ax + r11 * ay + r21 * az)
    w_r = -(r02 * ax + r12 * ay + r22 * az)
    out = aero.aero_wrench(u_r, v_r, w_r, wx, -wy, -wz, a, b, c, d, d_col, d_lat, d_lon, d_ped, params)
    # FRD -> MuJoCo body (flip y, z); the force on to the world (R).
    fx, fy, fz, mx, my, mz, a_dot, b_dot, c_dot, d_dot = out[:10]
    force = (
        r00 * fx - r01 * fy - r02 * fz,
        r10 * fx - r11 * fy - r12 * fz,
        r20 * fx - r21 * fy - r22 * fz,
        mx,
        -my,
        -mz,
    )
    return force, (a_dot, b_dot, c_dot, d_dot)


class Physics(engine.Physics):
    """Helicopter physics: MuJoCo integrates the fuselage, `aero` supplies forces, moments and flapping.

    Each physics step (model.opt.timestep, explicit Euler) it reads the state, computes the aero wrench
    from the controls in data.ctrl and the wind in userdata, applies it to the free joint through qfrc_applied,
    advances the flapping states in userdata, and lets MuJoCo advance the rigid body (with MuJoCo's
    gravity). All of the state therefore lives in MjData, as dm_control expects.
    Accessors return NED/FRD quantities in SI units.
    """

    params: aero.HeliParams = aero.HeliParams()
    base_params: aero.HeliParams = aero.HeliParams()  # the base airframe's: what set_airframe(None) flies
    raise_on_warning: bool = True  # dm_control's PhysicsError on a MuJoCo warning; tasks turn it off
    servo: ServoActuators | None = None  # None: data.ctrl is the command, applied at once

    @classmethod
    def from_scene(cls, params: aero.HeliParams | None = None) -> Physics:
        """The helicopter scene of models/scene.xml with the base airframe of these aero parameters (None:
        the default airframe): its MuJoCo body and its aero (heli_mj.model_build)."""
        from aero.airframe_file import airframe_from_params

        return cls.from_airframe(None if params is None else airframe_from_params(params))

    @classmethod
    def from_airframe(cls, airframe=None) -> Physics:
        """The helicopter scene with this base airframe (an aero.airframe_file.Airframe; None: the default):
        models/scene.xml with the airframe written in by heli_mj.model_build, and its aero parameters."""
        airframe = resolve(airframe)
        physics = cls.from_model(scene_physics_model(airframe))
        physics.params = physics.base_params = airframe.params
        return physics

    def _reload_from_data(self, data) -> None:
        super()._reload_from_data(data)
        if self.model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise ValueError(
                "the helicopter host steps MuJoCo's Euler integrator itself; set integrator='Euler'"
            )
        raw = self.data.ptr
        self._body_id = named_id(self.model.ptr, mujoco.mjtObj.mjOBJ_BODY, BODY)
        check_cg_at_origin(self.model.ptr, self._body_id)
        self._qvel = raw.qvel
        self._xmat = raw.xmat[self._body_id]
        dof = self.model.ptr.jnt_dofadr[named_id(self.model.ptr, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
        self._qfrc = raw.qfrc_applied[dof : dof + 6]
        self._userdata = raw.userdata
        self._ctrl = raw.ctrl
        self._opt = self.model.ptr.opt
        self._setpoint_world = setpoint_world(self.model.ptr)
        self._command = raw.ctrl.copy()
        self._nominal_body = (
            float(self.model.body_mass[self._body_id]),
            self.model.body_inertia[self._body_id].copy(),
        )

    # -- stepping ---------------------------------------------------------------------------------

    def step(self, nstep: int = 1) -> None:
        """Advance nstep physics steps, recomputing and applying the aero wrench before each."""
        m, d = self.model.ptr, self.data.ptr
        with self.check_invalid_state() if self.raise_on_warning else contextlib.nullcontext():
            for _ in range(nstep):
                if self.servo is not None:
                    self._ctrl[:] = servo_step(self._ctrl, self._command, self._opt.timestep, self.servo)
                self._apply_aero()
                mujoco.mj_step2(m, d)
                mujoco.mj_step1(m, d)

    def _apply_aero(self) -> None:
        """Write the aero wrench (the free joint's generalized force) and advance the flapping by one Euler step.

        Plain floats, not numpy: for one helicopter this is about 10x faster (docs/DESIGN.md).
        Relies on mj_step1 having run for the current qpos/qvel (dm_control's legacy step order).
        """
        ud = self._userdata.tolist()
        force, flap_dot = joint_force(
            self._xmat.tolist(), self._qvel.tolist(), ud[0:4], ud[4:7], self._ctrl.tolist(), self.params
        )
        self._qfrc[:] = force
        dt = self._opt.timestep
        a, b, c, d = ud[0:4]
        a_dot, b_dot, c_dot, d_dot = flap_dot
        self._userdata[:4] = (a + dt * a_dot, b + dt * b_dot, c + dt * c_dot, d + dt * d_dot)

    # -- inputs -------------------------------------------------------------------------------------

    def set_controls(self, controls_rad: np.ndarray, immediate: bool = False) -> None:
        """Command U = (d_col, d_lat, d_lon, d_ped) [rad], clipped to the actuator ranges of heli.xml.

        Without a servo (the default) the command is applied at once; with one, the servo moves the
        applied controls (data.ctrl) toward it every physics step, unless `immediate` (a reset)."""
        lo, hi = self.model.actuator_ctrlrange.T
        self._command[:] = np.clip(controls_rad, lo, hi)
        if self.servo is None or immediate:
            self._ctrl[:] = self._command

    def set_airframe(self, params: aero.HeliParams | None) -> None:
        """Fly these aero parameters, with their mass and inertia on the MuJoCo body (None: the base airframe)."""
        self.params = params if params is not None else self.base_params
        mass, inertia = self._nominal_body
        if params is not None:
            mass, inertia = params.mass_kg, np.array(params.inertia_diag_kgm2, dtype=float)
        set_free_body_inertia(
            self.model.ptr, np.array([self._body_id]), np.array([mass]), np.array([inertia])
        )

    def set_wind_ned(self, wind_ned_mps: np.ndarray) -> None:
        """Set the wind velocity in NED [m/s]; it holds until set again."""
        self._userdata[_WIND] = wind_ned_mps

    def set_state(self, state16: np.ndarray) -> None:
        """Set the full 16-state of docs/MODEL.md (u v w p q r phi theta psi x y z a b c d) and recompute."""
        x = np.asarray(state16, dtype=float)
        if x.shape != (STATE_SIZE,) or not np.all(np.isfinite(x)):
            raise ValueError(f"state must be {STATE_SIZE} finite values, got shape {x.shape}")
        raw = self.data.ptr
        raw.qpos[:], raw.qvel[:] = mujoco_from_state(x, self._setpoint_world)
        self._userdata[_FLAP] = x[FLAPPING]
        self.forward()

    # -- NED/FRD accessors ---------------------------------------------------------------------------

    def position_ned(self) -> np.ndarray:
        """CG position relative to the set-point in NED [m]."""
        return FLIP * (self.data.ptr.xpos[self._body_id] - self._setpoint_world)

    def euler(self) -> np.ndarray:
        """ZYX Euler angles (phi, theta, psi) of the body in NED [rad]."""
        return euler_from_mujoco_quat(self.data.ptr.qpos[QPOS_QUAT])

    def velocity_body(self) -> np.ndarray:
        """CG velocity in the body frame FRD (u, v, w) [m/s]."""
        return FLIP * (self._xmat.reshape(3, 3).T @ self._qvel[QVEL_LINEAR])

    def angular_velocity_body(self) -> np.ndarray:
        """Body angular rates in FRD (p, q, r) [rad/s]."""
        return FLIP * self._qvel[QVEL_ANGULAR]

    def flapping(self) -> np.ndarray:
        """Flapping (a, b, c, d): main rotor longitudinal, lateral; stabilizer bar longitudinal, lateral [rad]."""
        return self._userdata[_FLAP].copy()

    def controls(self) -> np.ndarray:
        """The applied controls U = (d_col, d_lat, d_lon, d_ped) [rad]."""
        return self._ctrl.copy()

    def commands(self) -> np.ndarray:
        """The commanded controls [rad], clipped to the actuator ranges: what a servo moves toward (the
        applied controls themselves without one)."""
        return self._command.copy()

    def wind_ned(self) -> np.ndarray:
        """The wind velocity in NED [m/s]."""
        return self._userdata[_WIND].copy()

    def state(self) -> np.ndarray:
        """The 16-state of docs/MODEL.md: u v w p q r phi theta psi x y z a b c d."""
        raw = self.data.ptr
        return state_from_mujoco(
            raw.xpos[self._body_id],
            raw.qpos,
            self._xmat,
            self._qvel,
            self._userdata[_FLAP],
            self._setpoint_world,
        )

    def aero_outputs(self) -> aero.AeroOutput:
        """The aero wrench, flapping rates and rotor quantities (thrust, torque, inflow) right now."""
        return aero.aero_outputs(self.state(), self.controls(), self.wind_ned(), self.params)
