"""The dm_control domain `helicopter`: set-point hover from 27 starts (thesis section 3.3) and more.

Tasks: `hover` and `hover_wind` (the thesis), `recover` (return to hover from an upset) and `track`
(follow a moving set-point), the thesis's "future work". The rules of every task live in
`heli_mj.rules` and `heli_mj.tasks`; this module only adapts them to dm_control's `base.Task`.
"""

from __future__ import annotations

import numpy as np
from dm_control import suite
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from heli_mj import rules
from heli_mj.physics import MODELS_DIR, Physics
from heli_mj.task_state import TaskState
from heli_mj.tasks import TASKS, TaskDefinition, make_task

SUITE = containers.TaggedTasks()


def get_model_and_assets() -> tuple[bytes, dict]:
    """The scene XML and its assets (the helicopter MJCF it includes): the template the default airframe
    fills in (heli_mj.model_build; the tasks build their model from their airframe)."""
    return (MODELS_DIR / "scene.xml").read_bytes(), {"heli.xml": (MODELS_DIR / "heli.xml").read_bytes()}


class HelicopterEnvironment(control.Environment):
    """dm_control's Environment with the task's definition as `definition`, as the batched environment has
    it: what a controller is built for, either host alike."""

    @property
    def definition(self) -> TaskDefinition:
        return self.task.definition

    def truth(self) -> tuple[list, np.ndarray]:
        """What no sensor tells, as the batched environment's `truth()` for one helicopter: [the airframe
        flown] and the episode's steady wind (1, 3) NED [m/s] (what `lqr_oracle` is told)."""
        return [self.physics.params], self.task.steady_wind_ned()[None]


def _environment(name: str, time_limit, random, environment_kwargs, task_kwargs) -> HelicopterEnvironment:
    """A HelicopterEnvironment of task `name`: 0.03 s control steps, the task's steps unless time_limit (s)."""
    if not (random is None or isinstance(random, np.random.RandomState)):
        try:
            rules.checked_seed(random)
        except ValueError:
            raise ValueError(
                f"random must be a seed (an integer in 0..2**32-1), a RandomState or None, got {random!r}"
            ) from None
    task = Helicopter(make_task(name, **task_kwargs), random=random)
    physics = Physics.from_airframe(task.definition.airframe)
    physics.servo = task.definition.servo
    kwargs = dict(environment_kwargs or {})
    if time_limit is not None:
        kwargs["time_limit"] = time_limit
    kwargs.setdefault("time_limit", task.definition.steps * rules.CONTROL_TIMESTEP_S)
    kwargs["time_limit"] = rules.checked_time_limit(kwargs["time_limit"], unlimited=True)
    kwargs.setdefault("control_timestep", rules.CONTROL_TIMESTEP_S)
    return HelicopterEnvironment(physics, task, **kwargs)


