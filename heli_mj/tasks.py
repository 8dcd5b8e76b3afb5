"""The `helicopter` tasks as definitions: what is drawn at a reset, where the set-point is, what is observed.

A `TaskDefinition` holds a task's options (validated once, here) and applies `heli_mj.rules` to one
helicopter or to a batch along leading axes. The dm_control tasks (`heli_mj.helicopter`) and the batched
environment (`heli_mj.batched_env`) both use it; every random draw of an episode goes through
`draw_episode`, so both take the same draws in the same order from a task's RandomState.
"""

from __future__ import annotations

import collections
import functools
import math
import numbers
import os
from dataclasses import dataclass

import numpy as np

import aero
from aero.airframe_file import Airframe, airframe_from_params, read_airframe, read_default, shipped_airframes
from aero.state import POSITION_NED, RATES_B, TILT, VELOCITY_B
from heli_mj import rules
from heli_mj.actuators import ServoActuators, make_actuators
from heli_mj.airframe import DEFAULT_SPREAD, draw_airframe, validated_spread
from heli_mj.sensors import MEASURED, SensorModel, make_sensors
from heli_mj.starts import START_POINTS_NED
from heli_mj.wind import Wind, make_wind


@functools.lru_cache(maxsize=8)
def _trim(params: aero.HeliParams) -> tuple[np.ndarray, np.ndarray]:
    return aero.hover_trim(params)


def hover_trim(params: aero.HeliParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x_trim (16,), u_trim (4,)) of the parameters (cached; fresh copies)."""
    x, u = _trim(params if params is not None else aero.HeliParams())
    return x.copy(), u.copy()


@dataclass
class Episode:
    """What a reset draws: the start offset (3,) NED [m] from the set-point, the initial 16-state, the wind
    model state, the airframe drawn for the episode (None: the base), the seed of the episode's sensor noise (None: perfect
    sensors) and the reference's phase [s] (the task time at the reset: `track` starts its lap there)."""

    start_ned: np.ndarray
    state: np.ndarray
    wind_state: np.ndarray
    airframe: aero.HeliParams | None = None
    sensor_seed: int | None = None
    phase_s: float = 0.0


