"""The rules of the `helicopter` tasks, written once for one helicopter or a batch along leading axes.

Both the dm_control tasks (`heli_mj.helicopter`) and the batched environment (`heli_mj.batched_env`)
call these functions: a state is (..., 16) in docs/MODEL.md's order, controls (..., 4) [rad], positions
(..., 3) NED [m]. Every constant of the tasks lives here, with its unit.
"""

from __future__ import annotations

import collections
import functools
import math
import operator

import numpy as np
from dm_control.utils import rewards

from aero.state import (
    EULER,
    FLAPPING,
    POSITION_NED,
    PSI,
    RATES_B,
    STATE_INDEX,
    TILT,
    VELOCITIES_B,
    VELOCITY_B,
)

# -- time -------------------------------------------------------------------------------------------------
CONTROL_TIMESTEP_S = 0.03
"""Control step [s] (thesis table 4.1): 10 physics steps of 3 ms."""
EPISODE_STEPS = 266
"""Control steps of `hover`, `hover_wind` and `recover`: 8 s (thesis)."""
TRACK_STEPS = 333
"""Control steps of `track`: 10 s, one lap of the figure-eight."""

# -- crash rules (docs/DESIGN.md "Tasks") -------------------------------------------------------------------
CRASH_POSITION_M = 2.0
"""Any NED component of the position error beyond this is a crash [m]."""
CRASH_TILT_RAD = math.pi / 2
"""|phi| or |theta| beyond this is a crash [rad]."""
CRASH_SPEED = 100.0
"""Any body velocity [m/s] or rate [rad/s] component beyond this is a crash (thesis)."""

# -- actions ------------------------------------------------------------------------------------------------
ACTION_MODES = ("direct", "gains")
ACTION_SPAN_RAD = np.array([0.15, 0.2, 0.2, 0.3])
"""Action mode "direct": U = U_trim + span * action, action in [-1, 1]^4 [rad].

Collective +-0.15 covers the climb/descent authority the thesis's control ranges give; cyclic +-0.2 rad
(+-11.5 deg) is the usual swashplate throw of this size of helicopter; pedal +-0.3 rad covers the tail
thrust needed against the main-rotor torque over the whole collective span."""
GAIN_MAX = 5.0
"""Action mode "gains" (thesis eqs. 3.63-3.66, appendix A): 12 actions in [-1, 1] scale GAIN_MAX into feedback
gains on the normalised deviations from trim; U = U_trim + span * tanh(feedback). Appendix A multiplies the
normalised observation by 5."""
GAIN_STATE_SCALE = {  # normalisation of each fed-back state (its unit)
    "x": 1.0, "y": 1.0, "z": 1.0,  # m
    "u": 1.0, "v": 1.0, "w": 1.0,  # m/s
    "p": 1.0, "q": 1.0, "r": 1.0,  # rad/s
    "phi": 0.5, "theta": 0.5, "psi": 0.5,  # rad
}  # fmt: skip
GAIN_LAYOUT = (
    ("d_col", ("z", "w")),
    ("d_lat", ("y", "v", "p", "phi")),
    ("d_lon", ("x", "u", "q", "theta")),
    ("d_ped", ("r", "psi")),
)
"""Which state each of the 12 gains multiplies, per control channel (eqs. 3.63-3.66; appendix A's code feeds
u, not v, to the longitudinal cyclic, which is the physical choice and the one used here)."""
ACTION_SIZES = {"direct": 4, "gains": sum(len(states) for _, states in GAIN_LAYOUT)}