@SUITE.add("benchmarking")
def hover(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> HelicopterEnvironment:
    """Return to and hold the set-point from one of the 27 starts (thesis section 3.3), still air."""
    return _environment("hover", time_limit, random, environment_kwargs, task_kwargs)


@SUITE.add("benchmarking")
def hover_wind(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> HelicopterEnvironment:
    """`hover` in the thesis's random-walk wind (eq. 4.1) unless another `wind` is given."""
    return _environment("hover_wind", time_limit, random, environment_kwargs, task_kwargs)


@SUITE.add("benchmarking")
def recover(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> HelicopterEnvironment:
    """Return to hover at the set-point from an upset: tilt <= 30 deg, rates <= 1 rad/s, speed <= 2 m/s."""
    return _environment("recover", time_limit, random, environment_kwargs, task_kwargs)


@SUITE.add("benchmarking")
def track(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> HelicopterEnvironment:
    """Follow a set-point moving round a 2 m figure-eight; the reference is observed."""
    return _environment("track", time_limit, random, environment_kwargs, task_kwargs)


assert tuple(SUITE) == tuple(TASKS), "every task definition has a suite factory"


class Helicopter(base.Task):
    """A `heli_mj.tasks.TaskDefinition` as a dm_control task; every draw comes from `self.random`.

    Args:
        definition: the task (its options validated there).
        random: seed or np.random.RandomState for every draw of the task.
    """

    def __init__(self, definition: TaskDefinition, random=None):
        self.definition = definition
        self.name = definition.name
        self.action_mode = definition.action_mode
        self.reward_kind = definition.reward_kind
        self.wind = definition.wind
        self.x_trim, self.u_trim = definition.x_trim, definition.u_trim
        self.action_span_rad = rules.ACTION_SPAN_RAD.copy()
        self.reward_terms: dict[str, float] = {}
        n = definition.action_size
        self._action_spec = specs.BoundedArray(
            (n,), np.float64, -np.ones(n), np.ones(n), name=f"{definition.action_mode}_action"
        )
        self._state = self.x_trim.copy()  # the snapshot a step's observation, reward and termination read
        self._task_time_s = 0.0  # the task's clock of that snapshot: time since the reset plus the phase [s]
        self._core = TaskState(definition)  # the sequence the batched environment runs too
        self._sensor_random: np.random.RandomState | None = None
        self._new_episode = True
        super().__init__(random=random)

    @property
    def start_ned(self) -> np.ndarray:
        """The episode's start offset from the set-point (NED) [m]."""
        return self._core.start_ned

    def steady_wind_ned(self) -> np.ndarray:
        """The steady part (3,) of the episode's wind, NED [m/s]."""
        return self._core.steady_wind_ned()

    def initialize_episode(self, physics: Physics) -> None:
        physics.raise_on_warning = False  # a MuJoCo warning ends the episode as a crash instead
        episode = self.definition.draw_episode(self.random)
        if self.definition.airframe_spread is not None:
            physics.set_airframe(episode.airframe)
        physics.set_state(episode.state)
        physics.set_controls(self.u_trim, immediate=True)
        physics.set_wind_ned(self._core.begin(None, episode.start_ned, episode.phase_s, episode.wind_state))
        if episode.sensor_seed is not None:
            self._sensor_random = np.random.RandomState(episode.sensor_seed)
        self.reward_terms = {}
        self._new_episode = True
        super().initialize_episode(physics)  # calls after_step, which takes the first snapshot

    def after_step(self, physics: Physics) -> None:
        """Snapshot the state once, and what the sensors make of it: the step's observation, reward and
        termination all read it."""
        d = self.definition
        self._state = physics.state()
        self._task_time_s = self.task_time_s(physics)
        reset, self._new_episode = self._new_episode, False
        commands = physics.commands()
        noise = self._sensor_random.standard_normal(d.measured_size) if d.noisy_sensors else None
        true = d.observation(self._state, self._task_time_s, commands)
        if reset:
            self._core.observe_reset(true, commands, noise)
        else:
            self._core.observe(true, commands, noise)
        super().after_step(physics)

    def task_time_s(self, physics: Physics) -> float:
        """The task's clock: the time since the reset plus the episode's reference phase [s]."""
        return physics.data.time + float(self._core.phase_s)

    def setpoint_ned(self, physics: Physics) -> np.ndarray:
        """The set-point at the current time (NED) [m]."""
        return self.definition.setpoint_ned(self.task_time_s(physics))

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        del physics
        return self._action_spec

    def before_step(self, action, physics: Physics) -> None:
        wind = self.wind
        controls, wind_ned = self._core.command(
            action, lambda: wind.noise(self.random, 1)[0] if wind.draws_per_step else np.zeros(3)
        )
        physics.set_controls(controls)
        physics.set_wind_ned(wind_ned)  # the wind of this step

    def get_observation(self, physics: Physics):
        """Position error (NED, m), body velocity (m/s), body rates (rad/s), Euler angles (rad), flapping
        (rad), the last commanded controls (rad), the observed error's integral (m s, rad s), the two commands
        before the last (rad); for `track` also
        the reference position and velocity; all through the task's sensors."""
        if self._core.observation is None:  # dm_control asks for the spec before the first reset
            return self.definition.observation(physics.state(), physics.data.time, physics.commands())
        return self._core.observation

    def get_reward(self, physics: Physics) -> float:
        reward, terms = self.definition.reward(
            self._state, self._task_time_s, physics.commands(), self._core.previous_commands
        )
        self.reward_terms = {k: float(v) for k, v in terms.items()}
        return float(reward)

    def crashed(self, physics: Physics) -> bool:
        """The crash rules of `heli_mj.rules.crashed`, with MuJoCo's warnings as the simulator warning."""
        return bool(
            self.definition.crashed(self._state, self._task_time_s, np.any(physics.data.warning.number))
        )

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.crashed(physics) else None


def register() -> None:
    """Make `helicopter` a dm_control suite domain (suite.load, and TorchRL's DMControlEnv)."""
    import sys

    module = sys.modules[__name__]
    if suite._DOMAINS.get("helicopter") is module:
        return
    suite._DOMAINS["helicopter"] = module
    ours = {
        "ALL_TASKS": tuple(("helicopter", name) for name in SUITE),
        "BENCHMARKING": tuple(("helicopter", name) for name in SUITE.tagged("benchmarking")),
        "NO_REWARD_VIZ": tuple(("helicopter", name) for name in SUITE.tagged("no_reward_visualization")),
    }
    ours["EXTRA"] = tuple(t for t in ours["ALL_TASKS"] if t not in ours["BENCHMARKING"])
    ours["REWARD_VIZ"] = tuple(t for t in ours["ALL_TASKS"] if t not in ours["NO_REWARD_VIZ"])
    for name, tasks in ours.items():  # dm_control's lists, with the helicopter's as its tags say
        setattr(suite, name, tuple(t for t in getattr(suite, name) if t[0] != "helicopter") + tasks)
    suite.TASKS_BY_DOMAIN = {**suite.TASKS_BY_DOMAIN, "helicopter": tuple(SUITE)}


def load(task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None):
    """Same as dm_control.suite.load("helicopter", task_name, task_kwargs, environment_kwargs)."""
    register()
    return suite.load("helicopter", task_name, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
