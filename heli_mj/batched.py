"""N helicopters in one MuJoCo model, the aero wrench vectorised across them, and a batched TorchRL env.

`BatchedHelicopter` builds one model holding N copies of the `heli` free body of models/heli.xml (MjSpec,
name prefixes `h{i}_`, contacts off) and advances them together: each physics step it computes the aero
wrench of all N with one call of `aero.aero_wrench` on (N,) arrays, in the same operation order as the
single host (`Physics._apply_aero`), so that a batched helicopter and a single one agree to rounding.

`BatchedHoverEnv` is the `hover` / `hover_wind` task of `heli_mj.helicopter` as a TorchRL environment of
batch size [N]: env i draws from its own `np.random.RandomState(seeds[i])` exactly what
`heli_mj.load(task, task_kwargs={"random": seeds[i]})` draws, in the same order, so the batch behaves like
N copies of the single environment (tests/test_batched.py checks this step for step).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import aero
from heli_mj.frames import FLIP, mujoco_quat_from_euler
from heli_mj.helicopter import (
    _CONTROL_TIMESTEP,
    _CRASH_POSITION_M,
    _CRASH_SPEED,
    _CRASH_TILT_RAD,
    _EPISODE_STEPS,
    _FLYING_REWARD,
    _PENALTY_WEIGHTS,
    ACTION_SPAN_RAD,
)
from heli_mj.physics import BODY, MODELS_DIR, world_wrench
from heli_mj.starts import START_POINTS_NED

HELI_XML = MODELS_DIR / "heli.xml"
# A helicopter whose aero wrench exceeds this (N, N m) or is not finite is cut off (wrench zeroed, flagged
# as a warning, so it counts as crashed) before MuJoCo's own check (|qacc| > 1e10) resets the whole model.
_WRENCH_LIMIT = 1e9
OBSERVATION_KEYS = ("position_error", "velocity_body", "angular_velocity", "euler", "flapping", "controls")
_OBSERVATION_SIZES = (3, 3, 3, 3, 4, 4)
TASKS = ("hover", "hover_wind")
_WIND_STEP_MPS = 0.1  # RandomWalkWind's default: the thesis's wind (eq. 4.1).

Index = int | slice | Sequence[int] | np.ndarray | None


# -- the model ----------------------------------------------------------------------------------------------


def build_model(n: int, xml_path=HELI_XML, visual: bool = False) -> mujoco.MjModel:
    """One MuJoCo model of n helicopters, each its own free body `h{i}_heli` with joint `h{i}_root`.

    Args:
        n: number of helicopters (>= 1).
        xml_path: the single-helicopter MJCF whose body `heli`, options and inertia are copied.
        visual: attach full copies of the body (geoms, sites, cameras) for rendering; otherwise each copy
            is the bare inertial body, which steps about 2.5x faster (the geoms have density 0 and the
            inertia is explicit, so the dynamics are the same).

    Returns:
        The compiled model: bodies 1..n are the helicopters, all at the body position of the MJCF (so the
        arithmetic matches the single model's exactly), contacts disabled so they fly through each other;
        timestep, integrator, gravity, density and viscosity as in the MJCF.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    child = mujoco.MjSpec.from_file(str(xml_path))
    child.nuserdata = 0  # the batched host keeps flapping and wind in numpy arrays
    spec = mujoco.MjSpec()
    spec.modelname = f"heli_x{n}"
    spec.copy_during_attach = True
    for field in ("timestep", "integrator", "gravity", "density", "viscosity"):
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
    """(set-point site position in the MuJoCo world [m], actuator ctrlrange (4, 2) [rad]) of the MJCF."""
    model = mujoco.MjModel.from_xml_path(str(xml_path))
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "setpoint")
    return model.site_pos[site].copy(), model.actuator_ctrlrange.copy()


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


# -- the batched physics -------------------------------------------------------------------------------------


