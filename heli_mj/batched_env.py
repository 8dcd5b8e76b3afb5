"""N helicopters flying one task together: the task definition of `heli_mj.tasks` over `BatchedHelicopter`.

`BatchedEnvironment` is plain numpy (no learning library): env i draws from its own
`np.random.RandomState(seeds[i])` exactly what `heli_mj.load(task, task_kwargs={"random": seeds[i], ...})`
draws, in the same order, and applies the same rules (`heli_mj.rules`) to the same states, so env i
behaves as that single environment does (tests/test_batched.py checks this step for step).
`agents.sac.torchrl_env.BatchedHelicopterEnv` wraps it as a TorchRL environment.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import aero
from heli_mj import rules
from heli_mj.batched import BatchedHelicopter, check_helicopters
from heli_mj.sensors import MEASURED
from heli_mj.task_state import TaskState
from heli_mj.tasks import make_task
from heli_mj.wind import Wind

PRIVILEGED_ENTRIES = collections.OrderedDict(
    [
        *((k, rules.OBSERVATION_SIZES[k]) for k in MEASURED),
        ("controls_applied", rules.OBSERVATION_SIZES["controls"]),
        ("wind_ned", 3),
    ]
)
"""The parts of `BatchedEnvironment.privileged()`, in order, and their sizes: the measured entries without
noise or delay (SI units), the servos' applied controls [rad] and the wind (NED) [m/s]."""
PRIVILEGED_SIZE = sum(PRIVILEGED_ENTRIES.values())
"""Size of `BatchedEnvironment.privileged()`."""

_NOISE_CHUNK_STEPS = 1024
"""Largest number of control steps of wind noise an env draws ahead at once."""


class _SensorNoise:
    """The per-step sensor noise of N envs: each episode's own RandomState (seeded at its reset), drawn
    ahead in chunks; the single env draws the same stream one step at a time."""

    def __init__(self, n: int, size: int, chunk: int):
        self.size, self.chunk = int(size), int(chunk)
        self.randoms: list[np.random.RandomState | None] = [None] * n
        self.buffer = np.zeros((n, self.chunk, self.size))
        self.position = np.zeros(n, dtype=int)

    def start(self, i: int, seed: int) -> None:
        self.randoms[i] = np.random.RandomState(seed)
        self.position[i] = self.chunk  # drawn when first needed

    def draw(self, idx: np.ndarray) -> np.ndarray:
        """(len(idx), size) standard normal noise of this step for the envs idx."""
        for i in idx[self.position[idx] >= self.chunk]:
            self.buffer[i] = self.randoms[i].standard_normal((self.chunk, self.size))
            self.position[i] = 0
        out = self.buffer[idx, self.position[idx]]
        self.position[idx] += 1
        return out


class _ChunkedNoise:
    """The per-step wind noise of N envs, drawn in chunks but in exactly the order single envs draw it.

    A single env draws one step's noise from its RandomState every control step. Drawing one at a time
    for N envs costs N Python calls per step, so each env draws a chunk of steps at once right after its
    reset draws, remembers the RandomState's state from before the chunk, and at its next reset rewinds to
    that state and redraws only the steps it used: the stream then stands exactly where the single env's
    would.
    """

    def __init__(self, wind: Wind, n: int, chunk: int):
        self.wind = wind
        self.chunk = int(chunk)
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
            self.wind.noise(random, int(self.used[i]))
        self.saved[i] = None
        self.used[i] = 0

    def start(self, i: int, random: np.random.RandomState) -> None:
        """Draw env i's first chunk (after its reset draws)."""
        self.saved[i] = random.get_state()
        self.buffer[i] = self.wind.noise(random, self.chunk)
        self.position[i] = 0
        self.used[i] = 0

    def draw(self, randoms: Sequence[np.random.RandomState]) -> np.ndarray:
        """(N, 3): every env's noise of this control step."""
        for i in np.flatnonzero(self.position >= self.chunk):  # a chunk used up: the stream goes on
            self.buffer[i] = self.wind.noise(randoms[i], self.chunk)
            self.position[i] = 0
        steps = self.buffer[np.arange(len(self.position)), self.position]
        self.position += 1
        self.used += 1
        return steps


@dataclass
class BatchedStep:
    """What a step of N envs returns: observation name -> (N, k), reward (N,), its terms name -> (N,),
    terminated (N,) (a crash) and truncated (N,) (the time limit)."""

    observation: dict[str, np.ndarray]
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray]
    terminated: np.ndarray
    truncated: np.ndarray


