"""What a task carries between control steps besides the physics, for one helicopter or a batch: the one
per-episode and per-step sequence both hosts run (the dm_control task, `heli_mj.helicopter`, and the batched
environment, `heli_mj.batched_env`).

A host owns its physics and its random streams; it hands TaskState what they give and applies what
TaskState returns, in this order:

- a reset: `begin(rows, start, phase, wind state)` with the episode's draws, then `observe_reset(...)` of
  the rows just reset;
- a step: `command(action, draw the wind noise)` gives the controls to apply (through the command delay) and the
  wind of the step; the host steps the physics; `observe(...)` makes the agent's observation of the
  snapshot (through the sensors, with the error integral and the command history).

Every array has the host's leading shape: () for one helicopter, (n,) for a batch; `rows` index the batch
(None: all).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from heli_mj import rules
from heli_mj.actuators import DelayLine
from heli_mj.tasks import TaskDefinition


class TaskState:
    """The episode's draws (start, reference phase, wind state), the command and sensor delay lines, the
    previous command (the reward's U_prev), the error integral, the command history and the observation the
    agent saw, for the leading shape `lead`."""

    def __init__(self, definition: TaskDefinition, lead: tuple[int, ...] = ()):
        d = self.definition = definition
        self.lead = tuple(lead)
        u_trim = d.u_trim
        self.start_ned = np.zeros((*lead, 3))  # [m]
        self.phase_s = np.zeros(lead)  # each episode's reference phase (`track`) [s]
        self.wind_state = np.zeros((*lead, d.wind.state_size))
        self.commands = np.broadcast_to(u_trim, (*lead, u_trim.size)).copy()  # of the last snapshot [rad]
        self.previous_commands = self.commands.copy()  # the command before them [rad]
        self.error_integral = np.zeros((*lead, rules.ERROR_INTEGRAL_LIMIT.size))
        history = np.tile(u_trim, rules.COMMAND_HISTORY_STEPS)
        self.command_history = np.broadcast_to(history, (*lead, history.size)).copy()
        self.command_delay = DelayLine(d.actuators.delay_steps, (*lead, u_trim.size))
        self.sensor_delay = DelayLine(d.sensors.delay_steps, (*lead, d.measured_size))
        self.senses = d.noisy_sensors or d.sensors.delay_steps > 0
        self.true_observation: dict | None = None  # what the sensors saw at the last snapshot
        self.observation: dict | None = None  # what the agent saw

    def steady_wind_ned(self) -> np.ndarray:
        """(..., 3) the steady part of each episode's wind [m/s] (Wind.steady_ned: a gusty wind's mean)."""
        return self.definition.wind.steady_ned(self.wind_state)

    def begin(self, rows, start_ned, phase_s, wind_state) -> np.ndarray:
        """A reset of `rows` (None: all) with their episodes' draws; returns their wind (NED) [m/s] for the
        host to set. The host then sets the state and the trim controls (immediately) and calls observe_reset."""
        at = ... if rows is None else rows
        self.start_ned[at] = start_ned
        self.phase_s[at] = phase_s
        self.wind_state[at] = wind_state
        self.command_delay.reset(self.definition.u_trim, rows)
        self.previous_commands[at] = self.definition.u_trim
        return self.definition.wind.wind_ned(self.wind_state[at])

    def command(self, action, wind_noise: Callable[[], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The controls (..., 4) [rad] to apply for a validated action (through the command delay) and this
        step's wind (..., 3) [m/s] after the noise wind_noise() draws (once the action is valid).

        Raises:
            ValueError: an action of the wrong shape or with a non-finite value (nothing has changed).
        """
        d = self.definition
        action = rules.validated_action(action, d.action_mode, self.lead)
        self.previous_commands = self.commands
        applied = self.command_delay.push(d.controls(action, self.observation))
        self.wind_state = d.wind.advance(self.wind_state, wind_noise(), rules.CONTROL_TIMESTEP_S)
        return applied, d.wind.wind_ned(self.wind_state)

    def observe(self, true: dict, commands: np.ndarray, sensor_noise) -> dict:
        """The agent's observation after a step: `true` (the task's observation of the physics) through the
        sensors (sensor_noise: standard normal draws, or None), with the error integral and the command
        history. Returns it (kept as self.observation)."""
        d = self.definition
        self.commands, self.true_observation = commands, true
        observation = self._sense(true, sensor_noise, reset=False)
        self.error_integral = d.integrate_error(self.error_integral, observation, False)
        self.command_history = d.shift_commands(self.command_history, self.previous_commands, False)
        return self._keep(observation)

    def observe_reset(self, true: dict, commands: np.ndarray, sensor_noise, rows=None) -> dict:
        """The first observation of the episodes just begun in `rows` (None: all), as observe makes it, their
        sensor delay filled with this measurement (sensor_noise: draws for those rows); the other rows keep
        their observation. Returns every row's (kept as self.observation)."""
        d = self.definition
        self.commands, self.true_observation = commands, true
        at = ... if rows is None else rows
        first = self._sense({k: v[at] for k, v in true.items()}, sensor_noise, reset=True, rows=rows)
        if rows is None or self.observation is None:
            observation = dict(first)
        else:
            observation = {k: v.copy() for k, v in self.observation.items()}
            for key, value in first.items():
                observation[key][at] = value
        self.error_integral[at] = d.integrate_error(self.error_integral[at], first, True)
        self.command_history[at] = d.shift_commands(
            self.command_history[at], self.previous_commands[at], True
        )
        return self._keep(observation)

    def _keep(self, observation: dict) -> dict:
        observation["error_integral"] = self.error_integral.copy()
        observation["command_history"] = self.command_history.copy()
        self.observation = observation
        return observation

    def _sense(self, true: dict, noise, reset: bool, rows=None) -> dict:
        """The true observation through the sensors (itself for perfect sensors); at a reset of `rows` (None:
        all) their delay is filled with this measurement."""
        if not self.senses:
            return true
        d = self.definition
        measured = d.measure(true, noise)
        if not reset:
            return d.with_measurement(true, self.sensor_delay.push(measured))
        self.sensor_delay.reset(measured, rows)
        return d.with_measurement(true, measured)
