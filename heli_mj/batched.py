"""N helicopters in one MuJoCo model, the aero wrench vectorised across them.

`BatchedHelicopter` builds one model holding N copies of the `heli` free body of models/heli.xml (MjSpec,
name prefixes `h{i}_`, contacts off) and advances them together: each physics step it computes the aero
wrench of all N with one call of `aero.aero_wrench` on (N,) arrays, in the same operation order as the
single host (`Physics._apply_aero`), so that a batched helicopter and a single one agree to rounding. The
free bodies come one after another, so MuJoCo's qpos, qvel and qfrc_applied are (N, 7), (N, 6), (N, 6).

The tasks on top of it are `heli_mj.batched_env.BatchedEnvironment` (numpy) and
`agents.sac.torchrl_env.BatchedHelicopterEnv` (TorchRL).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

import aero
from aero.airframe_file import Airframe
from aero.state import FLAPPING, STATE_SIZE
from heli_mj.actuators import ServoActuators, servo_step
from heli_mj.airframe import stack_airframes
from heli_mj.frames import mujoco_from_state, state_from_mujoco
from heli_mj.model_build import HELI_XML, apply_airframe
from heli_mj.physics import (
    BODY,
    SCENE_XML,
    check_cg_at_origin,
    joint_force,
    named_id,
    set_free_body_inertia,
    setpoint_world,
)

MAX_HELICOPTERS = 2160
"""Most helicopters one batched model holds here (4 seeds of the robustness benchmark, 80 of `heli eval`):
one MuJoCo model of some 5,000 no longer allocates. Evaluations fly more in chunks of this size."""


def check_helicopters(n: int, name: str = "n") -> int:
    """A count of helicopters for one batched model: an integer in 1 .. MAX_HELICOPTERS (the one bound, for
    the library and the command line alike).

    Raises:
        ValueError: anything else, naming `name`.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_HELICOPTERS:
        raise ValueError(
            f"{name} must be at most {MAX_HELICOPTERS} (one batched MuJoCo model), got {n!r}"
            if isinstance(n, (int, np.integer)) and n > MAX_HELICOPTERS
            else f"{name} must be a count of helicopters in 1..{MAX_HELICOPTERS}, got {n!r}"
        )
    return int(n)


# A helicopter whose aero wrench exceeds this (N, N m) or is not finite is cut off (wrench zeroed, flagged
# as a warning, so it counts as crashed) before MuJoCo's own check (|qacc| > 1e10) resets the whole model.
WRENCH_LIMIT = 1e9

Index = int | slice | Sequence[int] | np.ndarray | None


# -- the model ----------------------------------------------------------------------------------------------


