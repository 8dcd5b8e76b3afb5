"""Controllers for the `helicopter` domain: one method, `act(observation) -> action`.

`open_controller("trim" | "lqr" | "sac:PATH" | "onnx:PATH")` reads a policy file once and builds the
controller for each environment (its task's action mode and spans decide how physical controls become
actions); `make_controller(spec, env)` is both in one call. `act` takes one observation dict or a batch of
them along leading axes (the batched environment's), so the 27 starts of an evaluation can fly as one
batch; `heli_mj.flight.fly(env, controller.act)` flies one dm_control environment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg
import scipy.signal

import aero
from aero.state import EULER, POSITION_NED, STATE_SIZE, VELOCITY_B
from agents.errors import CheckpointError, ControllerError
from heli_mj import rules
from heli_mj.tasks import TaskDefinition, hover_trim

# LQR weights (docs/DESIGN.md: the tested design): state u v w, p q r, phi theta psi, x y z, a b c d.
LQR_STATE_WEIGHTS = np.array([1, 1, 1, 1, 1, 1, 1, 1, 5, 20, 20, 20, 0.1, 0.1, 0.1, 0.1], dtype=float)
LQR_INPUT_WEIGHT = 50.0  # R = 50 I, per rad^2
# For tasks with a moving reference (`track`) the position weights are 100, not 20: the stiffer position
# loop halves the lag behind the figure-eight (0.117 m -> 0.056 m median) and still hovers 27/27.
LQR_TRACK_POSITION_WEIGHT = 100.0


class Controller(Protocol):
    """A controller, one method: `act(observation) -> action` for the environment it was made for (one
    observation dict, or a batch along leading axes)."""

    name: str

    def act(self, observation: dict) -> np.ndarray: ...


@dataclass
class TrimController:
    """Holds the hover trim controls: action zero in either action mode (the floor to beat)."""

    action_size: int
    name: str = "trim"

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

    def __post_init__(self) -> None:
        self.x_trim, self.u_trim = hover_trim()  # nominal: the LQR is not told of another airframe
        a, b = aero.linearize(self.x_trim, self.u_trim)
        ad, bd, *_ = scipy.signal.cont2discrete(
            (a, b, np.eye(STATE_SIZE), np.zeros((STATE_SIZE, 4))), self.control_step_s
        )
        q = np.diag(self.state_weights) * self.control_step_s
        r = self.input_weight * np.eye(4) * self.control_step_s
        p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
        self.gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        self.closed_loop_spectral_radius = float(max(abs(np.linalg.eigvals(ad - bd @ self.gain))))

    def act(self, observation: dict) -> np.ndarray:
        x = rules.observed_state(observation)
        if "reference_velocity" in observation:
            rot = aero.rotation_body_to_ned(x[..., EULER])
            x[..., VELOCITY_B] -= (np.asarray(observation["reference_velocity"])[..., None, :] @ rot)[
                ..., 0, :
            ]
        du = -((x - self.x_trim) @ self.gain.T)
        return np.clip(du / self.action_span_rad, -1.0, 1.0)


def sac_policy_file(spec: str):
    """The policy file a "sac:PATH" spec names: PATH, or a shipped policy by name (agents.policies)."""
    from agents.policies import policy_file

    return policy_file(spec.removeprefix("sac:"))


CONTROLLERS = ("trim", "lqr", "sac:PATH", "onnx:PATH")
"""The controllers a command line names: action zero, the LQR, a `heli train` policy file (or a shipped
policy's name, `sac:hover_sac`: agents/policies), an ONNX export."""


@dataclass(frozen=True)
class OpenedController:
    """A controller named on the command line, its policy file read once: `build(env)` gives it for an
    environment (checking that it fits the task), `task_options` are what it needs of the task (a policy
    flies in the action mode it learnt)."""

    name: str
    build: Callable[[object], Controller]
    task_options: dict


def open_controller(spec: str) -> OpenedController:
    """The controller "trim", "lqr", "sac:PATH" (or a shipped policy's name) or "onnx:PATH" (`heli export`).

    Raises:
        ControllerError: for an unknown name.
        CheckpointError: for a missing or unreadable SAC checkpoint or ONNX policy.
    """
    if spec == "trim":
        return OpenedController(spec, lambda env: TrimController(env.definition.action_size), {})
    if spec == "lqr":
        return OpenedController(spec, lambda env: _lqr(env.definition), {})
    if spec.startswith("sac:"):
        from agents.policy import load_policy

        policy = load_policy(sac_policy_file(spec))
    elif spec.startswith("onnx:"):
        from agents.onnx_policy import load_onnx_policy

        policy = load_onnx_policy(spec[5:])
    else:
        raise ControllerError(
            f"unknown controller {spec!r}; choose {', '.join(CONTROLLERS[:-1])} or {CONTROLLERS[-1]}"
        )
    mode = policy.action_mode if policy.action_mode in rules.ACTION_MODES else None
    return OpenedController(spec, lambda env: _fitted(policy, env), {"action_mode": mode} if mode else {})


def _lqr(definition: TaskDefinition) -> LQRController:
    if definition.action_mode != "direct":
        raise ControllerError("the lqr controller needs action_mode 'direct'")
    weights = LQR_STATE_WEIGHTS.copy()
    if definition.moving_setpoint:
        weights[POSITION_NED] = LQR_TRACK_POSITION_WEIGHT
    return LQRController(rules.ACTION_SPAN_RAD.copy(), state_weights=weights)


def _fitted(policy, env):
    """The policy, if it fits env's task (the one fit check: TaskDefinition.policy_misfit)."""
    misfit = env.definition.policy_misfit(policy.action_size, policy.keys, policy.observation_size)
    if misfit:
        path = policy.name.split(":", 1)[1]  # the name is "sac:PATH" or "onnx:PATH"
        raise CheckpointError(f"{path} ({policy.action_mode} actions) {misfit}")
    return policy


def make_controller(spec: str, env) -> Controller:
    """open_controller(spec).build(env): the controller for one environment.

    Raises:
        ControllerError: for an unknown name, or a controller that does not fit the environment's action mode.
        CheckpointError: for a missing or unreadable policy file, or one that does not fit the task.
    """
    return open_controller(spec).build(env)
