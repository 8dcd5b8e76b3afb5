"""Excitation for identification: 3-2-1-1 multisteps added on top of a stabilising controller.

A 3-2-1-1 is four pulses of 3, 2, 1 and 1 units of `pulse_s`, alternating in sign (+, -, +, -): its energy
spreads over about 0.1/pulse_s to 1/pulse_s Hz, the band where a small helicopter's rotor-body modes are
(Tischler and Remple, *Aircraft and Rotorcraft System Identification*, 2nd ed., AIAA 2012, ch. 5). The axes
take their turn one after another (collective, lateral, longitudinal, pedal), `gap_s` apart, starting at
`start_s`, so that each axis's response is seen on its own; the stabilising controller under it keeps the
helicopter near the set-point, and the log records the controls as applied (the sum), which is what a fit
needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.controllers import Controller, OpenedController
from heli_mj import rules

MULTISTEP_UNITS = (3, 2, 1, 1)
MULTISTEP_SIGNS = (1.0, -1.0, 1.0, -1.0)
AMPLITUDE_RAD = np.array([0.02, 0.02, 0.02, 0.04])
"""The default multistep amplitude per axis (collective, lateral, longitudinal, pedal) [rad]: about a tenth
of each action span (heli_mj.rules.ACTION_SPAN_RAD), well inside the linear range."""
PULSE_S = 0.15
"""One unit of the multistep [s]: a 3-2-1-1 of 1.05 s in all."""
START_S = 1.0
"""When the first axis's multistep starts [s]: after the controller has taken the start offset out."""
GAP_S = 1.0
"""Quiet time after each axis's multistep [s], for its response to die out before the next axis."""


def multistep_rad(time_s: np.ndarray, amplitude_rad: np.ndarray, control_step_s: float) -> np.ndarray:
    """The excitation (..., 4) [rad] at control times time_s (...,) [s]: each axis's 3-2-1-1 in turn."""
    t = np.asarray(time_s, dtype=float)
    pulse = max(round(PULSE_S / control_step_s), 1) * control_step_s
    bounds = np.cumsum((0, *MULTISTEP_UNITS)) * pulse
    per_axis = bounds[-1] + GAP_S
    out = np.zeros((*t.shape, 4))
    for axis in range(4):
        local = t - START_S - axis * per_axis + 1e-9
        for k, sign in enumerate(MULTISTEP_SIGNS):
            on = (local >= bounds[k]) & (local < bounds[k + 1])
            out[..., axis] += np.where(on, sign * amplitude_rad[axis], 0.0)
    return out


def excitation_duration_s(control_step_s: float = rules.CONTROL_TIMESTEP_S) -> float:
    """How long the four multisteps take from t = 0 [s] (an episode at least this long sees them all)."""
    pulse = max(round(PULSE_S / control_step_s), 1) * control_step_s
    return START_S + 4 * (sum(MULTISTEP_UNITS) * pulse + GAP_S)


@dataclass
class ExcitedController:
    """A controller with the multisteps added to its action (direct action mode: U = U_trim + span * action).
    It counts its own control steps from its first `act`, so it is built anew for each batch of episodes."""

    inner: Controller
    amplitude_rad: np.ndarray = field(default_factory=lambda: AMPLITUDE_RAD.copy())
    control_step_s: float = rules.CONTROL_TIMESTEP_S
    steps: int = 0

    @property
    def name(self) -> str:
        return f"{self.inner.name}+3211"

    def act(self, observation: dict) -> np.ndarray:
        action = np.asarray(self.inner.act(observation), dtype=float)
        extra = multistep_rad(self.steps * self.control_step_s, self.amplitude_rad, self.control_step_s)
        self.steps += 1
        return np.clip(action + extra / rules.ACTION_SPAN_RAD, -1.0, 1.0)


def excited(opened: OpenedController, amplitude_rad: np.ndarray | float | None = None) -> OpenedController:
    """The named controller with the multisteps on top (`heli eval --excite`), in the direct action mode.

    Raises:
        ValueError: a negative or non-finite amplitude, or a controller that flies the gains action mode.
    """
    amp = (
        AMPLITUDE_RAD.copy()
        if amplitude_rad is None
        else np.broadcast_to(np.asarray(amplitude_rad, float), (4,))
    )
    if not np.all(np.isfinite(amp)) or np.any(amp < 0) or np.any(amp > rules.ACTION_SPAN_RAD):
        raise ValueError(
            f"--excite amplitude must be in [0, the action span {rules.ACTION_SPAN_RAD.tolist()}] rad"
        )
    if opened.task_options.get("action_mode", "direct") != "direct":
        raise ValueError(f"--excite needs a controller in the direct action mode; {opened.name} flies gains")

    def build(env) -> ExcitedController:
        return ExcitedController(
            opened.build(env),
            amp.copy(),
            float(env.control_timestep()) if hasattr(env, "control_timestep") else rules.CONTROL_TIMESTEP_S,
        )

    return OpenedController(f"{opened.name}+3211", build, opened.task_options)
