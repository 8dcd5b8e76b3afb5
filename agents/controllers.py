"""Controllers for the `helicopter` domain: one call, a dm_env TimeStep in, an action out.

`make_controller("trim" | "lqr" | "sac:PATH", env)` builds one for a given environment (its task's action
mode and spans decide how physical controls become actions).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg
import scipy.signal

import aero

# LQR weights (DESIGN.md's tested design): state u v w, p q r, phi theta psi, x y z, a b c d.
LQR_STATE_WEIGHTS = np.array([1, 1, 1, 1, 1, 1, 1, 1, 5, 20, 20, 20, 0.1, 0.1, 0.1, 0.1], dtype=float)
LQR_INPUT_WEIGHT = 50.0  # R = 50 I, per rad^2
# For tasks with a moving reference (`track`) the position weights are 100, not 20: the stiffer position
# loop halves the lag behind the figure-eight (0.117 m -> 0.056 m median) and still hovers 27/27.
LQR_TRACK_POSITION_WEIGHT = 100.0


class Controller(Protocol):
    """A controller: `controller(time_step) -> action` for the environment it was made for."""

    name: str

    def __call__(self, time_step) -> np.ndarray: ...


def observation_state(observation: dict) -> np.ndarray:
    """The 16-state (MODEL.md order) relative to the set-point, from a `helicopter` observation."""
    return np.concatenate(
        [
            observation["velocity_body"],
            observation["angular_velocity"],
            observation["euler"],
            observation["position_error"],
            observation["flapping"],
        ]
    )


@dataclass
class TrimController:
    """Holds the hover trim controls: action zero in either action mode (the floor to beat)."""

    action_size: int
    name: str = "trim"

    def __call__(self, time_step) -> np.ndarray:
        del time_step
        return np.zeros(self.action_size)


@dataclass
class LQRController:
    """Discrete-time LQR about hover, designed on the 16-state linearisation with a 0.03 s zero-order hold.

    u = u_trim - K (x - x_trim), saturated by the environment at the action limits (direct action mode).
    For `track` the body-frame reference velocity is subtracted from the velocity, so the feedback acts
    on the tracking error.
    """

    action_span_rad: np.ndarray
    control_step_s: float = 0.03
    state_weights: np.ndarray = field(default_factory=lambda: LQR_STATE_WEIGHTS.copy())
    input_weight: float = LQR_INPUT_WEIGHT
    name: str = "lqr"

    def __post_init__(self) -> None:
        self.x_trim, self.u_trim = aero.hover_trim()
        a, b = aero.linearize(self.x_trim, self.u_trim)
        ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(16), np.zeros((16, 4))), self.control_step_s)
        q = np.diag(self.state_weights) * self.control_step_s
        r = self.input_weight * np.eye(4) * self.control_step_s
        p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
        self.gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        self.closed_loop_spectral_radius = float(max(abs(np.linalg.eigvals(ad - bd @ self.gain))))

    def __call__(self, time_step) -> np.ndarray:
        obs = time_step.observation
        x = observation_state(obs)
        if "reference_velocity" in obs:
            rot = aero.rotation_body_to_ned(x[6:9])
            x[0:3] -= rot.T @ obs["reference_velocity"]
        du = -self.gain @ (x - self.x_trim)
        return np.clip(du / self.action_span_rad, -1.0, 1.0)


def make_controller(spec: str, env) -> Controller:
    """A controller from its command-line name: "trim", "lqr" or "sac:PATH".

    Raises:
        ValueError: for an unknown name, or a controller that does not fit the environment's action mode.
        agents.policy.CheckpointError: for a missing or unreadable SAC checkpoint.
    """
    task = env.task
    if spec == "trim":
        return TrimController(env.action_spec().shape[0])
    if spec == "lqr":
        if task.action_mode != "direct":
            raise ValueError("the lqr controller needs action_mode 'direct'")
        weights = LQR_STATE_WEIGHTS.copy()
        if "reference_velocity" in env.observation_spec():
            weights[9:12] = LQR_TRACK_POSITION_WEIGHT
        return LQRController(
            task.action_span_rad, control_step_s=float(env.control_timestep()), state_weights=weights
        )
    if spec.startswith("sac:"):
        from agents.policy import load_policy

        return load_policy(spec[4:], env)
    raise ValueError(f"unknown controller {spec!r}; choose trim, lqr or sac:PATH")
