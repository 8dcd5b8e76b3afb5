"""Controllers for the `helicopter` domain: one call, a dm_env TimeStep in, an action out.

`make_controller("trim" | "lqr" | "sac:PATH", env)` builds one for a given environment (its task's action
mode and spans decide how physical controls become actions). Every controller also has
`act(observation)`, which takes one observation dict or a batch of them along leading axes (the batched
environment's), so the 27 starts of an evaluation can fly as one batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg
import scipy.signal

import aero
from aero.state import EULER, POSITION_NED, STATE_SIZE, VELOCITY_B
from agents.errors import ControllerError
from heli_mj import rules
from heli_mj.tasks import hover_trim, task_definition

# LQR weights (docs/DESIGN.md: the tested design): state u v w, p q r, phi theta psi, x y z, a b c d.
LQR_STATE_WEIGHTS = np.array([1, 1, 1, 1, 1, 1, 1, 1, 5, 20, 20, 20, 0.1, 0.1, 0.1, 0.1], dtype=float)
LQR_INPUT_WEIGHT = 50.0  # R = 50 I, per rad^2
# For tasks with a moving reference (`track`) the position weights are 100, not 20: the stiffer position
# loop halves the lag behind the figure-eight (0.117 m -> 0.056 m median) and still hovers 27/27.
LQR_TRACK_POSITION_WEIGHT = 100.0


class Controller(Protocol):
    """A controller: `controller(time_step) -> action` for the environment it was made for."""

    name: str

    def __call__(self, time_step) -> np.ndarray: ...

    def act(self, observation: dict) -> np.ndarray: ...


@dataclass
class TrimController:
    """Holds the hover trim controls: action zero in either action mode (the floor to beat)."""

    action_size: int
    name: str = "trim"

    def __call__(self, time_step) -> np.ndarray:
        return self.act(time_step.observation)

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

    def __call__(self, time_step) -> np.ndarray:
        return self.act(time_step.observation)

    def act(self, observation: dict) -> np.ndarray:
        x = rules.observed_state(observation)
        if "reference_velocity" in observation:
            rot = aero.rotation_body_to_ned(x[..., EULER])
            x[..., VELOCITY_B] -= (np.asarray(observation["reference_velocity"])[..., None, :] @ rot)[
                ..., 0, :
            ]
        du = -((x - self.x_trim) @ self.gain.T)
        return np.clip(du / self.action_span_rad, -1.0, 1.0)


def trained_action_mode(spec) -> str | None:
    """The action mode ("direct" or "gains") a `sac:PATH` or `onnx:PATH` policy was trained for, as its file
    says; None for other controllers, or a file that does not say (loading it then reports what is wrong)."""
    if not isinstance(spec, str):
        return None
    try:
        if spec.startswith("sac:"):
            from agents.policy import read_checkpoint

            mode = read_checkpoint(sac_policy_file(spec)).get("config", {}).get("action_mode")
        elif spec.startswith("onnx:"):
            from agents.onnx_policy import make_session

            mode = dict(make_session(spec[5:]).get_modelmeta().custom_metadata_map).get("heli_mj.action_mode")
        else:
            return None
    except Exception:  # unreadable: make_controller raises the one-line error
        return None
    return mode if mode in rules.ACTION_MODES else None


def sac_policy_file(spec: str):
    """The policy file a "sac:PATH" spec names: PATH, or a shipped policy by name (agents.policies)."""
    from agents.policies import policy_file

    return policy_file(spec.removeprefix("sac:"))


CONTROLLERS = ("trim", "lqr", "sac:PATH", "onnx:PATH")
"""The controllers a command line names: action zero, the LQR, a `heli train` policy file (or a shipped
policy's name, `sac:hover_sac`: agents/policies), an ONNX export."""


def make_controller(spec: str, env) -> Controller:
    """A controller from its command-line name: "trim", "lqr", "sac:PATH" or "onnx:PATH" (`heli export`).

    Raises:
        ControllerError: for an unknown name, or a controller that does not fit the environment's action mode.
        CheckpointError: for a missing or unreadable SAC checkpoint or ONNX policy.
    """
    definition = task_definition(env)
    if spec == "trim":
        return TrimController(definition.action_size)
    if spec == "lqr":
        if definition.action_mode != "direct":
            raise ControllerError("the lqr controller needs action_mode 'direct'")
        weights = LQR_STATE_WEIGHTS.copy()
        if definition.moving_setpoint:
            weights[POSITION_NED] = LQR_TRACK_POSITION_WEIGHT
        return LQRController(rules.ACTION_SPAN_RAD.copy(), state_weights=weights)
    if spec.startswith("sac:"):
        from agents.policy import load_policy

        return load_policy(sac_policy_file(spec), env)
    if spec.startswith("onnx:"):
        from agents.onnx_policy import load_onnx_policy

        return load_onnx_policy(spec[5:], env)
    raise ControllerError(
        f"unknown controller {spec!r}; choose {', '.join(CONTROLLERS[:-1])} or {CONTROLLERS[-1]}"
    )
