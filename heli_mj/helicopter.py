"""The dm_control domain `helicopter`: set-point hover from 27 starts (thesis section 3.3) and more.

Tasks: `hover` and `hover_wind` (the thesis), `recover` (return to hover from an upset) and `track`
(follow a moving set-point), the thesis's "future work".
"""

from __future__ import annotations

import collections
import math

import numpy as np
from dm_control import suite
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards
from dm_env import specs

import aero
from heli_mj.physics import Physics
from heli_mj.starts import START_POINTS_NED
from heli_mj.wind import Wind, make_wind

_CONTROL_TIMESTEP = 0.03  # (s) thesis table 4.1; 10 physics steps of 3 ms.
_EPISODE_STEPS = 266  # 8 s of 0.03 s control steps (thesis).
_TRACK_STEPS = 333  # 10 s: one lap of the figure-eight.
_CRASH_POSITION_M = 2.0  # (m) any position error component beyond this is a crash.
_CRASH_TILT_RAD = math.pi / 2  # (rad) |phi| or |theta| beyond this is a crash.
_CRASH_SPEED = 100.0  # (m/s, rad/s) any velocity or rate beyond this is a crash (thesis).

# Action mode "direct": U = U_trim + span * action, action in [-1, 1]^4 (rad).
# Collective +-0.15 covers the climb/descent authority the thesis's control ranges give; cyclic +-0.2 rad
# (+-11.5 deg) is the usual swashplate throw of this size of helicopter; pedal +-0.3 rad covers the tail
# thrust needed against the main-rotor torque over the whole collective span.
ACTION_SPAN_RAD = np.array([0.15, 0.2, 0.2, 0.3])
# Action mode "gains" (thesis eqs. 3.63-3.66, appendix A): 12 actions in [-1, 1] scale GAIN_MAX into
# feedback gains on the normalised deviations from trim; the control is U_trim + span * tanh(feedback).
GAIN_MAX = 5.0  # appendix A multiplies the normalised observation by 5.
GAIN_STATE_SCALE = {  # normalisation of each fed-back state (its unit)
    "x": 1.0, "y": 1.0, "z": 1.0,  # m
    "u": 1.0, "v": 1.0, "w": 1.0,  # m/s
    "p": 1.0, "q": 1.0, "r": 1.0,  # rad/s
    "phi": 0.5, "theta": 0.5, "psi": 0.5,  # rad
}  # fmt: skip
# Which state each of the 12 gains multiplies, per control channel (eqs. 3.63-3.66; appendix A's code
# feeds u, not v, to the longitudinal cyclic, which is the physical choice and the one used here).
GAIN_LAYOUT = (
    ("d_col", ("z", "w")),
    ("d_lat", ("y", "v", "p", "phi")),
    ("d_lon", ("x", "u", "q", "theta")),
    ("d_ped", ("r", "psi")),
)
_STATE_INDEX = {name: i for i, name in enumerate(aero.STATE_NAMES)}

# Rewards "thesis" (3.67-3.70) and "shaped": 18.8 per step minus weighted terms (weights per unit:
# position per m of |X - X_set|_2, heading per rad of |psi|, control per rad of |U|_2, control_rate per
# rad of |U - U_prev|_1, speed per m/s of |V_body|_2, rates per rad/s of |omega|_2).
# "shaped" is for learning, not the thesis's: heading weighted 2 per rad instead of 0.25 (the success test
# asks |psi| <= 5 deg, which 0.25 barely rewards, DESIGN.md); control changes 1 per rad instead of 0.08
# (SAC otherwise learns a chattering bang-bang hover whose rectified effects leave a steady offset); light
# damping on body speed and rates.
_FLYING_REWARD = 18.8
_PENALTY_WEIGHTS = {
    "thesis": {"position": 10.0, "heading": 0.25, "control": 0.015, "control_rate": 0.08},
    "shaped": {
        "position": 10.0,
        "heading": 2.0,
        "control": 0.015,
        "control_rate": 1.0,
        "speed": 0.2,
        "rates": 0.1,
    },
}
REWARDS = ("thesis", "shaped", "tolerance")

# `recover` upsets.
_UPSET_TILT_RAD = math.radians(30.0)
_UPSET_RATE_RADPS = 1.0
_UPSET_SPEED_MPS = 2.0
# `track`: a figure-eight 2 m long (x) and 1 m wide (y), one lap in 10 s, climbing 0.25 m on the
# forward half and descending on the way back (so that every axis of the reference moves).
_TRACK_HALF_LENGTH_M = 1.0
_TRACK_HEAVE_M = 0.25
_TRACK_PERIOD_S = 10.0