class BatchedHelicopter:
    """N helicopters in one MuJoCo model; the `aero` wrench of all of them computed by one vectorised call.

    Each physics step does what `heli_mj.Physics.step` does for one helicopter, for all N together: reads
    the body rotation (xmat) and velocity (qvel), forms the air-relative FRD velocity, calls
    `aero.aero_wrench` on (N,) arrays, writes the wrench (world frame, at the CG) to xfrc_applied,
    advances the flapping by explicit Euler, then `mj_step2` + `mj_step1`. Flapping, controls and wind
    live in numpy arrays here (the single host keeps them in userdata and ctrl). Accessors return NED/FRD
    quantities, SI units, one row per helicopter.

    Args:
        n: number of helicopters.
        params: aero parameters (default MODEL.md's).
        xml_path: the single-helicopter MJCF (models/heli.xml).
        visual: full body copies with geoms (for rendering; slower), see `build_model`.
    """

    def __init__(
        self,
        n: int,
        params: aero.HeliParams | None = None,
        xml_path=HELI_XML,
        visual: bool = False,
    ):
        self.n = int(n)
        self.params = params if params is not None else aero.HeliParams()
        self.model = build_model(self.n, xml_path, visual)
        self.data = mujoco.MjData(self.model)
        self.setpoint_world, self.ctrlrange = _single_model_constants(xml_path)
        self.timestep = float(self.model.opt.timestep)
        first = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"h0_{BODY}")
        last = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"h{self.n - 1}_{BODY}")
        if last - first != self.n - 1 or self.model.nq != 7 * self.n or self.model.nv != 6 * self.n:
            raise RuntimeError("expected n consecutive free bodies")
        d = self.data
        self._qpos = d.qpos.reshape(self.n, 7)  # views into MjData
        self._qvel = d.qvel.reshape(self.n, 6)
        self._xpos = d.xpos[first : first + self.n]
        self._xmat = d.xmat[first : first + self.n]
        self._xfrc = d.xfrc_applied[first : first + self.n]
        # Component-major (k, N) so that each component is a contiguous (N,) row for the aero call.
        self._flap = np.zeros((4, self.n))  # a, b, c, d [rad]
        self._ctrl = np.zeros((4, self.n))  # d_col, d_lat, d_lon, d_ped [rad]
        self._wind = np.zeros((3, self.n))  # NED wind [m/s]
        self._warning = np.zeros(self.n, dtype=bool)
        self._mj_warnings = 0
        mujoco.mj_forward(self.model, self.data)

    # -- stepping -------------------------------------------------------------------------------------------

    def step(self, nstep: int = 1) -> None:
        """Advance all helicopters nstep physics steps, recomputing the aero wrench before each."""
        m, d = self.model, self.data
        for _ in range(nstep):
            self._apply_aero()
            mujoco.mj_step2(m, d)
            mujoco.mj_step1(m, d)
        total = int(d.warning.number.sum())
        if total != self._mj_warnings:  # MuJoCo resets the whole model on a bad state: every one is hit
            self._mj_warnings = total
            self._warning[:] = True

    def _apply_aero(self) -> None:
        """Write the aero wrench of every helicopter and advance their flapping by one Euler step.

        `heli_mj.physics.world_wrench`, the single host's arithmetic, on (N,) arrays.
        """
        wrench, flap_dot = world_wrench(
            self._xmat.T, self._qvel.T, self._flap, self._wind, self._ctrl, self.params
        )
        xfrc = self._xfrc
        for k in range(6):
            xfrc[:, k] = wrench[k]
        if not np.abs(xfrc).max() < _WRENCH_LIMIT:
            self._cut_off_bad_wrenches()
        dt = self.timestep
        for row, rate in zip(self._flap, flap_dot, strict=True):
            row += dt * rate

    def _cut_off_bad_wrenches(self) -> None:
        """Zero the wrench of helicopters whose wrench is non-finite or huge, and flag them."""
        bad = ~np.all(np.abs(self._xfrc) < _WRENCH_LIMIT, axis=1)
        self._xfrc[bad] = 0.0
        self._warning |= bad

    # -- inputs ----------------------------------------------------------------------------------------------

    def set_controls(self, controls_rad: np.ndarray, index: Index = None) -> None:
        """Set U = (d_col, d_lat, d_lon, d_ped) [rad] of the indexed helicopters (all by default),
        clipped to the actuator ranges of heli.xml; controls_rad is (4,) or (k, 4)."""
        idx = _as_indices(index, self.n)
        lo, hi = self.ctrlrange.T
        u = np.broadcast_to(np.asarray(controls_rad, dtype=float), (len(idx), 4))
        self._ctrl[:, idx] = np.clip(u, lo, hi).T

    def set_wind_ned(self, wind_ned_mps: np.ndarray, index: Index = None) -> None:
        """Set the NED wind [m/s] of the indexed helicopters; (3,) or (k, 3). It holds until set again."""
        idx = _as_indices(index, self.n)
        self._wind[:, idx] = np.broadcast_to(np.asarray(wind_ned_mps, dtype=float), (len(idx), 3)).T

    def set_state(self, index: Index, state16: np.ndarray) -> None:
        """Set the 16-state of MODEL.md (u v w p q r phi theta psi x y z a b c d) of the indexed helicopters.

        Args:
            index: int, slice, indices, boolean mask of length N, or None (all).
            state16: (16,) for all of them or (k, 16), one per indexed helicopter; NED/FRD, SI units.

        Clears their warning flags and recomputes the model (mj_forward), as `Physics.set_state` does.
        """
        idx = _as_indices(index, self.n)
        x = np.asarray(state16, dtype=float)
        if x.shape not in ((16,), (len(idx), 16)) or not np.all(np.isfinite(x)):
            raise ValueError(f"state must be 16 finite values per helicopter, got shape {x.shape}")
        x = np.broadcast_to(x, (len(idx), 16))
        rot = np.empty(9)
        for i, row in zip(idx, x, strict=True):  # the single host's arithmetic, helicopter by helicopter
            quat = mujoco_quat_from_euler(row[6:9])
            self._qpos[i, :3] = self.setpoint_world + FLIP * row[9:12]
            self._qpos[i, 3:7] = quat
            mujoco.mju_quat2Mat(rot, quat)
            self._qvel[i, :3] = rot.reshape(3, 3) @ (FLIP * row[0:3])
            self._qvel[i, 3:6] = FLIP * row[3:6]
        self._flap[:, idx] = x[:, 12:16].T
        self._warning[idx] = False
        mujoco.mj_forward(self.model, self.data)

    # -- NED/FRD accessors, (N, k) ---------------------------------------------------------------------------

    def position_ned(self) -> np.ndarray:
        """(N, 3) CG positions relative to the set-point in NED [m]."""
        return FLIP * (self._xpos - self.setpoint_world)

    def euler(self) -> np.ndarray:
        """(N, 3) ZYX Euler angles (phi, theta, psi) in NED [rad], from the joint quaternions."""
        q0, q1, q2, q3 = self._qpos[:, 3:7].T
        # mju_quat2Mat's entries; the NED rotation is P R P with P = diag(1, -1, -1).
        r_00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        r_10 = -(2 * (q1 * q2 + q0 * q3))
        r_20 = -(2 * (q1 * q3 - q0 * q2))
        r_21 = 2 * (q2 * q3 + q0 * q1)
        r_22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        return np.stack(
            [np.arctan2(r_21, r_22), -np.arcsin(np.clip(r_20, -1.0, 1.0)), np.arctan2(r_10, r_00)], axis=1
        )

    def velocity_body(self) -> np.ndarray:
        """(N, 3) CG velocities in the body frame FRD (u, v, w) [m/s]."""
        r = self._xmat.reshape(self.n, 3, 3)
        v = self._qvel[:, :3]
        return FLIP * np.einsum("nji,nj->ni", r, v)

    def angular_velocity_body(self) -> np.ndarray:
        """(N, 3) body angular rates in FRD (p, q, r) [rad/s]."""
        return FLIP * self._qvel[:, 3:6]

    def flapping(self) -> np.ndarray:
        """(N, 4) flapping (a, b, c, d) [rad]."""
        return self._flap.T.copy()

    def controls(self) -> np.ndarray:
        """(N, 4) applied controls U = (d_col, d_lat, d_lon, d_ped) [rad]."""
        return self._ctrl.T.copy()

    def wind_ned(self) -> np.ndarray:
        """(N, 3) NED wind [m/s]."""
        return self._wind.T.copy()

    def warnings(self) -> np.ndarray:
        """(N,) True where a helicopter's wrench blew up or MuJoCo warned since its last set_state."""
        return self._warning.copy()

    def state(self) -> np.ndarray:
        """(N, 16) states of MODEL.md: u v w p q r phi theta psi x y z a b c d."""
        return np.concatenate(
            [
                self.velocity_body(),
                self.angular_velocity_body(),
                self.euler(),
                self.position_ned(),
                self.flapping(),
            ],
            axis=1,
        )


