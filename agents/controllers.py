"""Controllers for the `helicopter` domain: one method, `act(observation) -> action`.

`open_controller("trim" | "lqr" | "sac:PATH" | "onnx:PATH")` reads a policy file once and builds the
controller for each environment (its task's action mode and spans decide how physical controls become
actions); `make_controller(spec, env)` is both in one call. `act` takes one observation dict or a batch of
them along leading axes (the batched environment's), so the 27 starts of an evaluation can fly as one
batch; `heli_mj.flight.fly(env, controller.act)` flies one dm_control environment.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np
import scipy.linalg

import aero
from aero.airframe_file import read_default
from aero.state import EULER, POSITION_NED, STATE_SIZE, VELOCITY_B
from agents.custom import PYTHON_PREFIX, load_factory
from agents.errors import CheckpointError, ControllerError
from agents.names import controller_choices
from heli_mj import rules
from heli_mj.tasks import TaskDefinition, hover_trim

# LQR weights (docs/DESIGN.md: the tested design): state u v w, p q r, phi theta psi, x y z, a b c d.
LQR_STATE_WEIGHTS = np.array([1, 1, 1, 1, 1, 1, 1, 1, 5, 20, 20, 20, 0.1, 0.1, 0.1, 0.1], dtype=float)
LQR_INPUT_WEIGHT = 50.0  # R = 50 I, per rad^2
# For tasks with a moving reference (`track`) the position weights are 100, not 20: the stiffer position
# loop halves the lag behind the figure-eight (0.117 m -> 0.056 m median) and still hovers 27/27.
LQR_TRACK_POSITION_WEIGHT = 100.0
LQI_INTEGRATE_WITHIN_M = 0.3
"""LQI integrates only while the position error is within this [m] (conditional integration, its
anti-windup): under LQR a steady 4.5 m/s wind holds the helicopter 0.11 m off; the 27 starts are up to 1.7 m off."""
LQI_INTEGRAL_WEIGHTS = np.array([10.0, 10.0, 10.0, 2.0])
"""LQI's weights on the integral of the position error (x, y, z, per (m s)^2) and of the heading (per
(rad s)^2). Chosen on seed 0 of hover, track and the benchmark with each factor alone (docs/history.md,
"LQI"): stronger integrals remove a gust's offset sooner but follow the sensors' noise (the typical
sensors alone: 150/540 at 40, 296 at 10, 350 at 5); weaker ones lose track (22/27 at 5)."""


class Controller(Protocol):
    """A controller, one method: `act(observation) -> action` for the environment it was made for (one
    observation dict, or a batch along leading axes where it declares `batched = True`: agents.custom)."""

    name: str

    def act(self, observation: dict) -> np.ndarray: ...


@dataclass
class TrimController:
    """Holds the hover trim controls: action zero in either action mode (the floor to beat)."""

    action_size: int
    name: str = "trim"
    batched: ClassVar[bool] = True  # act takes a batch along leading axes (agents.custom.takes_batches)

    def act(self, observation: dict) -> np.ndarray:
        return np.zeros((*np.shape(observation["controls"])[:-1], self.action_size))


@dataclass
class LQRController:
    """Discrete-time LQR about hover, designed on the 16-state linearisation with a 0.03 s zero-order hold.

    u = u_trim - K (x - x_trim), saturated by the environment at the action limits (direct action mode).
    For `track` the body-frame reference velocity is subtracted from the velocity, so the feedback acts
    on the tracking error.
    """

    action_span_rad: np.ndarray
    control_step_s: float = rules.CONTROL_TIMESTEP_S  # [s]
    state_weights: np.ndarray = field(default_factory=lambda: LQR_STATE_WEIGHTS.copy())
    input_weight: float = LQR_INPUT_WEIGHT
    name: str = "lqr"
    params: aero.HeliParams | None = None  # the base airframe designed for (None: the default airframe)
    batched: ClassVar[bool] = True

    def __post_init__(self) -> None:
        # The base airframe's trim and model: an airframe drawn per episode is not told to the LQR.
        params = self.params if self.params is not None else aero.HeliParams()
        self.x_trim, self.u_trim = hover_trim(params)
        ad, bd = discrete_model(params, self.control_step_s)
        self.gain, self.closed_loop_spectral_radius = self._design(ad, bd)

    def _design(self, ad: np.ndarray, bd: np.ndarray) -> tuple[np.ndarray, float]:
        """The discrete LQR gain of (ad, bd) and the closed loop's spectral radius."""
        return discrete_lqr(ad, bd, np.diag(self.state_weights), self.input_weight, self.control_step_s)

    def tracking_state(self, observation: dict) -> np.ndarray:
        """The observed state (..., 16) relative to the set-point, the reference velocity taken out where it
        moves (so that the feedback acts on the tracking error)."""
        x = rules.observed_state(observation)
        if "reference_velocity" in observation:
            rot = aero.rotation_body_to_ned(x[..., EULER])
            x[..., VELOCITY_B] -= (np.asarray(observation["reference_velocity"])[..., None, :] @ rot)[
                ..., 0, :
            ]
        return x

    def error_state(self, observation: dict) -> np.ndarray:
        """The tracking state's deviation from the nominal hover trim (..., 16)."""
        return self.tracking_state(observation) - self.x_trim

    def act(self, observation: dict) -> np.ndarray:
        du = -(self.error_state(observation) @ self.gain.T)
        return np.clip(du / self.action_span_rad, -1.0, 1.0)