SUITE = containers.TaggedTasks()


def get_model_and_assets() -> tuple[bytes, dict]:
    """The scene XML and its assets (the helicopter MJCF it includes)."""
    from heli_mj.physics import MODELS_DIR

    return (MODELS_DIR / "scene.xml").read_bytes(), {"heli.xml": (MODELS_DIR / "heli.xml").read_bytes()}


def _environment(
    name: str, task_cls: type, steps: int, time_limit, random, environment_kwargs, task_kwargs
) -> control.Environment:
    """A control.Environment of task `name`: 0.03 s control steps, `steps` of them unless time_limit (s)."""
    task = task_cls(random=random, **task_kwargs)
    task.name = name
    physics = Physics.from_xml_string(*get_model_and_assets())
    kwargs = dict(environment_kwargs or {})
    if time_limit is not None:
        kwargs["time_limit"] = time_limit
    kwargs.setdefault("time_limit", steps * _CONTROL_TIMESTEP)
    kwargs.setdefault("control_timestep", _CONTROL_TIMESTEP)
    return control.Environment(physics, task, **kwargs)


@SUITE.add("benchmarking")
def hover(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> control.Environment:
    """Return to and hold the set-point from one of the 27 starts (thesis section 3.3), still air."""
    return _environment("hover", Hover, _EPISODE_STEPS, time_limit, random, environment_kwargs, task_kwargs)


@SUITE.add("benchmarking")
def hover_wind(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> control.Environment:
    """`hover` in the thesis's random-walk wind (eq. 4.1) unless another `wind` is given."""
    task_kwargs.setdefault("wind", "random_walk")
    return _environment(
        "hover_wind", Hover, _EPISODE_STEPS, time_limit, random, environment_kwargs, task_kwargs
    )


@SUITE.add("benchmarking")
def recover(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> control.Environment:
    """Return to hover at the set-point from an upset: tilt <= 30 deg, rates <= 1 rad/s, speed <= 2 m/s."""
    return _environment(
        "recover", Recover, _EPISODE_STEPS, time_limit, random, environment_kwargs, task_kwargs
    )


@SUITE.add("benchmarking")
def track(time_limit=None, random=None, environment_kwargs=None, **task_kwargs) -> control.Environment:
    """Follow a set-point moving round a 2 m figure-eight; the reference is observed."""
    return _environment("track", Track, _TRACK_STEPS, time_limit, random, environment_kwargs, task_kwargs)


class Hover(base.Task):
    """Fly to the set-point (NED origin) and hold it with heading north.

    Args:
        random: seed or np.random.RandomState for every draw of the task.
        start: fixed NED start offset (x, y, z) [m]; default: one of the 27 starts drawn per episode.
        action_mode: "direct" (4 actions about the trim) or "gains" (the thesis's 12 feedback gains).
        wind: None, a wind model name ("none", "constant", "random_walk", "dryden") or a Wind instance.
        reward: "thesis" (3.67-3.70), "shaped" (thesis terms, heading weighted 2/rad, speed and rate
            damping; for learning) or "tolerance" (dm_control style, in [0, 1]).
    """

    def __init__(
        self, random=None, start=None, action_mode: str = "direct", wind=None, reward: str = "thesis"
    ):
        if action_mode not in ("direct", "gains"):
            raise ValueError(f"action_mode must be 'direct' or 'gains', got {action_mode!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        if start is not None:
            start = np.asarray(start, dtype=float)
            if start.shape != (3,) or not np.all(np.isfinite(start)):
                raise ValueError(f"start must be a finite NED offset (x, y, z) in m, got {start!r}")
        self.start = start
        self.action_mode = action_mode
        self.reward_kind = reward
        self.wind: Wind = make_wind(wind)
        self.x_trim, self.u_trim = aero.hover_trim()
        self.action_span_rad = ACTION_SPAN_RAD.copy()
        self.name = type(self).__name__.lower()  # the factory sets the suite task name
        self.reward_terms: dict[str, float] = {}
        self.start_ned = np.zeros(3)
        self._previous_controls = self.u_trim.copy()
        n = 4 if action_mode == "direct" else 12
        self._action_spec = specs.BoundedArray(
            (n,), np.float64, -np.ones(n), np.ones(n), name=f"{action_mode}_action"
        )
        self._state = self.x_trim.copy()  # the snapshot a step's observation, reward and termination read
        self._setpoint = np.zeros(3)
        self._gain_index = [[_STATE_INDEX[s] for s in states] for _, states in GAIN_LAYOUT]
        self._gain_scale = [np.array([GAIN_STATE_SCALE[s] for s in states]) for _, states in GAIN_LAYOUT]
        super().__init__(random=random)

    # -- episode ------------------------------------------------------------------------------------

    def _draw_start(self) -> np.ndarray:
        if self.start is not None:
            return self.start.copy()
        return START_POINTS_NED[self.random.randint(len(START_POINTS_NED))].copy()

    def _initial_state(self) -> np.ndarray:
        x0 = self.x_trim.copy()
        x0[9:12] = self.start_ned
        return x0

    def initialize_episode(self, physics: Physics) -> None:
        physics.raise_on_warning = False  # a MuJoCo warning ends the episode as a crash instead
        self.start_ned = self._draw_start()
        physics.set_state(self._initial_state())
        physics.set_controls(self.u_trim)
        physics.set_wind_ned(self.wind.reset(self.random))
        self._previous_controls = self.u_trim.copy()
        self.reward_terms = {}
        super().initialize_episode(physics)  # calls after_step, which takes the first snapshot

    def after_step(self, physics: Physics) -> None:
        """Snapshot the state once; the step's observation, reward and termination all read it."""
        self._state = physics.state()
        self._setpoint = self.setpoint_ned(physics)
        super().after_step(physics)

    def setpoint_ned(self, physics: Physics) -> np.ndarray:
        """The set-point at the current time (NED) [m]."""
        del physics
        return np.zeros(3)

    # -- actions ------------------------------------------------------------------------------------

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        del physics
        return self._action_spec

    def controls_from_action(self, action: np.ndarray, physics: Physics) -> np.ndarray:
        """The controls U [rad] an action in [-1, 1] commands in the current state."""
        if self.action_mode == "direct":
            return self.u_trim + self.action_span_rad * action
        state = self._state - self.x_trim  # deviations from hover trim (roll trim is -2.8 deg)
        state[9:12] -= self._setpoint
        feedback = np.empty(4)
        offset = 0
        for channel, (idx, scale) in enumerate(zip(self._gain_index, self._gain_scale, strict=True)):
            gains = GAIN_MAX * action[offset : offset + len(idx)]
            feedback[channel] = gains @ (state[idx] / scale)
            offset += len(idx)
        return self.u_trim + self.action_span_rad * np.tanh(feedback)

    def before_step(self, action, physics: Physics) -> None:
        spec = self._action_spec
        action = np.asarray(action, dtype=float)
        if action.shape != spec.shape:
            raise ValueError(
                f"action must have shape {spec.shape} for action_mode {self.action_mode!r}, got {action.shape}"
            )
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains a non-finite value: {action}")
        self._previous_controls = physics.controls()
        physics.set_controls(self.controls_from_action(np.clip(action, -1.0, 1.0), physics))
        physics.set_wind_ned(self.wind.step(self.random, _CONTROL_TIMESTEP))  # the wind of this step

    # -- observation, reward, termination -------------------------------------------------------------

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Position error (NED, m), body velocity (m/s), body rates (rad/s), Euler angles (rad), flapping
        (rad) and the last applied controls (rad)."""
        x = self._state
        obs = collections.OrderedDict()
        obs["position_error"] = x[9:12] - self._setpoint
        obs["velocity_body"] = x[0:3].copy()
        obs["angular_velocity"] = x[3:6].copy()
        obs["euler"] = x[6:9].copy()
        obs["flapping"] = x[12:16].copy()
        obs["controls"] = physics.controls()
        return obs

    def _reward_terms(self, physics: Physics) -> dict[str, float]:
        x = self._state
        error = _norm(x[9:12] - self._setpoint)
        heading = abs(float(x[8]))
        controls = physics.controls()
        rate = float(np.abs(controls - self._previous_controls).sum())
        if self.reward_kind in _PENALTY_WEIGHTS:
            values = {
                "position": error,
                "heading": heading,
                "control": _norm(controls),
                "control_rate": rate,
                "speed": _norm(x[0:3]),
                "rates": _norm(x[3:6]),
            }
            terms = {"flying": _FLYING_REWARD}
            terms.update({k: -w * values[k] for k, w in _PENALTY_WEIGHTS[self.reward_kind].items()})
            return terms
        return {  # factors in [0, 1]; the reward is their product
            "position": float(rewards.tolerance(error, bounds=(0, 0.02), margin=1.0, sigmoid="long_tail")),
            "heading": float(rewards.tolerance(heading, bounds=(0, math.radians(2)), margin=math.pi / 2, sigmoid="long_tail")),
            "smoothness": float((1 + rewards.tolerance(rate, bounds=(0, 0.01), margin=0.2, value_at_margin=0.1)) / 2),
        }  # fmt: skip

    def get_reward(self, physics: Physics) -> float:
        self.reward_terms = self._reward_terms(physics)
        if self.reward_kind != "tolerance":
            return float(sum(self.reward_terms.values()))
        return float(np.prod(list(self.reward_terms.values())))

    def crashed(self, physics: Physics) -> bool:
        """The crash rules of DESIGN.md: out of the box, tilted past 90 deg, too fast, non-finite, or a warning."""
        state = self._state
        if not np.all(np.isfinite(state)) or np.any(physics.data.warning.number):
            return True
        error = state[9:12] - self._setpoint
        return bool(
            np.any(np.abs(error) > _CRASH_POSITION_M)
            or np.any(np.abs(state[6:8]) > _CRASH_TILT_RAD)
            or np.any(np.abs(state[0:6]) > _CRASH_SPEED)
        )

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.crashed(physics) else None


class Recover(Hover):
    """Return to hover from an upset at the set-point: tilt <= 30 deg, rates <= 1 rad/s, speed <= 2 m/s."""

    def _draw_start(self) -> np.ndarray:
        return np.zeros(3) if self.start is None else self.start.copy()

    def _initial_state(self) -> np.ndarray:
        x0 = super()._initial_state()
        tilt = _UPSET_TILT_RAD * self.random.uniform()
        direction = self.random.uniform(0, 2 * math.pi)
        x0[6] += tilt * math.cos(direction)
        x0[7] += tilt * math.sin(direction)
        x0[3:6] = _random_ball(self.random, _UPSET_RATE_RADPS)
        x0[0:3] = _random_ball(self.random, _UPSET_SPEED_MPS)
        return x0


class Track(Hover):
    """Follow a set-point moving round a figure-eight (2 m by 1 m, +-0.25 m in height, one lap per 10 s).

    The observation adds the reference position and velocity (NED); the position error is to the moving
    reference. Starts at the reference's start point (plus `start`, if given).
    """

    def _draw_start(self) -> np.ndarray:
        return np.zeros(3) if self.start is None else self.start.copy()

    def reference(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position [m] and velocity [m/s] in NED at time_s."""
        w = 2 * math.pi / _TRACK_PERIOD_S
        a = _TRACK_HALF_LENGTH_M
        h = _TRACK_HEAVE_M
        pos = np.array(
            [a * math.sin(w * time_s), 0.5 * a * math.sin(2 * w * time_s), -h * math.sin(w * time_s)]
        )
        vel = w * np.array(
            [a * math.cos(w * time_s), a * math.cos(2 * w * time_s), -h * math.cos(w * time_s)]
        )
        return pos, vel

    def setpoint_ned(self, physics: Physics) -> np.ndarray:
        return self.reference(physics.data.time)[0]

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = super().get_observation(physics)
        obs["reference_position"], obs["reference_velocity"] = self.reference(physics.data.time)
        return obs


def _norm(v: np.ndarray) -> float:
    """Euclidean norm as a float (cheaper than np.linalg.norm on 3-4 elements)."""
    return math.sqrt(float(v @ v))


def _random_ball(random: np.random.RandomState, radius: float) -> np.ndarray:
    """A vector drawn uniformly from the 3-D ball of the given radius."""
    v = random.standard_normal(3)
    return radius * random.uniform() ** (1 / 3) * v / np.linalg.norm(v)


def register() -> None:
    """Make `helicopter` a dm_control suite domain (suite.load, and TorchRL's DMControlEnv)."""
    import sys

    module = sys.modules[__name__]
    if suite._DOMAINS.get("helicopter") is module:
        return
    suite._DOMAINS["helicopter"] = module
    tasks = tuple(("helicopter", name) for name in SUITE)
    bench = tuple(("helicopter", name) for name in SUITE.tagged("benchmarking"))
    suite.ALL_TASKS = tuple(t for t in suite.ALL_TASKS if t[0] != "helicopter") + tasks
    suite.BENCHMARKING = tuple(t for t in suite.BENCHMARKING if t[0] != "helicopter") + bench
    suite.TASKS_BY_DOMAIN = {**suite.TASKS_BY_DOMAIN, "helicopter": tuple(SUITE)}


def load(task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None):
    """Same as dm_control.suite.load("helicopter", task_name, task_kwargs, environment_kwargs)."""
    register()
    return suite.load("helicopter", task_name, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