# -- the batched TorchRL environment --------------------------------------------------------------------------


class _WindStreams:
    """The random-walk wind of N envs, drawn in chunks but in exactly the order single envs draw it.

    A single env draws `uniform(-s, s, size=3)` from its RandomState every control step. Drawing one at a
    time for N envs costs N Python calls per step, so each env draws a chunk of steps at once right after
    its reset draw, remembers the RandomState state from before the chunk, and at its next reset rewinds
    to that state and redraws only the steps it used: the stream then stands exactly where the single
    env's would.
    """

    def __init__(self, n: int, chunk: int, step_mps: float = _WIND_STEP_MPS):
        self.chunk = int(chunk)
        self.step_mps = float(step_mps)
        self.buffer = np.zeros((n, self.chunk, 3))
        self.position = np.zeros(n, dtype=int)  # next row of the chunk
        self.used = np.zeros(n, dtype=int)  # steps drawn since the reset
        self.saved: list[dict | None] = [None] * n

    def forget(self) -> None:
        """Drop all chunks (after reseeding)."""
        self.saved = [None] * len(self.saved)
        self.used[:] = 0
        self.position[:] = 0

    def rewind(self, i: int, random: np.random.RandomState) -> None:
        """Bring env i's RandomState to where the single env's stands: its draws since the reset taken."""
        if self.saved[i] is None:
            return
        random.set_state(self.saved[i])
        if self.used[i]:
            random.uniform(-self.step_mps, self.step_mps, size=(self.used[i], 3))
        self.saved[i] = None
        self.used[i] = 0

    def start(self, i: int, random: np.random.RandomState) -> None:
        """Draw env i's first chunk (after its reset draws)."""
        self.saved[i] = random.get_state()
        self.buffer[i] = random.uniform(-self.step_mps, self.step_mps, size=(self.chunk, 3))
        self.position[i] = 0
        self.used[i] = 0

    def draw(self, randoms: Sequence[np.random.RandomState]) -> np.ndarray:
        """(N, 3): every env's wind step of this control step [m/s]."""
        for i in np.flatnonzero(self.position >= self.chunk):  # a chunk used up: the stream goes on
            self.buffer[i] = randoms[i].uniform(-self.step_mps, self.step_mps, size=(self.chunk, 3))
            self.position[i] = 0
        steps = self.buffer[np.arange(len(self.position)), self.position]
        self.position += 1
        self.used += 1
        return steps


