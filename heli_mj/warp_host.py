"""N helicopters as N worlds of MuJoCo Warp: the batched host on an accelerator (or Warp's CPU device).

`WarpHelicopter` is `heli_mj.batched.BatchedHelicopter` with MuJoCo's C arrays replaced by MuJoCo Warp's: the
model of one helicopter (`build_model(1)`, the same MJCF) is put on the device once with `nworld = N` worlds,
each world one helicopter, so the physics of all N is one launch per MuJoCo stage. Each physics step does
what the C host does: the aero of all N from the body rotations (xmat) and free-joint velocities (qvel), its
wrench written in place into `qfrc_applied` (the free joint's generalized force, as the C host writes it:
the CG is the body origin, so no Jacobian), the flapping advanced by explicit Euler, then `step2` + `step1`.
Per-helicopter airframes are per-world model fields (`body_mass`, `body_inertia`, `body_subtreemass`, put
with a leading batch of N).

The physics runs in float32 (MuJoCo Warp's precision); the aero, the flapping, the controls and the wind
stay float64 numpy arrays as in the C host (the task rules read them). On Warp's CPU device MuJoCo Warp's
arrays are seen as numpy views, with no copy; on a CUDA device the numpy aero reads xmat and qvel across
each physics step, which an `aero_kernel` on the device (`agents.sac.device_aero`) avoids.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
import warp as wp

import aero
from heli_mj.actuators import servo_step
from heli_mj.airframe import stack_airframes
from heli_mj.batched import (
    HELI_XML,
    WRENCH_LIMIT,
    BatchedHelicopter,
    Index,
    _as_indices,
    _single_model_constants,
    aero_step,
    build_model,
)
from heli_mj.frames import state_from_mujoco
from heli_mj.physics import check_cg_at_origin

if not os.environ.get("HELI_WARP_VERBOSE"):  # no banner and no line per module loaded or compiled
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
import mujoco_warp as mjw

_BODY = 1  # the helicopter's body in each world (0 is the world body)
_PER_WORLD_FIELDS = ("body_mass", "body_inertia", "body_subtreemass")


def resolve_device(name: str) -> str:
    """The Warp device called `name` ("cpu", "cuda", "cuda:k"), checked to be present.

    Raises:
        ValueError: one line naming the device and the ones Warp sees.
    """
    present = [str(d) for d in wp.get_devices()]
    alias = "cuda:0" if name == "cuda" else name
    if alias not in present:
        raise ValueError(f"device {name!r} is not present here (Warp sees: {', '.join(present)})")
    return alias


class WarpHelicopter(BatchedHelicopter):
    """N helicopters, one per MuJoCo Warp world; the interface of `BatchedHelicopter`.

    Args:
        n: number of helicopters (worlds).
        params: aero parameters (default docs/MODEL.md's).
        xml_path: the single-helicopter MJCF (models/heli.xml).
        device: the Warp device ("cpu", "cuda", "cuda:k"); one that is not present is a ValueError.
        aero_kernel: as `BatchedHelicopter`'s: called with this host, it returns a stand-in for `aero_step`
            (kernel(*self.aero_inputs()) -> (qfrc rows (N, 6), flapping (4, N))) or None (numpy).
    """

    def __init__(
        self,
        n: int,
        params: aero.HeliParams | None = None,
        xml_path=HELI_XML,
        device: str = "cpu",
        aero_kernel: Callable[[BatchedHelicopter], Callable | None] | None = None,
    ):
        # BatchedHelicopter.__init__ builds a C model of n bodies; this host builds one body and n worlds.
        self.n = int(n)
        if self.n < 1:
            raise ValueError(f"n must be at least 1, got {n}")
        self.device = resolve_device(device)
        self.params = params if params is not None else aero.HeliParams()
        self.model = build_model(1, xml_path)
        check_cg_at_origin(self.model, _BODY)
        self.setpoint_world, self.ctrlrange = _single_model_constants(xml_path)
        self.timestep = float(self.model.opt.timestep)
        host_data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, host_data)
        with wp.ScopedDevice(self.device):
            self.warp_model = mjw.put_model(self.model, batch_sizes=dict.fromkeys(_PER_WORLD_FIELDS, self.n))
            self.warp_data = mjw.put_data(self.model, host_data, nworld=self.n)
        self._nominal_body = (float(self.model.body_mass[_BODY]), self.model.body_inertia[_BODY].copy())
        self._on_cpu = self.device == "cpu"
        self._flap = np.zeros((4, self.n))  # a, b, c, d [rad]
        self._ctrl = np.zeros((4, self.n))  # applied d_col, d_lat, d_lon, d_ped [rad]
        self._command = np.zeros((4, self.n))
        self._wind = np.zeros((3, self.n))  # NED wind [m/s]
        self._warning = np.zeros(self.n, dtype=bool)
        self.servo = None
        self._nominal_params = self.params
        self._airframes: list[aero.HeliParams] = [self.params] * self.n
        self.aero_kernel = aero_kernel
        self._kernel = None
        self._views()

    def _views(self) -> None:
        """numpy views of MuJoCo Warp's arrays (on the CPU device they share its memory; else copies)."""
        d = self.warp_data
        self._qpos, self._qvel = d.qpos.numpy(), d.qvel.numpy()  # (N, 7), (N, 6) float32
        self._xpos = d.xpos.numpy()[:, _BODY]
        self._xmat = d.xmat.numpy()[:, _BODY].reshape(self.n, 9)
        self._qfrc = d.qfrc_applied.numpy()  # (N, 6)

    # -- stepping -------------------------------------------------------------------------------------------

    def step(self, nstep: int = 1) -> None:
        """Advance all helicopters nstep physics steps, recomputing the aero wrench before each."""
        m, d = self.warp_model, self.warp_data
        with wp.ScopedDevice(self.device):
            for _ in range(nstep):
                if self.servo is not None:
                    self._ctrl[:] = servo_step(self._ctrl.T, self._command.T, self.timestep, self.servo).T
                self._apply_aero()
                mjw.step2(m, d)
                mjw.step1(m, d)
                if not self._on_cpu:
                    self._views()
        if not self._on_cpu:
            wp.synchronize_device(self.device)

    def _apply_aero(self) -> None:
        """The aero wrench of every helicopter into qfrc_applied (in place), the flapping one Euler step on."""
        kernel = self._current_kernel() if self.aero_kernel is not None else None
        if kernel is not None:
            qfrc, self._flap[:] = kernel(*self.aero_inputs())
        else:
            qfrc, self._flap[:] = aero_step(*self.aero_inputs(), self.params, self.timestep)
        self._qfrc[:] = qfrc
        if not np.abs(self._qfrc).max() < WRENCH_LIMIT:
            self._cut_off_bad_wrenches()
        if not self._on_cpu:
            self.warp_data.qfrc_applied.assign(self._qfrc)

    # -- inputs ----------------------------------------------------------------------------------------------

    def set_airframes(self, index: Index, airframes: Sequence[aero.HeliParams | None]) -> None:
        """Fly these aero parameters (one per indexed helicopter; None: nominal), their mass and inertia in
        their worlds' model fields."""
        idx = _as_indices(index, self.n)
        m = self.warp_model
        mass, inertia = m.body_mass.numpy(), m.body_inertia.numpy()
        for i, params in zip(idx, airframes, strict=True):
            self._airframes[i] = params if params is not None else self._nominal_params
            if params is None:
                mass[i, _BODY], inertia[i, _BODY] = self._nominal_body
            else:
                mass[i, _BODY], inertia[i, _BODY] = params.mass_kg, params.inertia_diag_kgm2
        subtree = m.body_subtreemass.numpy()
        subtree[:, 0] = subtree[:, _BODY] = mass[:, _BODY]  # one body per world: its subtree is itself
        for name, values in (("body_mass", mass), ("body_inertia", inertia), ("body_subtreemass", subtree)):
            getattr(m, name).assign(values)
        self.params = stack_airframes(self._airframes)

    def set_state(self, index: Index, state16: np.ndarray) -> None:
        """Set the 16-state of docs/MODEL.md of the indexed helicopters (as `BatchedHelicopter.set_state`)."""
        self._write_state(index, state16)
        d = self.warp_data
        if not self._on_cpu:
            d.qpos.assign(self._qpos)
            d.qvel.assign(self._qvel)
        with wp.ScopedDevice(self.device):
            mjw.forward(self.warp_model, d)
        if not self._on_cpu:
            self._views()

    # -- accessors -------------------------------------------------------------------------------------------

    def aero_inputs(self) -> tuple[np.ndarray, ...]:
        """`aero_step`'s array inputs: xmat (N, 9) and qvel (N, 6) as MuJoCo Warp holds them (float32), flapping
        (4, N), wind_ned (3, N), controls (4, N) (float64)."""
        return self._xmat, self._qvel, self._flap, self._wind, self._ctrl

    def state(self) -> np.ndarray:
        """(N, 16) states of docs/MODEL.md: u v w p q r phi theta psi x y z a b c d (NED/FRD, SI), float64."""
        f64 = [np.asarray(a, dtype=float) for a in (self._xpos, self._qpos, self._xmat, self._qvel)]
        return state_from_mujoco(*f64, self._flap.T, self.setpoint_world)


__all__ = ["WarpHelicopter", "resolve_device"]