def build_model(
    n: int, xml_path=HELI_XML, visual: bool = False, airframe: Airframe | None = None
) -> mujoco.MjModel:
    """One MuJoCo model of n helicopters, each its own free body `h{i}_heli` with joint `h{i}_root`.

    Args:
        n: number of helicopters (>= 1).
        xml_path: the single-helicopter MJCF whose body `heli`, options and inertia are copied.
        airframe: written into the MJCF first (heli_mj.model_build.apply_airframe); None: the MJCF as it is.
        visual: attach full copies of the body (geoms, sites, cameras) for rendering; otherwise each copy
            is the bare inertial body, which steps about 2.5x faster (the geoms have density 0 and the
            inertia is explicit, so the dynamics are the same).

    Returns:
        The compiled model: bodies 1..n are the helicopters, all at the body position of the MJCF (so the
        arithmetic matches the single model's exactly), contacts disabled so they fly through each other;
        timestep, integrator, gravity, density, viscosity and disabled passes as in the MJCF.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    child = mujoco.MjSpec.from_file(str(xml_path))
    if airframe is not None:
        apply_airframe(child, airframe)
    child.nuserdata = 0  # the batched host keeps flapping and wind in numpy arrays
    spec = mujoco.MjSpec()
    spec.modelname = f"heli_x{n}"
    spec.copy_during_attach = True
    for field in ("timestep", "integrator", "gravity", "density", "viscosity", "disableflags"):
        setattr(spec.option, field, getattr(child.option, field))
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    src = child.body(BODY)
    for i in range(n):
        prefix = f"h{i}_"
        if visual:
            spec.worldbody.add_frame().attach_body(src, prefix, "")
            continue
        body = spec.worldbody.add_body(
            name=prefix + BODY,
            pos=src.pos,
            quat=src.quat,
            mass=src.mass,
            ipos=src.ipos,
            iquat=src.iquat,
            inertia=src.inertia,
            explicitinertial=True,
        )
        body.add_freejoint(name=prefix + "root")
    model = spec.compile()
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ValueError(
            "the batched helicopter host steps MuJoCo's Euler integrator; set integrator='Euler'"
        )
    return model


def _single_model_constants(xml_path) -> tuple[np.ndarray, np.ndarray]:
    """(set-point site position in the MuJoCo world [m] of models/scene.xml, the world the helicopter of
    xml_path flies in; its actuator ctrlrange (4, 2) [rad])."""
    return _scene_setpoint_world().copy(), mujoco.MjModel.from_xml_path(
        str(xml_path)
    ).actuator_ctrlrange.copy()


@functools.lru_cache(maxsize=1)
def _scene_setpoint_world() -> np.ndarray:
    """The set-point of models/scene.xml in the MuJoCo world [m] (compiled once; callers get it read-only)."""
    point = setpoint_world(mujoco.MjModel.from_xml_path(str(SCENE_XML)))
    point.flags.writeable = False
    return point


def _as_indices(index: Index, n: int) -> np.ndarray:
    """Integer indices from an int, slice, sequence of ints, boolean mask of length n, or None (all)."""
    if index is None:
        return np.arange(n)
    if isinstance(index, slice):
        return np.arange(n)[index]
    idx = np.asarray(index)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"a boolean mask must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    idx = np.atleast_1d(idx).astype(int)
    if np.any(idx < -n) or np.any(idx >= n):
        raise IndexError(f"helicopter index out of range for {n}: {index!r}")
    return idx % n


# -- the aero of one physics step ---------------------------------------------------------------------------


def aero_step(xmat, qvel, flapping, wind_ned, controls, params: aero.HeliParams, timestep_s: float):
    """The aero of N helicopters for one physics step, from MuJoCo's arrays: `joint_force` on their columns.

    Args:
        xmat: (N, 9) body rotations, as MuJoCo's xmat rows. qvel: (N, 6) free-joint velocities.
        flapping, wind_ned, controls: (4, N), (3, N), (4, N), component-major as `BatchedHelicopter` keeps them.
        params: aero parameters. timestep_s: the physics step [s].

    Returns:
        (the (N, 6) qfrc_applied rows [N, N m], the (4, N) flapping after one explicit Euler step [rad]).
    """
    force, flap_dot = joint_force(xmat.T, qvel.T, flapping, wind_ned, controls, params)
    return np.stack(force, axis=1), flapping + timestep_s * np.stack(flap_dot)


# -- the batched physics -------------------------------------------------------------------------------------


class BatchedHelicopter:
    """N helicopters in one MuJoCo model; the `aero` wrench of all of them computed by one vectorised call.

    Each physics step does what `heli_mj.Physics.step` does for one helicopter, for all N together: reads
    the body rotation (xmat) and velocity (qvel), forms the air-relative FRD velocity, calls
    `aero.aero_wrench` on (N,) arrays, writes the wrench to the free joints' qfrc_applied,
    advances the flapping by explicit Euler, then `mj_step2` + `mj_step1`. Flapping, controls and wind
    live in numpy arrays here (the single host keeps them in userdata and ctrl). Accessors return NED/FRD
    quantities, SI units, one row per helicopter.

    Args:
        n: number of helicopters.
        params: aero parameters (default: the airframe's, else docs/MODEL.md's).
        xml_path: the single-helicopter MJCF (models/heli.xml).
        visual: full body copies with geoms (for rendering; slower), see `build_model`.
        aero_kernel: where the aero may come from besides numpy: called with this host on its first physics
            step and after each change of its parameters, it returns a function standing in for `aero_step`
            (kernel(*self.aero_inputs()) -> (qfrc rows, flapping)) or None (numpy). The one there is:
            `agents.sac.compiled_aero.compiled_aero`, torch's compile of `aero_step` (about half numpy's time
            at N = 512 here; torch stays above heli_mj, so it is passed in, not imported).
        airframe: the base airframe written into the MJCF (mass, inertia, geometry; `build_model`), whose
            params fly unless `params` is given; None: the MJCF as it is.
    """

    def __init__(
        self,
        n: int,
        params: aero.HeliParams | None = None,
        xml_path=HELI_XML,
        visual: bool = False,
        aero_kernel: Callable[[BatchedHelicopter], Callable | None] | None = None,
        airframe: Airframe | None = None,
    ):
        self.n = check_helicopters(n)
        if params is None:
            params = airframe.params if airframe is not None else aero.HeliParams()
        self.params = params
        self.model = build_model(self.n, xml_path, visual, airframe)
        self.data = mujoco.MjData(self.model)
        self.setpoint_world, self.ctrlrange = _single_model_constants(xml_path)
        self.timestep = float(self.model.opt.timestep)
        first = named_id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"h0_{BODY}")
        last = named_id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"h{self.n - 1}_{BODY}")
        if last - first != self.n - 1 or self.model.nq != 7 * self.n or self.model.nv != 6 * self.n:
            raise RuntimeError("expected n consecutive free bodies")
        check_cg_at_origin(self.model, first)
        d = self.data
        self._qpos = d.qpos.reshape(self.n, 7)  # views into MjData
        self._qvel = d.qvel.reshape(self.n, 6)
        self._xpos = d.xpos[first : first + self.n]
        self._xmat = d.xmat[first : first + self.n]
        self._qfrc = d.qfrc_applied.reshape(self.n, 6)
        # Component-major copies of xmat and qvel, refreshed every physics step: the aero's (N,) rows are then
        # contiguous, which numpy runs faster than strided views.
        self._xmat_rows = np.empty((9, self.n))
        self._qvel_rows = np.empty((6, self.n))
        # Component-major (k, N) so that each component is a contiguous (N,) row for the aero call.
        self._flap = np.zeros((4, self.n))  # a, b, c, d [rad]
        self._ctrl = np.zeros((4, self.n))  # applied d_col, d_lat, d_lon, d_ped [rad]
        self._command = np.zeros((4, self.n))  # commanded, where a servo lags behind it
        self.servo: ServoActuators | None = None  # as Physics.servo
        self._nominal_params = self.params
        self._airframes: list[aero.HeliParams] = [self.params] * self.n
        self._nominal_body = (float(self.model.body_mass[first]), self.model.body_inertia[first].copy())
        self._first_body = first
        self._wind = np.zeros((3, self.n))  # NED wind [m/s]
        self._warning = np.zeros(self.n, dtype=bool)
        self._mj_warnings = 0
        self.aero_kernel = aero_kernel
        self._kernel: tuple[aero.HeliParams, Callable | None] | None = None  # (for these params, kernel)
        mujoco.mj_forward(self.model, self.data)

    # -- stepping -------------------------------------------------------------------------------------------

    def step(self, nstep: int = 1) -> None:
        """Advance all helicopters nstep physics steps, recomputing the aero wrench before each."""
        m, d = self.model, self.data
        for _ in range(nstep):
            if self.servo is not None:
                self._ctrl[:] = servo_step(self._ctrl.T, self._command.T, self.timestep, self.servo).T
            self._apply_aero()
            mujoco.mj_step2(m, d)
            mujoco.mj_step1(m, d)
        total = int(d.warning.number.sum())
        if total != self._mj_warnings:  # MuJoCo resets the whole model on a bad state: every one is hit
            self._mj_warnings = total
            self._warning[:] = True

    def _apply_aero(self) -> None:
        """Write the aero wrench of every helicopter and advance their flapping by one Euler step.

        `heli_mj.physics.joint_force`, the single host's arithmetic, on (N,) arrays: numpy's, or the
        aero_kernel's stand-in for `aero_step`.
        """
        kernel = self._current_kernel() if self.aero_kernel is not None else None
        if kernel is not None:
            qfrc, self._flap[:] = kernel(*self.aero_inputs())
        else:  # numpy on component-major copies (contiguous rows: faster), seen as MuJoCo's (N, k) layout
            self._xmat_rows[:] = self._xmat.T
            self._qvel_rows[:] = self._qvel.T
            qfrc, self._flap[:] = aero_step(self._xmat_rows.T, self._qvel_rows.T, self._flap, self._wind,
                                            self._ctrl, self.params, self.timestep)  # fmt: skip
        self._qfrc[:] = qfrc
        if not np.abs(self._qfrc).max() < WRENCH_LIMIT:
            self._cut_off_bad_wrenches()

    def aero_inputs(self) -> tuple[np.ndarray, ...]:
        """`aero_step`'s array inputs, live views of this host's state: xmat (N, 9), qvel (N, 6) as MuJoCo holds
        them, flapping (4, N), wind_ned (3, N), controls (4, N)."""
        return self._xmat, self._qvel, self._flap, self._wind, self._ctrl

    def _current_kernel(self) -> Callable | None:
        """aero_kernel's kernel for the current parameters (asked for on their first step), or None."""
        if self._kernel is None or self._kernel[0] is not self.params:
            self._kernel = (self.params, self.aero_kernel(self))
        return self._kernel[1]

    def _cut_off_bad_wrenches(self) -> None:
        """Zero the wrench of helicopters whose wrench is non-finite or huge, and flag them."""
        bad = ~np.all(np.abs(self._qfrc) < WRENCH_LIMIT, axis=1)
        self._qfrc[bad] = 0.0
        self._warning |= bad

    # -- inputs ----------------------------------------------------------------------------------------------

    def set_controls(self, controls_rad: np.ndarray, index: Index = None, immediate: bool = False) -> None:
        """Command U = (d_col, d_lat, d_lon, d_ped) [rad] of the indexed helicopters (all by default),
        clipped to the actuator ranges of heli.xml; controls_rad is (4,) or (k, 4). As `Physics.set_controls`:
        applied at once without a servo or when `immediate`."""
        idx = _as_indices(index, self.n)
        lo, hi = self.ctrlrange.T
        u = np.broadcast_to(np.asarray(controls_rad, dtype=float), (len(idx), 4))
        self._command[:, idx] = np.clip(u, lo, hi).T
        if self.servo is None or immediate:
            self._ctrl[:, idx] = self._command[:, idx]

    def set_airframes(self, index: Index, airframes: Sequence[aero.HeliParams | None]) -> None:
        """Fly these aero parameters (one per indexed helicopter; None: nominal), with their mass and
        inertia on the MuJoCo bodies, as `Physics.set_airframe` does for one."""
        idx = _as_indices(index, self.n)
        nominal = self._nominal_params
        mass, inertia = np.empty(len(idx)), np.empty((len(idx), 3))
        for k, (i, params) in enumerate(zip(idx, airframes, strict=True)):
            self._airframes[i] = params if params is not None else nominal
            if params is None:
                mass[k], inertia[k] = self._nominal_body
            else:
                mass[k], inertia[k] = params.mass_kg, params.inertia_diag_kgm2
        set_free_body_inertia(self.model, self._first_body + idx, mass, inertia)
        self.params = stack_airframes(self._airframes)

    def set_wind_ned(self, wind_ned_mps: np.ndarray, index: Index = None) -> None:
        """Set the NED wind [m/s] of the indexed helicopters; (3,) or (k, 3). It holds until set again."""
        idx = _as_indices(index, self.n)
        self._wind[:, idx] = np.broadcast_to(np.asarray(wind_ned_mps, dtype=float), (len(idx), 3)).T

    def set_state(self, index: Index, state16: np.ndarray) -> None:
        """Set the 16-state of docs/MODEL.md (u v w p q r phi theta psi x y z a b c d) of the indexed helicopters.

        Args:
            index: int, slice, indices, boolean mask of length N, or None (all).
            state16: (16,) for all of them or (k, 16), one per indexed helicopter; NED/FRD, SI units.

        Clears their warning flags and recomputes the model (mj_forward), as `Physics.set_state` does.
        """
        self._write_state(index, state16)
        mujoco.mj_forward(self.model, self.data)

    def _write_state(self, index: Index, state16: np.ndarray) -> None:
        """set_state's checks and writes into qpos, qvel and the flapping, before the host recomputes (both
        hosts share it)."""
        idx = _as_indices(index, self.n)
        x = np.asarray(state16, dtype=float)
        if x.shape not in ((STATE_SIZE,), (len(idx), STATE_SIZE)) or not np.all(np.isfinite(x)):
            raise ValueError(f"state must be {STATE_SIZE} finite values per helicopter, got shape {x.shape}")
        x = np.broadcast_to(x, (len(idx), STATE_SIZE))
        self._qpos[idx], self._qvel[idx] = mujoco_from_state(x, self.setpoint_world)
        self._flap[:, idx] = x[:, FLAPPING].T
        self._warning[idx] = False

    # -- NED/FRD accessors, (N, k) ---------------------------------------------------------------------------

    def flapping(self) -> np.ndarray:
        """(N, 4) flapping (a, b, c, d) [rad]."""
        return self._flap.T.copy()

    def controls(self) -> np.ndarray:
        """(N, 4) applied controls U = (d_col, d_lat, d_lon, d_ped) [rad]."""
        return self._ctrl.T.copy()

    def commands(self) -> np.ndarray:
        """(N, 4) commanded controls [rad], clipped to the actuator ranges: what the servos move toward (the
        applied controls themselves without servos)."""
        return self._command.T.copy()

    def wind_ned(self) -> np.ndarray:
        """(N, 3) NED wind [m/s]."""
        return self._wind.T.copy()

    def warnings(self) -> np.ndarray:
        """(N,) True where a helicopter's wrench blew up or MuJoCo warned since its last set_state."""
        return self._warning.copy()

    def state(self) -> np.ndarray:
        """(N, 16) states of docs/MODEL.md: u v w p q r phi theta psi x y z a b c d (NED/FRD, SI)."""
        return state_from_mujoco(
            self._xpos, self._qpos, self._xmat, self._qvel, self._flap.T, self.setpoint_world
        )


__all__ = ["HELI_XML", "MAX_HELICOPTERS", "BatchedHelicopter", "build_model", "check_helicopters"]