# -- rewards ------------------------------------------------------------------------------------------------
REWARDS = ("tolerance", "thesis", "shaped")
DEFAULT_REWARD = "tolerance"
"""The tasks' default reward: dm_control's convention, in [0, 1] per step. The thesis's is reward="thesis"."""
FLYING_REWARD = 18.8
"""Rewards "thesis" (3.67-3.70) and "shaped": this per step minus the weighted penalties."""
PENALTY_WEIGHTS = {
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
"""Weights per unit: position per m of |X - X_set|_2, heading per rad of |psi|, control per rad of |U|_2,
control_rate per rad of |U - U_prev|_1, speed per m/s of |V_body|_2, rates per rad/s of |omega|_2.
"shaped" is for learning, not the thesis's: heading weighted 2 per rad instead of 0.25 (the success test asks
|psi| <= 5 deg, which 0.25 barely rewards); control changes 1 per rad instead of 0.08 (SAC otherwise learns a
chattering bang-bang hover whose rectified effects leave a steady offset); light damping on speed and rates."""
TOLERANCE_POSITION_M = (0.02, 1.0)
"""Reward "tolerance": (bound, margin) of the position error [m], long-tail sigmoid."""
TOLERANCE_HEADING_RAD = (math.radians(2.0), math.pi / 2)
"""Reward "tolerance": (bound, margin) of |psi| [rad], long-tail sigmoid."""
TOLERANCE_CONTROL_RATE_RAD = (0.01, 0.2, 0.1)
"""Reward "tolerance": (bound, margin, value at margin) of |U - U_prev|_1 [rad]; its factor is (1 + t) / 2."""

# -- starts, upsets, the track ----------------------------------------------------------------------------
UPSET_TILT_RAD = math.radians(30.0)
"""`recover`: largest initial tilt [rad] (direction uniform)."""
UPSET_RATE_RADPS = 1.0
"""`recover`: radius of the ball the initial body rates are drawn from [rad/s]."""
UPSET_SPEED_MPS = 2.0
"""`recover`: radius of the ball the initial body velocity is drawn from [m/s]."""
TRACK_HALF_LENGTH_M = 1.0
"""`track`: the figure-eight is 2 x this long (x) and this wide (y) [m]."""
TRACK_HEAVE_M = 0.25
"""`track`: climb on the forward half, descent on the way back [m] (so every axis of the reference moves)."""
TRACK_PERIOD_S = 10.0
"""`track`: one lap [s]; each episode's reference starts at a phase drawn uniformly from [0, TRACK_PERIOD_S)."""
TRACK_START_JITTER_M = 0.2
"""`track`: default `start_jitter` [m], so that its seed moves the starts as well as the lap's phase."""
MAX_START_JITTER_M = 0.5
"""Largest `start_jitter` [m]: a 1 m start offset plus the jitter stays inside the +-2 m crash box."""

# -- observations -------------------------------------------------------------------------------------------
COMMAND_HISTORY_STEPS = 2
"""Commands kept in `command_history` besides the last (`controls`): with a servo's lag and the sensors' delay
the state a controller needs includes where the servos are headed, which the recent commands tell (as
Learning-to-Fly's action history does for a quadrotor's motor delay)."""
OBSERVATION_SIZES = collections.OrderedDict(
    position_error=3,
    velocity_body=3,
    angular_velocity=3,
    euler=3,
    flapping=4,
    controls=4,
    error_integral=4,
    command_history=4 * COMMAND_HISTORY_STEPS,
)
"""Observation entries, in order, and their sizes: position error (NED, m), body velocity (m/s), body rates
(rad/s), Euler angles (rad), flapping (rad), the last commanded controls (rad: what the servos were told,
which the flight computer knows; with ideal actuators also the applied ones), and the time integral of the
observed position error (NED, m s) and heading (rad s) since the reset (`error_integral`), and the commands
(rad) of the COMMAND_HISTORY_STEPS steps before the last, newest first (`command_history`; trim before the
first step)."""
ERROR_INTEGRAL_LIMIT = np.array([1.0, 1.0, 1.0, 0.5])
"""Each component of `error_integral` is clipped to +- this (x, y, z [m s], heading [rad s]): anti-windup,
so an integral wound up far from the set-point does not outlast the approach."""
REFERENCE_OBSERVATION_SIZES = collections.OrderedDict(reference_position=3, reference_velocity=3)
"""Entries added where the set-point moves (`track`): reference position (NED, m) and velocity (NED, m/s).
A task whose set-point is still does not emit them (dm_control's suite_test refuses constant observation
elements); `with_reference` gives them for a policy that reads every task (`heli train --tasks`)."""


def with_reference(observation: dict) -> dict:
    """The observation with the reference entries a still task leaves out: its set-point, the origin (its
    position error is the position), and zero velocity, along the observation's leading axes. The one layout
    of every task for a policy trained on several; an observation that has them is returned as it is."""
    if all(k in observation for k in REFERENCE_OBSERVATION_SIZES):
        return observation
    lead = np.shape(observation["position_error"])[:-1]
    still = {k: np.zeros((*lead, n)) for k, n in REFERENCE_OBSERVATION_SIZES.items()}
    return {**observation, **still}


def _norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis."""
    return np.sqrt(np.sum(v * v, axis=-1))


def position_error_ned(state: np.ndarray, setpoint_ned: np.ndarray) -> np.ndarray:
    """Position minus set-point (..., 3) NED [m]."""
    return state[..., POSITION_NED] - setpoint_ned


def observation(
    state: np.ndarray,
    setpoint_ned: np.ndarray,
    controls_rad: np.ndarray,
    reference: tuple[np.ndarray, np.ndarray] | None = None,
) -> collections.OrderedDict:
    """The observation dict (entries as OBSERVATION_SIZES, then REFERENCE_OBSERVATION_SIZES if given).

    Its `error_integral` is zero and its `command_history` the controls repeated: the host keeps the running
    integral (`next_error_integral`) and history (`next_command_history`) and sets them."""
    obs = collections.OrderedDict()
    obs["position_error"] = position_error_ned(state, setpoint_ned)
    obs["velocity_body"] = state[..., VELOCITY_B].copy()
    obs["angular_velocity"] = state[..., RATES_B].copy()
    obs["euler"] = state[..., EULER].copy()
    obs["flapping"] = state[..., FLAPPING].copy()
    obs["controls"] = np.array(controls_rad, dtype=float)
    obs["error_integral"] = np.zeros((*np.shape(state)[:-1], ERROR_INTEGRAL_LIMIT.size))
    obs["command_history"] = np.tile(obs["controls"], COMMAND_HISTORY_STEPS)
    if reference is not None:
        obs["reference_position"], obs["reference_velocity"] = (np.array(r, dtype=float) for r in reference)
    return obs


def next_error_integral(integral: np.ndarray, observation: dict, dt_s: float) -> np.ndarray:
    """`error_integral` one control step on: integral (..., 4) plus dt_s [s] times the error the agent
    observes (its position error, NED [m], and heading psi [rad], through the sensors), clipped to
    +-ERROR_INTEGRAL_LIMIT. At a reset the integral is zero."""
    error = np.concatenate([observation["position_error"], observation["euler"][..., 2:]], axis=-1)
    return np.clip(integral + dt_s * error, -ERROR_INTEGRAL_LIMIT, ERROR_INTEGRAL_LIMIT)


def next_command_history(history: np.ndarray, last_command: np.ndarray) -> np.ndarray:
    """`command_history` (..., 4 COMMAND_HISTORY_STEPS) one control step on: the command that was `controls`
    until now (..., 4) [rad] in front, the oldest dropped."""
    return np.concatenate([last_command, history[..., : -np.shape(last_command)[-1]]], axis=-1)


def reward_terms(
    kind: str,
    state: np.ndarray,
    setpoint_ned: np.ndarray,
    controls_rad: np.ndarray,
    previous_controls_rad: np.ndarray,
) -> dict[str, np.ndarray]:
    """Each term of the step's reward, name -> (...,): summed ("thesis", "shaped") or multiplied ("tolerance")."""
    error = _norm(position_error_ned(state, setpoint_ned))
    heading = np.abs(state[..., PSI])
    rate = np.sum(np.abs(controls_rad - previous_controls_rad), axis=-1)
    if kind == "tolerance":  # factors in [0, 1]
        (pos_bound, pos_margin), (psi_bound, psi_margin) = TOLERANCE_POSITION_M, TOLERANCE_HEADING_RAD
        rate_bound, rate_margin, rate_at_margin = TOLERANCE_CONTROL_RATE_RAD
        return {
            "position": rewards.tolerance(error, bounds=(0, pos_bound), margin=pos_margin, sigmoid="long_tail"),
            "heading": rewards.tolerance(heading, bounds=(0, psi_bound), margin=psi_margin, sigmoid="long_tail"),
            "smoothness": (1 + rewards.tolerance(rate, bounds=(0, rate_bound), margin=rate_margin, value_at_margin=rate_at_margin)) / 2,
        }  # fmt: skip
    values = {
        "position": lambda: error,
        "heading": lambda: heading,
        "control": lambda: _norm(controls_rad),
        "control_rate": lambda: rate,
        "speed": lambda: _norm(state[..., VELOCITY_B]),
        "rates": lambda: _norm(state[..., RATES_B]),
    }
    terms = {"flying": np.full(np.shape(heading), FLYING_REWARD)}
    terms.update({k: -w * values[k]() for k, w in PENALTY_WEIGHTS[kind].items()})
    return terms


def total_reward(kind: str, terms: dict[str, np.ndarray]) -> np.ndarray:
    """The step's reward (...,) from its terms: their product for "tolerance", else their sum."""
    combine = operator.mul if kind == "tolerance" else operator.add
    return functools.reduce(combine, terms.values())


def _crash_limits() -> np.ndarray:
    limits = np.full(16, np.finfo(float).max)  # any finite value passes; inf and NaN do not
    limits[VELOCITIES_B] = CRASH_SPEED
    limits[TILT] = CRASH_TILT_RAD
    limits[POSITION_NED] = CRASH_POSITION_M
    return limits


_CRASH_LIMITS = _crash_limits()
"""Per state component, the largest |value| that is not a crash (the position one applies to the error)."""


def crashed(state: np.ndarray, setpoint_ned: np.ndarray, warning: np.ndarray | bool) -> np.ndarray:
    """(...,) the crash rules: a non-finite state, a simulator warning, a position error component beyond
    CRASH_POSITION_M, |phi| or |theta| beyond CRASH_TILT_RAD, or a velocity or rate beyond CRASH_SPEED."""
    deviation = np.array(state, dtype=float)
    deviation[..., POSITION_NED] -= setpoint_ned
    with np.errstate(invalid="ignore"):
        inside = np.abs(deviation) <= _CRASH_LIMITS  # False for NaN
    return ~inside.all(axis=-1) | np.asarray(warning, dtype=bool)


def validated_action(action, action_mode: str, batch_shape: tuple[int, ...] = ()) -> np.ndarray:
    """The action as float64 of shape (*batch_shape, ACTION_SIZES[action_mode]), clipped to [-1, 1].

    Raises:
        ValueError: on a wrong shape or a non-finite value, naming the action.
    """
    shape = (*batch_shape, ACTION_SIZES[action_mode])
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"action must be numbers of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} for action_mode {action_mode!r}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        if batch_shape:
            bad = np.flatnonzero(~np.all(np.isfinite(a.reshape(-1, shape[-1])), axis=1))
            raise ValueError(
                f"action contains a non-finite value (envs {bad.tolist()}): {a.reshape(-1, shape[-1])[bad]}"
            )
        raise ValueError(f"action contains a non-finite value: {a}")
    return np.clip(a, -1.0, 1.0)


def direct_controls(action: np.ndarray, u_trim: np.ndarray) -> np.ndarray:
    """Action mode "direct": U = U_trim + ACTION_SPAN_RAD * action (..., 4) [rad]."""
    return u_trim + ACTION_SPAN_RAD * action


_GAIN_COLUMNS = [np.array([STATE_INDEX[s] for s in states]) for _, states in GAIN_LAYOUT]
_GAIN_SCALES = [np.array([GAIN_STATE_SCALE[s] for s in states]) for _, states in GAIN_LAYOUT]


def observed_state(observation: dict) -> np.ndarray:
    """The 16-state (docs/MODEL.md order) relative to the set-point, from a `helicopter` observation
    (one, or a batch along leading axes)."""
    return np.concatenate(
        [
            observation["velocity_body"],
            observation["angular_velocity"],
            observation["euler"],
            observation["position_error"],
            observation["flapping"],
        ],
        axis=-1,
    )


def gains_controls(
    action: np.ndarray, observed: np.ndarray, x_trim: np.ndarray, u_trim: np.ndarray
) -> np.ndarray:
    """Action mode "gains": the 12 feedback gains (..., 12) applied to the observed state's deviations from
    trim (roll trim is -2.8 deg; its position part is the error to the set-point);
    U = U_trim + span * tanh(feedback) (..., 4) [rad]."""
    deviation = observed - x_trim
    feedback = np.empty((*np.shape(action)[:-1], len(GAIN_LAYOUT)))
    offset = 0
    for channel, (columns, scale) in enumerate(zip(_GAIN_COLUMNS, _GAIN_SCALES, strict=True)):
        gains = GAIN_MAX * action[..., offset : offset + len(columns)]
        feedback[..., channel] = np.sum(gains * (deviation[..., columns] / scale), axis=-1)
        offset += len(columns)
    return u_trim + ACTION_SPAN_RAD * np.tanh(feedback)


def track_reference(time_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """`track`'s reference position (..., 3) [m] and velocity (..., 3) [m/s] in NED at time_s (...,) [s]."""
    t = np.asarray(time_s, dtype=float)
    w = 2 * math.pi / TRACK_PERIOD_S
    a, h = TRACK_HALF_LENGTH_M, TRACK_HEAVE_M
    pos = np.stack([a * np.sin(w * t), 0.5 * a * np.sin(2 * w * t), -h * np.sin(w * t)], axis=-1)
    vel = w * np.stack([a * np.cos(w * t), a * np.cos(2 * w * t), -h * np.cos(w * t)], axis=-1)
    return pos, vel


MAX_DURATION_S = 3600.0
"""Longest episode one may ask for [s] (one simulated hour, 120,000 control steps per start)."""


def checked_time_limit(time_limit_s: float, name: str = "time_limit", unlimited: bool = False) -> float:
    """An episode length [s] in (0, MAX_DURATION_S] (or infinite, dm_control's episode without a limit, if
    `unlimited`): a NaN would never end an episode, a negative one end it before its first step.

    Raises:
        ValueError: anything else, naming `name`.
    """
    try:
        value = float(time_limit_s)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {time_limit_s!r}") from None
    if not (0.0 < value <= MAX_DURATION_S or (unlimited and value == math.inf)):  # False for NaN
        where = f"(0, {MAX_DURATION_S:g}]" + (" or inf (no limit)" if unlimited else "")
        raise ValueError(
            f"{name} must be a {'' if unlimited else 'finite '}number in {where}, got {time_limit_s!r}"
        )
    return value


def checked_start(start, name: str = "start", shapes: tuple[tuple[int, ...], ...] = ((3,),)) -> np.ndarray:
    """A fixed NED start offset [m] (an array of one of `shapes`, (3,) by default), each component within
    +-CRASH_POSITION_M: a start beyond it is a crash before the first step.

    Raises:
        ValueError: another shape, a non-number, or a component that is not finite or beyond the crash bound.
    """
    try:
        s = np.asarray(start, dtype=float)
    except (TypeError, ValueError):
        s = np.zeros(0)
    if s.shape not in shapes:
        raise ValueError(f"{name} must be a NED offset (x, y, z) in m of shape {' or '.join(map(str, shapes))}, "
                         f"got shape {s.shape}")  # fmt: skip
    if not np.all(np.abs(s) <= CRASH_POSITION_M):  # False for NaN
        raise ValueError(
            f"{name} must be finite and within +-{CRASH_POSITION_M:g} m of the set-point in each NED component "
            f"(beyond is a crash at once), got {np.array2string(s, threshold=6)}"
        )
    return s


def step_limit(time_limit_s: float, control_timestep_s: float) -> float:
    """Control steps after which an episode is truncated, counted as dm_control's Environment counts them."""
    return float(time_limit_s) / float(control_timestep_s)


def random_ball(random: np.random.RandomState, radius: float) -> np.ndarray:
    """A vector drawn uniformly from the 3-D ball of the given radius."""
    v = random.standard_normal(3)
    return radius * random.uniform() ** (1 / 3) * v / np.linalg.norm(v)


def checked_seed(value) -> int:
    """A seed as an int: an integer (Python's or numpy's) in 0 .. 2**32 - 1, as np.random.RandomState takes
    it; a float such as 0.5 is refused, not truncated.

    Raises:
        ValueError: anything else.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**32:
        raise ValueError(f"a seed must be an integer in 0..2**32-1, got {value!r}")
    return int(value)