@dataclass
class LQIController(LQRController):
    """The LQR with integral action: its state augmented with the integral of the position error and of the
    heading, so that a steady disturbance (wind, another airframe's trim) leaves no steady offset.

    Anti-windup by conditional integration: the controller keeps its own integral and adds dt e only while
    the position error is within `integrate_within_m` (the approach from a start winds nothing up), clipped
    to +-rules.ERROR_INTEGRAL_LIMIT. It starts again from zero where the observation's `error_integral` is
    zero, which the task makes it at each reset only. The design model is the integral of the observed
    error, z_k = z_(k-1) + dt e_k: z_(k+1) = z_k + dt C (Ad x_k + Bd u_k), C picking x, y, z and psi;
    u = u_trim - K [x - x_trim; z].
    """

    integral_weights: np.ndarray = field(default_factory=lambda: LQI_INTEGRAL_WEIGHTS.copy())
    integrate_within_m: float = LQI_INTEGRATE_WITHIN_M
    name: str = "lqi"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.integral: np.ndarray | None = None  # (..., 4) [m s, rad s], the batch's leading shape

    def _design(self, ad: np.ndarray, bd: np.ndarray) -> tuple[np.ndarray, float]:
        pick = np.zeros((4, STATE_SIZE))
        pick[np.arange(4), [*range(STATE_SIZE)[POSITION_NED], EULER.stop - 1]] = 1.0
        dt = self.control_step_s
        a = np.block([[ad, np.zeros((STATE_SIZE, 4))], [dt * pick @ ad, np.eye(4)]])
        b = np.vstack([bd, dt * pick @ bd])
        q = np.diag(np.concatenate([self.state_weights, self.integral_weights]))
        return discrete_lqr(a, b, q, self.input_weight, dt)

    def act(self, observation: dict) -> np.ndarray:
        position_error = np.asarray(observation["position_error"], dtype=float)
        error = np.concatenate([position_error, np.asarray(observation["euler"])[..., 2:]], axis=-1)
        reset = np.all(np.asarray(observation["error_integral"]) == 0.0, axis=-1)
        if self.integral is None or self.integral.shape != error.shape:
            self.integral = np.zeros(error.shape)
        near = np.linalg.norm(position_error, axis=-1) < self.integrate_within_m
        stepped = self.integral + self.control_step_s * error * near[..., None]
        limit = rules.ERROR_INTEGRAL_LIMIT
        self.integral = np.where(reset[..., None], 0.0, np.clip(stepped, -limit, limit))
        z = np.concatenate([self.error_state(observation), self.integral], axis=-1)
        return np.clip(-(z @ self.gain.T) / self.action_span_rad, -1.0, 1.0)