class TaskDefinition:
    """`hover`: fly to the set-point (NED origin) and hold it with heading north, from one of the 27 starts.

    Args:
        name: the suite task name.
        steps: control steps per episode.
        start: fixed NED start offset (x, y, z) [m]; default: one of the 27 starts drawn per episode.
        action_mode: "direct" (4 actions about the trim) or "gains" (the thesis's 12 feedback gains).
        wind: None, a wind model name (a key of `heli_mj.wind.WIND_MODELS`) or a Wind instance.
        reward: "tolerance" (default; dm_control style, in [0, 1]), "thesis" (3.67-3.70) or "shaped" (thesis
            terms, heading weighted 2/rad, speed and rate damping; for learning).
        airframe: the base airframe: a shipped airframe's name (`evolution_ex`, the default; `xcell60`), an
            airframe file's path, an `aero.airframe_file.Airframe` or an `aero.HeliParams`. The MuJoCo body,
            the trim, the aero and the controllers' model are all its (docs/airframes.md).
        params: an `aero.HeliParams` as the base airframe (the same as `airframe`; give one of the two).
        actuators: "ideal" (default), "servo" (`heli_mj.actuators`) or a ServoActuators.
        sensors: "perfect" (default), "typical" (`heli_mj.sensors`) or a SensorModel.
        airframe_spread: None (the base airframe every episode) or a spread in [0, 0.9]: an airframe drawn
            per episode around the base (`heli_mj.airframe`). Controllers are not told.
        start_jitter: radius [m] of the ball, in [0, rules.MAX_START_JITTER_M], from which a perturbation of
            each start (drawn or fixed) is drawn per episode; 0 (default; `track`: rules.TRACK_START_JITTER_M)
            draws nothing, so the thesis's 27 starts stay exact.

    Raises:
        ValueError: for any option outside these, naming it.
    """

    moving_setpoint = False

    def __init__(
        self,
        name: str = "hover",
        steps: int = rules.EPISODE_STEPS,
        start=None,
        action_mode: str = "direct",
        wind: str | Wind | None = None,
        reward: str = rules.DEFAULT_REWARD,
        params: aero.HeliParams | None = None,
        actuators=None,
        sensors=None,
        airframe=None,
        start_jitter: float = 0.0,
        airframe_spread=None,
    ):
        if not isinstance(action_mode, str) or action_mode not in rules.ACTION_MODES:
            raise ValueError(f"action_mode must be 'direct' or 'gains', got {action_mode!r}")
        if not isinstance(reward, str) or reward not in rules.REWARDS:
            raise ValueError(f"reward must be one of {', '.join(rules.REWARDS)}, got {reward!r}")
        if start is not None:
            start = rules.checked_start(start)
        self.start_jitter_m = _validated_jitter(start_jitter)
        self.name = name
        self.steps = int(steps)
        self.start = start
        self.action_mode = action_mode
        self.reward_kind = reward
        self.wind: Wind = make_wind(wind)
        self.airframe: Airframe = base_airframe(airframe, params)
        self.params = self.airframe.params
        self.x_trim, self.u_trim = hover_trim(self.params)
        self.action_size = rules.ACTION_SIZES[action_mode]
        self.actuators = make_actuators(actuators)
        self.servo = self.actuators if isinstance(self.actuators, ServoActuators) else None
        self.sensors = make_sensors(sensors)
        self.noisy_sensors = isinstance(self.sensors, SensorModel)
        self.airframe_spread = None if airframe_spread is None else validated_spread(airframe_spread)
        self.sensor_sigma = self.sensors.sigma_vector(self.observation_sizes) if self.noisy_sensors else None
        self.measured_size = sum(self.observation_sizes[k] for k in MEASURED)

    @property
    def observation_sizes(self) -> collections.OrderedDict:
        """Observation entries in order -> their sizes."""
        sizes = collections.OrderedDict(rules.OBSERVATION_SIZES)
        if self.moving_setpoint:
            sizes.update(rules.REFERENCE_OBSERVATION_SIZES)
        return sizes

    def policy_misfit(self, action_size: int, keys, observation_size: int) -> str | None:
        """Why a policy that gives action_size actions from the observation entries `keys` (observation_size
        numbers in all) cannot fly this task, or None: the one fit check of every policy file."""
        if action_size != self.action_size:
            return f"gives {action_size} actions, task {self.name!r} ({self.action_mode}) takes {self.action_size}"
        sizes = {
            **rules.REFERENCE_OBSERVATION_SIZES,
            **self.observation_sizes,
        }  # a still reference: rules.with_reference
        missing = [k for k in keys if k not in sizes]
        if missing:
            return f"needs observations {missing} that task {self.name!r} lacks"
        size = sum(sizes[k] for k in keys)
        if size != observation_size:
            return f"takes a {observation_size}-element observation, task {self.name!r}'s {list(keys)} make {size}"
        return None

    # -- a reset ----------------------------------------------------------------------------------------

    def draw_episode(
        self, random: np.random.RandomState, start: np.ndarray | None = None, airframe=None
    ) -> Episode:
        """Every draw of a reset, in order: the start, its jitter (when `start_jitter` > 0), the reference's
        phase (`track`), the task's own (upsets), the wind's, the airframe's (when drawn) and the sensor-noise
        seed (when the sensors are noisy).

        `start` (3,) [m] and `airframe` (a HeliParams) override the task's for this episode (the batched
        environment's per-env starts and airframes)."""
        start = self._draw_start(random) if start is None else np.array(start, dtype=float)
        if self.start_jitter_m > 0.0:
            start = start + rules.random_ball(random, self.start_jitter_m)
        phase_s = self._draw_phase(random)
        x0 = self.x_trim.copy()
        x0[POSITION_NED] = self.setpoint_ned(phase_s) + start
        self._perturb(x0, random)
        wind_state = self.wind.reset(random)
        if airframe is None and self.airframe_spread is not None:
            airframe = draw_airframe(random, self.airframe_spread, self.params)
        sensor_seed = int(random.randint(2**31)) if self.noisy_sensors else None
        return Episode(start, x0, wind_state, airframe, sensor_seed, phase_s)

    def _draw_start(self, random: np.random.RandomState) -> np.ndarray:
        if self.start is not None:
            return self.start.copy()
        return START_POINTS_NED[random.randint(len(START_POINTS_NED))].copy()

    def _draw_phase(self, random: np.random.RandomState) -> float:
        """The reference's phase at the reset [s] (0 without a draw where the set-point is still)."""
        del random
        return 0.0

    def _perturb(self, x0: np.ndarray, random: np.random.RandomState) -> None:
        """Draw the task's own departures from trim into x0 (none for `hover`)."""

    # -- a step -----------------------------------------------------------------------------------------

    def setpoint_ned(self, time_s) -> np.ndarray:
        """The set-point (..., 3) NED [m] at time_s (...,) [s] since the reset."""
        return np.zeros((*np.shape(time_s), 3))

    def reference(self, time_s) -> tuple[np.ndarray, np.ndarray] | None:
        """The observed reference (position, velocity) at time_s, or None where the set-point is still."""
        del time_s
        return None

    def controls(self, action: np.ndarray, observation: dict) -> np.ndarray:
        """The controls U (..., 4) [rad] a validated action commands, given the observation the agent saw
        (the gains mode feeds it back)."""
        if self.action_mode == "direct":
            return rules.direct_controls(action, self.u_trim)
        return rules.gains_controls(action, rules.observed_state(observation), self.x_trim, self.u_trim)

    def observation(self, state: np.ndarray, time_s, controls_rad: np.ndarray) -> collections.OrderedDict:
        """The true observation (no sensor model), its `error_integral` zero (see `integrate_error`)."""
        return rules.observation(state, self.setpoint_ned(time_s), controls_rad, self.reference(time_s))

    def integrate_error(
        self, integral: np.ndarray, observation: dict, reset: np.ndarray | bool
    ) -> np.ndarray:
        """The `error_integral` (..., 4) after `observation` (what the agent sees, through the sensors): zero
        where `reset` (...,) (the observation of a reset), else one control step on from `integral`."""
        stepped = rules.next_error_integral(integral, observation, rules.CONTROL_TIMESTEP_S)
        return np.where(np.asarray(reset)[..., None], 0.0, stepped)

    def shift_commands(
        self, history: np.ndarray, last_command: np.ndarray, reset: np.ndarray | bool
    ) -> np.ndarray:
        """The `command_history` (..., 4 k) after a step whose previous command was last_command (..., 4)
        [rad]; at a reset (where `reset` (...,)) last_command repeated (the trim the episode starts from)."""
        stepped = rules.next_command_history(history, last_command)
        restarted = np.tile(last_command, rules.COMMAND_HISTORY_STEPS)
        return np.where(np.asarray(reset)[..., None], restarted, stepped)

    def measure(self, observation: dict, standard_noise: np.ndarray | None) -> np.ndarray:
        """The measured entries (sensors.MEASURED) flat (..., measured_size), with sensor noise sigma *
        standard_noise added when the sensors are noisy."""
        flat = np.concatenate([observation[k] for k in MEASURED], axis=-1)
        return flat if standard_noise is None else flat + self.sensor_sigma * standard_noise

    def with_measurement(self, observation: dict, measured: np.ndarray) -> collections.OrderedDict:
        """The observation with its measured entries replaced by a (noisy, delayed) measurement."""
        out = collections.OrderedDict(observation)
        offset = 0
        for key in MEASURED:
            size = self.observation_sizes[key]
            out[key] = measured[..., offset : offset + size].copy()
            offset += size
        return out

    def reward(
        self, state: np.ndarray, time_s, commands_rad: np.ndarray, previous_commands_rad: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(the reward (...,), its terms name -> (...,)). The control terms are of the controller's commands
        (the physics' `commands()`, this step's and the last), not of what the servos made of them: a servo
        would otherwise hide a chattering command from the reward (without servos the two are the same)."""
        terms = rules.reward_terms(
            self.reward_kind, state, self.setpoint_ned(time_s), commands_rad, previous_commands_rad
        )
        return rules.total_reward(self.reward_kind, terms), terms

    def crashed(self, state: np.ndarray, time_s, warning) -> np.ndarray:
        return rules.crashed(state, self.setpoint_ned(time_s), warning)


class RecoverDefinition(TaskDefinition):
    """`recover`: return to hover at the set-point from an upset: tilt <= 30 deg in a uniform direction,
    body rates and velocity uniform in balls of 1 rad/s and 2 m/s. Starts at the set-point unless `start`."""

    def _draw_start(self, random):
        return np.zeros(3) if self.start is None else self.start.copy()

    def _perturb(self, x0, random):
        tilt = rules.UPSET_TILT_RAD * random.uniform()
        direction = random.uniform(0, 2 * math.pi)
        x0[TILT] += (tilt * math.cos(direction), tilt * math.sin(direction))
        x0[RATES_B] = rules.random_ball(random, rules.UPSET_RATE_RADPS)
        x0[VELOCITY_B] = rules.random_ball(random, rules.UPSET_SPEED_MPS)


class TrackDefinition(TaskDefinition):
    """`track`: follow a set-point moving round a figure-eight (2 m by 1 m, +-0.25 m in height, one lap per
    10 s); the reference position and velocity are observed and the position error is to the moving
    reference. Each episode's lap starts at a phase drawn from the task's RandomState; the helicopter starts
    at one of the 27 offsets (or at `start`), jittered by `start_jitter`, from the reference's start point."""

    moving_setpoint = True

    def _draw_phase(self, random):
        return float(random.uniform(0.0, rules.TRACK_PERIOD_S))

    def setpoint_ned(self, time_s):
        return rules.track_reference(time_s)[0]

    def reference(self, time_s):
        return rules.track_reference(time_s)


TASKS = collections.OrderedDict(
    hover=(TaskDefinition, rules.EPISODE_STEPS, {}),
    hover_wind=(TaskDefinition, rules.EPISODE_STEPS, {"wind": "random_walk"}),
    recover=(RecoverDefinition, rules.EPISODE_STEPS, {}),
    track=(TrackDefinition, rules.TRACK_STEPS, {"start_jitter": rules.TRACK_START_JITTER_M}),
)
"""Task name -> (definition class, control steps per episode, default options)."""
TASK_OPTIONS = (
    "start", "action_mode", "wind", "reward", "airframe", "params", "actuators", "sensors", "airframe_spread",
    "start_jitter",
)  # fmt: skip
"""The options every task takes (`make_task`, the dm_control task_kwargs, the batched environment)."""
BENCHMARK_FACTORS = {
    "actuators": {"actuators": "servo"},
    "sensors": {"sensors": "typical"},
    "airframes": {"airframe_spread": DEFAULT_SPREAD},
    "weather": {"wind": "gusty"},
}
"""The robustness benchmark's models, one factor each, as the task options that turn it on: `heli robust`
flies them (drawing its airframes itself, one per 27 starts, at this spread by default) and the `robust`
training preset trains on all of them (BENCHMARK_TASK_OPTIONS)."""
ALL_FACTORS = "all"
"""The factor name that turns every factor of the benchmark on (`heli robust --factors`)."""
BENCHMARK_TASK_OPTIONS = {k: v for options in BENCHMARK_FACTORS.values() for k, v in options.items()}
"""Every factor of the benchmark on: the task options of its models."""


def base_airframe(airframe=None, params=None) -> Airframe:
    """The base airframe of the options `airframe` (a shipped name, a file's path, an Airframe or a
    HeliParams) and `params` (a HeliParams); the default airframe where neither is given.

    Raises:
        ValueError: both given, a number (the old spread option, now `airframe_spread`), a bad file or name
            (AirframeError, one line naming the field), or another type.
    """
    if params is not None:
        if airframe is not None:
            raise ValueError("give the base airframe as `airframe` or as `params`, not both")
        if not isinstance(params, aero.HeliParams):
            raise ValueError(f"params must be an aero.HeliParams, got {type(params).__name__}")
        airframe = params
    if airframe is None:
        return read_default()
    if isinstance(airframe, Airframe):
        return airframe
    if isinstance(airframe, aero.HeliParams):
        return airframe_from_params(airframe)
    if isinstance(airframe, numbers.Real):
        raise ValueError(
            f"airframe {airframe!r}: a number is the per-episode spread, now the option `airframe_spread`; "
            "`airframe` names the base airframe (a shipped name, a file or an Airframe)"
        )
    if isinstance(airframe, str | os.PathLike):
        return read_airframe(airframe)
    raise ValueError(
        f"airframe must be a shipped airframe's name ({', '.join(shipped_airframes())}), a file's path, "
        f"an Airframe or an aero.HeliParams, got {type(airframe).__name__}"
    )


def _validated_jitter(start_jitter) -> float:
    """A start jitter radius in [0, rules.MAX_START_JITTER_M] [m]."""
    try:
        value = float(start_jitter)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(start_jitter, bool) or not 0.0 <= value <= rules.MAX_START_JITTER_M:
        raise ValueError(
            f"start_jitter must be a number of metres in [0, {rules.MAX_START_JITTER_M:g}], got {start_jitter!r}"
        )
    return value


def known_task(name: str) -> str:
    """name, if it is a task (TASKS); the one check of a task's name.

    Raises:
        ValueError: naming the unknown task and the tasks there are.
    """
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
    return name


def make_task(name: str, **options) -> TaskDefinition:
    """The definition of task `name` with options (TASK_OPTIONS: start, action_mode, wind, reward, airframe,
    params, actuators, sensors, airframe_spread, start_jitter).

    Raises:
        ValueError: for an unknown task or option, naming it.
    """
    cls, steps, defaults = TASKS[known_task(name)]
    unknown = sorted(set(options) - set(TASK_OPTIONS))
    if unknown:
        raise ValueError(
            f"unknown task option(s) {unknown} for {name!r}; the options are {', '.join(TASK_OPTIONS)}"
        )
    return cls(name=name, steps=steps, **{**defaults, **options})


__all__ = [
    "TASKS",
    "TASK_OPTIONS",
    "Episode",
    "RecoverDefinition",
    "TaskDefinition",
    "TrackDefinition",
    "base_airframe",
    "hover_trim",
    "make_task",
]