class BatchedEnvironment:
    """N envs of one `helicopter` task, stepped together; env i is the single env of seed seeds[i].

    Args:
        task: a task name ("hover", "hover_wind", "recover", "track").
        seeds: N seeds, one per env, or a base seed (then n is required and the seeds are base..base+n-1).
        n: number of envs (default len(seeds)).
        time_limit: episode length [s] (default the task's), counted in control steps as dm_control does.
        start: fixed NED start offset (3,) or one per env (n, 3) [m]; default: the task's draw per reset.
        params: an aero.HeliParams as the base airframe (the task option `params`).
        airframes: one fixed airframe (HeliParams) per env flown instead of the base, overriding the task's
            `airframe_spread` (controllers are not told).
        aero_kernel: where the physics' aero may come from besides numpy (`BatchedHelicopter`'s).
        host: "mujoco" (MuJoCo's C library, float64: `BatchedHelicopter`) or "warp" (MuJoCo Warp, float32, one
            world per env: `heli_mj.warp_host.WarpHelicopter`, the `accel` extra).
        device: the Warp device of the "warp" host ("cpu", "cuda", "cuda:k").
        **task_options: action_mode, wind, reward, airframe (the base: a name, a file or an Airframe),
            actuators, sensors, airframe_spread (as the dm_control task's task_kwargs).

    Unlike a dm_control env, stepping an env that is done without resetting it does not reset it: it flies
    on (reset it with `reset(idx)`).
    """

    def __init__(
        self,
        task: str = "hover",
        seeds: int | Sequence[int] = 0,
        n: int | None = None,
        *,
        time_limit: float | None = None,
        start: np.ndarray | None = None,
        params: aero.HeliParams | None = None,
        airframes: Sequence[aero.HeliParams] | None = None,
        aero_kernel=None,
        host: str = "mujoco",
        device: str = "cpu",
        **task_options,
    ):
        seed_list = seed_list_of(seeds, n)
        self.n = n = len(seed_list)
        self.definition = make_task(task, params=params, **task_options)
        self.task = task
        self.physics = make_host(
            host, n, self.definition.params, aero_kernel, device, airframe=self.definition.airframe
        )
        self.physics.servo = self.definition.servo
        if airframes is not None and len(airframes) != n:
            raise ValueError(f"{len(airframes)} airframes given for {n} envs")
        self.airframes = None if airframes is None else list(airframes)
        self._varies_airframe = self.definition.airframe_spread is not None or airframes is not None
        self.episode_airframes: list[aero.HeliParams | None] = [None] * n
        self.x_trim, self.u_trim = self.definition.x_trim, self.definition.u_trim
        self.n_sub_steps = round(rules.CONTROL_TIMESTEP_S / self.physics.timestep)
        self.control_timestep_s = self.physics.timestep * self.n_sub_steps
        limit = (
            self.definition.steps * rules.CONTROL_TIMESTEP_S
            if time_limit is None
            else rules.checked_time_limit(time_limit, unlimited=True)
        )
        self.step_limit = rules.step_limit(limit, self.control_timestep_s)
        self.start = _start_offsets(start, n)
        self.wind = self.definition.wind
        chunk = (
            min(math.ceil(self.step_limit), _NOISE_CHUNK_STEPS)
            if math.isfinite(self.step_limit)
            else _NOISE_CHUNK_STEPS
        )
        self._noise = _ChunkedNoise(self.wind, n, max(chunk, 1)) if self.wind.draws_per_step else None
        d = self.definition
        self._sensor_noise = _SensorNoise(n, d.measured_size, max(chunk, 1)) if d.noisy_sensors else None
        self._core = TaskState(d, (n,))  # the sequence the dm_control task runs too
        self.seed(seed_list)
        self.steps = np.zeros(n, dtype=int)
        self.time_s = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self._state = np.tile(self.x_trim, (n, 1))
        self._controls = np.tile(self.u_trim, (n, 1))
        trim = self.definition.observation(self._state, self.task_time_s(), self._controls)
        self._core.observation = self._core.true_observation = trim  # before any reset: the trim

    @property
    def start_ned(self) -> np.ndarray:
        """(N, 3) each episode's start offset from the set-point (NED) [m]."""
        return self._core.start_ned

    @property
    def phase_s(self) -> np.ndarray:
        """(N,) each episode's reference phase (`track`) [s]."""
        return self._core.phase_s

    def truth(self) -> tuple[list[aero.HeliParams], np.ndarray]:
        """What no sensor tells: each helicopter's airframe (N HeliParams) and its episode's steady wind
        (N, 3) NED [m/s], for `lqr_oracle`, the ceiling of a model-based controller that knows them."""
        nominal = self.definition.params
        return [a if a is not None else nominal for a in self.episode_airframes], self._core.steady_wind_ned()

    @property
    def observation_sizes(self) -> dict[str, int]:
        return self.definition.observation_sizes

    @property
    def action_size(self) -> int:
        return self.definition.action_size

    @property
    def seeds(self) -> list[int]:
        """The seed of each env's RandomState (as last set)."""
        return list(self._seeds)

    def seed(self, seeds: Sequence[int]) -> None:
        """Give env i a fresh RandomState(seeds[i]); it takes effect from env i's next reset."""
        self._seeds = [rules.checked_seed(s) for s in seeds]
        if len(self._seeds) != self.n:
            raise ValueError(f"{len(self._seeds)} seeds given for {self.n} envs")
        self._randoms = [np.random.RandomState(s) for s in self._seeds]
        if self._noise is not None:
            self._noise.forget()

    # -- reset and step -----------------------------------------------------------------------------------

    def reset(self, idx: np.ndarray | Sequence[int] | None = None) -> dict[str, np.ndarray]:
        """Start a new episode in the envs idx (default all); return every env's observation (N, k)."""
        idx = np.arange(self.n) if idx is None else np.asarray(idx, dtype=int).reshape(-1)
        if len(idx):
            states = np.empty((len(idx), self.x_trim.size))
            starts, phases = np.empty((len(idx), 3)), np.empty(len(idx))
            wind_states = np.empty((len(idx), self.wind.state_size))
            for row, i in enumerate(idx):
                random = self._randoms[i]
                if self._noise is not None:
                    self._noise.rewind(i, random)
                episode = self.definition.draw_episode(
                    random,
                    None if self.start is None else self.start[i],
                    None if self.airframes is None else self.airframes[i],
                )
                states[row], starts[row], phases[row] = episode.state, episode.start_ned, episode.phase_s
                wind_states[row] = episode.wind_state
                self.episode_airframes[i] = episode.airframe
                if self._noise is not None:
                    self._noise.start(i, random)
                if self._sensor_noise is not None:
                    self._sensor_noise.start(i, episode.sensor_seed)
            if self._varies_airframe:
                self.physics.set_airframes(idx, [self.episode_airframes[i] for i in idx])
            self.physics.set_state(idx, states)
            self.physics.set_controls(self.u_trim, idx, immediate=True)
            self.physics.set_wind_ned(self._core.begin(idx, starts, phases, wind_states), idx)
            self.steps[idx] = 0
            self.time_s[idx] = 0.0
            self.terminated[idx] = False
            self.truncated[idx] = False
            self._snapshot(idx)
        return self.observation()

    def step(self, action) -> BatchedStep:
        """Apply one action per env (N, action_size) for one control step.

        Raises:
            ValueError: an action of the wrong shape or with a non-finite value (nothing is stepped).
        """
        physics = self.physics
        noise = self._noise
        controls, wind_ned = self._core.command(
            action, lambda: noise.draw(self._randoms) if noise is not None else np.zeros((self.n, 3))
        )
        physics.set_controls(controls)
        physics.set_wind_ned(wind_ned)
        physics.step(self.n_sub_steps)
        for _ in range(self.n_sub_steps):  # as MuJoCo advances data.time, one physics step at a time
            self.time_s += physics.timestep
        self._snapshot()
        reward, terms = self.definition.reward(
            self._state, self.task_time_s(), self._core.commands, self._core.previous_commands
        )
        self.steps += 1
        self.truncated = self.steps >= self.step_limit
        self.terminated = self.crashed() & ~self.truncated
        return BatchedStep(self.observation(), reward, terms, self.terminated.copy(), self.truncated.copy())

    def _snapshot(self, reset: np.ndarray | None = None) -> None:
        """The state every observation, reward and termination of this step reads (as the single task's),
        and what the sensors make of it: after a step for every env, after a reset for the envs `reset`
        (their sensor delay filled with the first measurement; the others keep their observation)."""
        self._state = self.physics.state()
        self._controls = self.physics.controls()
        commands = self.physics.commands()
        d = self.definition
        true = d.observation(self._state, self.task_time_s(), commands)
        rows = np.arange(self.n) if reset is None else reset
        noise = self._sensor_noise.draw(rows) if self._sensor_noise is not None else None
        if reset is None:
            self._core.observe(true, commands, noise)
        else:
            self._core.observe_reset(true, commands, noise, reset)

    # -- what the envs see --------------------------------------------------------------------------------

    def observation(self) -> dict[str, np.ndarray]:
        """Every env's observation of the last snapshot (through the sensors), name -> (N, k)."""
        return {k: v.copy() for k, v in self._core.observation.items()}

    def privileged(self) -> np.ndarray:
        """(N, PRIVILEGED_SIZE) what the sensors hide, for a critic in training only (an asymmetric
        actor-critic): PRIVILEGED_ENTRIES of the last snapshot."""
        measured = [self._core.true_observation[k] for k in MEASURED]
        return np.concatenate([*measured, self._controls, self.physics.wind_ned()], axis=-1)

    def state(self) -> np.ndarray:
        """(N, 16) states of the last snapshot."""
        return self._state.copy()

    def controls(self) -> np.ndarray:
        """(N, 4) applied controls [rad]."""
        return self._controls.copy()

    def task_time_s(self) -> np.ndarray:
        """(N,) each task's clock: the time since its reset plus its episode's reference phase [s]."""
        return self.time_s + self.phase_s

    def setpoint_ned(self) -> np.ndarray:
        """(N, 3) set-points [m] at each env's time."""
        return self.definition.setpoint_ned(self.task_time_s())

    def crashed(self) -> np.ndarray:
        """(N,) the crash rules on the last snapshot."""
        return self.definition.crashed(self._state, self.task_time_s(), self.physics.warnings())