@dataclass
class OracleLQRController(LQRController):
    """The LQR designed on each episode's true airframe about its hover trim in the episode's steady wind,
    both told by the environment (`env.truth()`), not measured: the ceiling of a model-based controller
    with perfect knowledge of the model. It still flies through the task's sensors and actuators.

    u = u_trim(airframe, wind) - K(airframe, wind) (x - x_trim(airframe, wind)); the action is u's departure
    from the task's own trim (`command_trim`), which the direct action mode adds back.
    """

    truth: Callable[[], tuple[list, np.ndarray]] | None = None
    command_trim: np.ndarray | None = None
    name: str = "lqr_oracle"

    def act(self, observation: dict) -> np.ndarray:
        x = self.tracking_state(observation)
        airframes, steady_ned = self.truth()
        one = x.ndim == 1
        weights = tuple(self.state_weights)
        designs = [
            _oracle_design(params, tuple(wind.tolist()), weights, self.input_weight, self.control_step_s)
            for params, wind in zip(airframes, np.asarray(steady_ned, dtype=float), strict=True)
        ]
        x_trim, u_trim, gain = (np.stack(parts) for parts in zip(*designs, strict=True))
        u = u_trim - np.einsum("nij,nj->ni", gain, np.atleast_2d(x) - x_trim)
        action = np.clip((u - self.command_trim) / self.action_span_rad, -1.0, 1.0)
        return action[0] if one else action


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The discrete (ad, bd) of x' = a x + b u with u held over each dt_s [s] (scipy.signal.cont2discrete's
    zero-order hold). scipy.signal is imported here, not with the module: it costs about 0.7 s of start-up
    that a process training SAC never needs."""
    import scipy.signal

    ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(len(a)), np.zeros((len(a), b.shape[1]))), dt_s)
    return ad, bd


@functools.lru_cache(maxsize=16)
def _discrete_model(params: aero.HeliParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    x_trim, u_trim = hover_trim(params)
    a, b = aero.linearize(x_trim, u_trim, params)
    ad, bd = zero_order_hold(a, b, dt_s)
    ad.flags.writeable = bd.flags.writeable = False
    return ad, bd


def discrete_model(params: aero.HeliParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(ad, bd): the airframe's hover linearisation with a zero-order hold of dt_s [s], computed once per
    airframe (cached by its parameters' values; read-only arrays)."""
    return _discrete_model(params, float(dt_s))


@functools.lru_cache(maxsize=4096)
def _oracle_design(params, wind_ned: tuple, state_weights: tuple, input_weight: float, dt_s: float):
    """(x_trim, u_trim, K) of one airframe in one steady wind (cached: an episode asks each step)."""
    wind = np.array(wind_ned)
    x_trim, u_trim = aero.hover_trim(params, wind_ned=wind)
    a, b = aero.linearize(x_trim, u_trim, params, wind_ned=wind)
    ad, bd = zero_order_hold(a, b, dt_s)
    gain, _ = discrete_lqr(ad, bd, np.diag(state_weights), input_weight, dt_s)
    return x_trim, u_trim, gain


def discrete_lqr(
    ad: np.ndarray, bd: np.ndarray, q: np.ndarray, input_weight: float, dt_s: float
) -> tuple[np.ndarray, float]:
    """The gain K of u = -K x minimising the sum of (x'Q x + input_weight |u|^2) dt_s for x+ = ad x + bd u,
    and the spectral radius of ad - bd K."""
    q = q * dt_s
    r = input_weight * np.eye(bd.shape[1]) * dt_s
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
    return gain, float(max(abs(np.linalg.eigvals(ad - bd @ gain))))


def sac_policy_file(spec: str):
    """The policy file a "sac:PATH" spec names: PATH, or a shipped policy by name (agents.policies)."""
    from agents.policies import policy_file

    return policy_file(spec.removeprefix("sac:"))


def load_policy_file(kind: str, path) -> Callable:
    """A policy file of this kind ("sac": a TorchRL SAC policy, "onnx": `heli export`'s) opened as a callable.
    The SAC loader lives in agents.sac (torch) and is imported here, on first use only, so that flying the
    torch-free controllers never loads torch (tests/test_layout.py)."""
    if kind == "sac":
        from agents.sac.policy import load_policy

        return load_policy(path)
    from agents.onnx_policy import load_onnx_policy

    return load_onnx_policy(path)