class BatchedHoverEnv(EnvBase):
    """N `hover` / `hover_wind` helicopters as one TorchRL environment of batch size [N].

    Behaves like N copies of `DMControlEnv("helicopter", task)` made with
    `heli_mj.load(task, task_kwargs={"random": seeds[i]})`: same observations (position_error,
    velocity_body, angular_velocity, euler, flapping, controls; float64), action (4,) in [-1, 1] (direct
    mode), thesis reward (1,), done/terminated/truncated (1,), truncation after the time limit (266 control
    steps of 0.03 s by default) and the crash rules of `Hover.crashed` as termination. Env i keeps its own
    `np.random.RandomState(seeds[i])` and draws from it what the single env draws, in the same order: the
    start (`randint(27)`) at each of its resets, then the wind step (`uniform(-0.1, 0.1, size=3)`) every
    control step for hover_wind. Partial resets go through the "_reset" mask.

    Unlike a dm_control env, stepping an env that is done without resetting it does not reset it: it flies
    on (TorchRL's collectors and `rollout` reset done envs before stepping them).

    Args:
        task: "hover" or "hover_wind".
        seeds: N seeds, one per env, or a base seed (then n is required and the seeds are base..base+n-1).
        n: number of envs (default len(seeds)).
        time_limit: episode length [s] (default 266 * 0.03 s), counted in control steps as dm_control does.
        reward: "thesis" (default) or "shaped" (see heli_mj.helicopter).
        action_mode: only "direct".
        start: fixed NED start offset (3,) or one per env (n, 3) [m]; default: one of the 27 drawn per reset.
        params: aero parameters (default MODEL.md's).
    """

    def __init__(
        self,
        task: str = "hover",
        seeds: int | Sequence[int] = 0,
        n: int | None = None,
        *,
        time_limit: float | None = None,
        reward: str = "thesis",
        action_mode: str = "direct",
        start: np.ndarray | None = None,
        params: aero.HeliParams | None = None,
    ):
        if task not in TASKS:
            raise ValueError(f"BatchedHoverEnv supports the tasks {TASKS}, got {task!r}")
        if action_mode != "direct":
            raise ValueError(f"BatchedHoverEnv supports only action_mode 'direct', got {action_mode!r}")
        if reward not in _PENALTY_WEIGHTS:
            raise ValueError(
                f"BatchedHoverEnv supports the rewards {tuple(_PENALTY_WEIGHTS)}, got {reward!r}"
            )
        seed_list = _seed_list(seeds, n)
        n = len(seed_list)
        super().__init__(device="cpu", batch_size=torch.Size([n]))
        self.task, self.reward_kind, self.n = task, reward, n
        self._weights = _PENALTY_WEIGHTS[reward]
        self.physics = BatchedHelicopter(n, params)
        self.x_trim, self.u_trim = aero.hover_trim(self.physics.params)
        self.action_span_rad = ACTION_SPAN_RAD.copy()
        self.n_sub_steps = round(_CONTROL_TIMESTEP / self.physics.timestep)
        limit = _EPISODE_STEPS * _CONTROL_TIMESTEP if time_limit is None else float(time_limit)
        self.step_limit = limit / (self.physics.timestep * self.n_sub_steps)  # as control.Environment
        self.start = _start_offsets(start, n)
        self._wind_on = task == "hover_wind"
        chunk = min(math.ceil(self.step_limit), 1024) if math.isfinite(self.step_limit) else 1024
        self._wind_streams = _WindStreams(n, max(chunk, 1))
        self._seed_all(seed_list)
        self._steps = np.zeros(n, dtype=int)
        self._state = np.tile(self.x_trim, (n, 1))
        self._controls = np.tile(self.u_trim, (n, 1))
        self._previous_controls = self._controls.copy()
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._make_specs()

    # -- specs and seeds ------------------------------------------------------------------------------------

    def _make_specs(self) -> None:
        shape = self.batch_size
        self.observation_spec = Composite(
            {
                key: Unbounded(shape=(*shape, size), dtype=torch.float64)
                for key, size in zip(OBSERVATION_KEYS, _OBSERVATION_SIZES, strict=True)
            },
            shape=shape,
        )
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(*shape, 4), dtype=torch.float64)
        self.reward_spec = Unbounded(shape=(*shape, 1), dtype=torch.float64)
        flag = Categorical(n=2, shape=(*shape, 1), dtype=torch.bool)
        self.done_spec = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=shape
        )

    @property
    def seeds(self) -> list[int]:
        """The seed of each env's RandomState (as last set)."""
        return list(self._seeds)

    def _seed_all(self, seeds: Sequence[int]) -> None:
        self._seeds = [int(s) for s in seeds]
        self._randoms = [np.random.RandomState(s) for s in self._seeds]
        self._wind_streams.forget()

    def _set_seed(self, seed: int | None) -> None:
        """Reseed env i with seed + i (like a base seed at construction); takes effect from the next reset."""
        if seed is not None:
            self._seed_all([seed + i for i in range(self.n)])

    # -- reset --------------------------------------------------------------------------------------------

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        idx = np.arange(self.n) if mask is None else np.flatnonzero(mask.reshape(self.n).cpu().numpy())
        if len(idx):
            self._reset_envs(idx)
        done = self._terminated | self._truncated
        return self._output(None, done)

    def _reset_envs(self, idx: np.ndarray) -> None:
        """Start a new episode in the envs idx, drawing as `Hover.initialize_episode` draws."""
        x0 = np.tile(self.x_trim, (len(idx), 1))
        for row, i in enumerate(idx):
            random = self._randoms[i]
            self._wind_streams.rewind(i, random)
            if self.start is None:
                x0[row, 9:12] = START_POINTS_NED[random.randint(len(START_POINTS_NED))]
            else:
                x0[row, 9:12] = self.start[i]
            if self._wind_on:
                self._wind_streams.start(i, random)
        self.physics.set_state(idx, x0)
        self.physics.set_controls(self.u_trim, idx)
        self.physics.set_wind_ned(np.zeros(3), idx)
        self._previous_controls[idx] = self.u_trim
        self._steps[idx] = 0
        self._terminated[idx] = False
        self._truncated[idx] = False
        self._snapshot()

    # -- step ---------------------------------------------------------------------------------------------

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._validated_action(tensordict.get("action"))
        physics = self.physics
        self._previous_controls = self._controls
        physics.set_controls(self.u_trim + self.action_span_rad * action)
        if self._wind_on:
            physics.set_wind_ned(physics.wind_ned() + self._wind_streams.draw(self._randoms))
        physics.step(self.n_sub_steps)
        self._snapshot()
        self._steps += 1
        self._truncated = self._steps >= self.step_limit
        self._terminated = self._crashed() & ~self._truncated
        return self._output(self._reward(), self._terminated | self._truncated)

    def _validated_action(self, action: torch.Tensor) -> np.ndarray:
        """The action as (N, 4) float64 clipped to [-1, 1]; ValueError on a wrong shape or non-finite value."""
        a = np.asarray(
            action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else action, dtype=float
        )
        if a.shape != (self.n, 4):
            raise ValueError(f"action must have shape ({self.n}, 4) for action_mode 'direct', got {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            raise ValueError(f"action contains a non-finite value (envs {bad.tolist()}): {a[bad]}")
        return np.clip(a, -1.0, 1.0)

    def _snapshot(self) -> None:
        """The state every observation, reward and termination of this step reads (as Hover.after_step)."""
        self._state = self.physics.state()
        self._controls = self.physics.controls()

    def _reward(self) -> np.ndarray:
        """(N,) reward of this step: 18.8 minus the weighted terms, summed in Hover's order."""
        x, u = self._state, self._controls
        values = {
            "position": np.sqrt(np.einsum("ni,ni->n", x[:, 9:12], x[:, 9:12])),
            "heading": np.abs(x[:, 8]),
            "control": np.sqrt(np.einsum("ni,ni->n", u, u)),
            "control_rate": np.abs(u - self._previous_controls).sum(axis=1),
        }
        if "speed" in self._weights:
            values["speed"] = np.sqrt(np.einsum("ni,ni->n", x[:, 0:3], x[:, 0:3]))
            values["rates"] = np.sqrt(np.einsum("ni,ni->n", x[:, 3:6], x[:, 3:6]))
        reward = np.full(self.n, _FLYING_REWARD)
        for key, weight in self._weights.items():
            reward = reward + -weight * values[key]
        return reward

    def _crashed(self) -> np.ndarray:
        """(N,) the crash rules of `Hover.crashed`: out of the box, tilted past 90 deg, too fast, non-finite,
        or a blown-up wrench / MuJoCo warning."""
        x = self._state
        with np.errstate(invalid="ignore"):
            return (
                ~np.all(np.isfinite(x), axis=1)
                | self.physics.warnings()
                | np.any(np.abs(x[:, 9:12]) > _CRASH_POSITION_M, axis=1)
                | np.any(np.abs(x[:, 6:8]) > _CRASH_TILT_RAD, axis=1)
                | np.any(np.abs(x[:, 0:6]) > _CRASH_SPEED, axis=1)
            )

    def _output(self, reward: np.ndarray | None, done: np.ndarray) -> TensorDictBase:
        """The observations of the snapshot, the reward (step only) and the done flags as a TensorDict."""
        x = self._state
        columns = (x[:, 9:12], x[:, 0:3], x[:, 3:6], x[:, 6:9], x[:, 12:16], self._controls)
        out = {
            key: torch.from_numpy(np.ascontiguousarray(v))
            for key, v in zip(OBSERVATION_KEYS, columns, strict=True)
        }
        if reward is not None:
            out["reward"] = torch.from_numpy(reward.reshape(self.n, 1))
        out["done"] = torch.from_numpy(done.reshape(self.n, 1).copy())
        out["terminated"] = torch.from_numpy(self._terminated.reshape(self.n, 1).copy())
        out["truncated"] = torch.from_numpy(self._truncated.reshape(self.n, 1).copy())
        return TensorDict(out, batch_size=self.batch_size, device=self.device)


def _seed_list(seeds: int | Sequence[int], n: int | None) -> list[int]:
    """N seeds from a list (whose length must match n if given) or from a base seed and n."""
    if isinstance(seeds, (int, np.integer)):
        if n is None:
            raise ValueError("give n with a base seed, or a list of seeds")
        return [int(seeds) + i for i in range(int(n))]
    seed_list = [int(s) for s in seeds]
    if n is not None and len(seed_list) != n:
        raise ValueError(f"{len(seed_list)} seeds given for n={n}")
    if not seed_list:
        raise ValueError("at least one env is needed")
    return seed_list


def _start_offsets(start: np.ndarray | None, n: int) -> np.ndarray | None:
    """(n, 3) fixed NED start offsets [m] from None, (3,) or (n, 3)."""
    if start is None:
        return None
    s = np.asarray(start, dtype=float)
    if s.shape not in ((3,), (n, 3)) or not np.all(np.isfinite(s)):
        raise ValueError(f"start must be a finite NED offset (3,) or ({n}, 3) in m, got shape {s.shape}")
    return np.broadcast_to(s, (n, 3)).copy()


__all__ = ["HELI_XML", "OBSERVATION_KEYS", "TASKS", "BatchedHelicopter", "BatchedHoverEnv", "build_model"]