HOSTS = ("mujoco", "warp")
"""The batched simulators `BatchedEnvironment` flies on (its `host`)."""


def make_host(
    host: str, n: int, params: aero.HeliParams, aero_kernel=None, device: str = "cpu", airframe=None
):
    """The physics of n helicopters on `host` (HOSTS): `BatchedHelicopter` built for the base `airframe`, or
    `WarpHelicopter` on `device` (models/heli.xml's body: the default airframe only, for now).

    Raises:
        ValueError: an unknown host, a device other than "cpu" for MuJoCo's C host, a Warp device that is
            not present, or another base airframe on the Warp host.
    """
    if host == "warp":
        from aero.airframe_file import read_default
        from heli_mj.warp_host import WarpHelicopter  # the accel extra's mujoco_warp, imported where flown

        if airframe is not None and airframe.digest != read_default().digest:
            raise ValueError(f"the warp host flies the default airframe only, not {airframe.label}")
        return WarpHelicopter(n, params, device=device, aero_kernel=aero_kernel)
    if host != "mujoco":
        raise ValueError(f"host must be one of {', '.join(HOSTS)}, got {host!r}")
    if device != "cpu":
        raise ValueError(f"the mujoco host runs on the cpu only, got device {device!r} (use host='warp')")
    return BatchedHelicopter(n, params, aero_kernel=aero_kernel, airframe=airframe)


def seed_list_of(seeds: int | Sequence[int], n: int | None) -> list[int]:
    """N seeds from a list (whose length must match n if given) or from a base seed and n; N at most
    MAX_HELICOPTERS (checked before the list is made)."""
    if isinstance(seeds, (int, np.integer)):
        if n is None:
            raise ValueError("give n with a base seed, or a list of seeds")
        return [rules.checked_seed(int(seeds) + i) for i in range(check_helicopters(n))]
    if hasattr(seeds, "__len__"):
        check_helicopters(len(seeds), "seeds")
    seed_list = [rules.checked_seed(s) for s in seeds]
    if n is not None and len(seed_list) != n:
        raise ValueError(f"{len(seed_list)} seeds given for n={n}")
    if not seed_list:
        raise ValueError("at least one env is needed")
    return seed_list


def _start_offsets(start: np.ndarray | None, n: int) -> np.ndarray | None:
    """(n, 3) fixed NED start offsets [m] from None, (3,) or (n, 3)."""
    if start is None:
        return None
    s = rules.checked_start(start, shapes=((3,), (n, 3)))
    return np.broadcast_to(s, (n, 3)).copy()


__all__ = ["HOSTS", "BatchedEnvironment", "BatchedStep", "make_host", "seed_list_of"]