@dataclass(frozen=True)
class OpenedController:
    """A controller named on the command line, its policy file read once: `build(env)` gives it for an
    environment (checking that it fits the task), `task_options` are what it needs of the task (a policy
    flies in the action mode it learnt)."""

    name: str
    build: Callable[[object], Controller]
    task_options: dict


def open_controller(spec: str, any_airframe: bool = False) -> OpenedController:
    """The controller "trim", "lqr", "sac:PATH" (or a shipped policy's name), "onnx:PATH" (`heli export`) or
    "python:MODULE:FACTORY" (a controller of one's own, agents.custom).

    A policy file flies only the base airframe it was trained for (its config's `airframe` record; a file
    without one was trained on the default airframe), unless `any_airframe`.

    Raises:
        ControllerError: for an unknown name.
        CheckpointError: for a missing or unreadable SAC checkpoint or ONNX policy.
    """
    if spec == "trim":
        return OpenedController(spec, lambda env: TrimController(env.definition.action_size), {})
    if spec in ("lqr", "lqi"):
        kind = LQIController if spec == "lqi" else LQRController
        return OpenedController(spec, lambda env: _lqr(env.definition, kind), {})
    if spec == "lqr_oracle":
        return OpenedController(spec, _oracle, {})
    if spec.startswith(PYTHON_PREFIX):  # a factory of one's own: python:MODULE:FACTORY (agents.custom)
        return OpenedController(spec, load_factory(spec), {})
    if spec.startswith("sac:"):
        policy = load_policy_file("sac", sac_policy_file(spec))
    elif spec.startswith("onnx:"):
        policy = load_policy_file("onnx", spec.removeprefix("onnx:"))
    else:
        raise ControllerError(f"unknown controller {spec!r}; choose {controller_choices()}")
    mode = policy.action_mode if policy.action_mode in rules.ACTION_MODES else None
    return OpenedController(
        spec, lambda env: _fitted(policy, env, any_airframe), {"action_mode": mode} if mode else {}
    )


def _lqr(definition: TaskDefinition, kind: type[LQRController] = LQRController, **extra) -> LQRController:
    """An LQR of this kind (LQR, LQI, the oracle) for a task: stiffer position weights where the set-point
    moves; `extra` are the kind's own fields."""
    if definition.action_mode != "direct":
        raise ControllerError(f"the {kind.name} controller needs action_mode 'direct'")
    weights = LQR_STATE_WEIGHTS.copy()
    if definition.moving_setpoint:
        weights[POSITION_NED] = LQR_TRACK_POSITION_WEIGHT
    return kind(rules.ACTION_SPAN_RAD.copy(), state_weights=weights, params=definition.params, **extra)


def _oracle(env) -> OracleLQRController:
    """The oracle, told by env (its `truth()`), flying the task's trim as action zero."""
    return _lqr(env.definition, OracleLQRController, truth=env.truth, command_trim=env.definition.u_trim)


def _fitted(policy, env, any_airframe: bool = False):
    """The policy, if it fits env's task (the one fit check: TaskDefinition.policy_misfit) and its base
    airframe is the one the policy was trained for (unless any_airframe)."""
    path = policy.name.split(":", 1)[1]  # the name is "sac:PATH" or "onnx:PATH"
    misfit = env.definition.policy_misfit(policy.action_size, policy.keys, policy.observation_size)
    if misfit:
        raise CheckpointError(f"{path} ({policy.action_mode} actions) {misfit}")
    trained = getattr(policy, "airframe", None) or read_default().record()
    flown = env.definition.airframe
    if trained.get("digest") != flown.digest and not any_airframe:
        raise CheckpointError(
            f"{path} was trained for airframe {trained.get('name')} ({trained.get('digest')}), not "
            f"{flown.label}; give --any-airframe to fly it there anyway"
        )
    return policy


def make_controller(spec: str, env) -> Controller:
    """open_controller(spec).build(env): the controller for one environment.

    Raises:
        ControllerError: for an unknown name, or a controller that does not fit the environment's action mode.
        CheckpointError: for a missing or unreadable policy file, or one that does not fit the task.
    """
    return open_controller(spec).build(env)
