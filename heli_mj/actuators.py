"""Actuators between a command and the blade pitch: servo lag, rate limit and transport delay.

`ideal` (the default): the commanded U is applied at once. `ServoActuators`: per channel a first-order lag
(time constant tau) with a rate limit, stepped every physics step by both hosts with `servo_step`, after a
transport delay of k control steps (a `DelayLine` of the commands, kept by the task).

Typical figures for this size of helicopter (the `servo` preset), from RC servo data sheets: a digital
cyclic servo of a 600-800 class helicopter moves 60 deg in 0.06-0.10 s at 6 V (e.g. Futaba BLS251,
S9254; Align DS820) and a tail servo in 0.03-0.05 s; with the linkage ratios of a swashplate
(about 0.3 rad of blade pitch for 60 deg of servo arm) that is 3-5 rad/s of cyclic and collective pitch
rate and 6-10 rad/s at the tail. A first-order fit of such servos under load gives 30-50 ms (swashplate)
and 15-25 ms (tail). The preset puts no transport delay here: the one 30 ms frame of latency of the loop
(sensor fusion, flight computer, servo frame) is counted once, at the sensors (`heli_mj.sensors`); a
`ServoActuators(delay_steps=k)` adds more. (Measured: with 60 ms of latency in all, the LQR hovers from none
of the benchmark's starts; with 30 ms, from 95 %.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aero.state import INPUT_SIZE
from heli_mj.presets import from_option


def servo_step(applied: np.ndarray, command: np.ndarray, dt_s: float, servo: ServoActuators) -> np.ndarray:
    """The applied U (..., 4) [rad] one physics step of dt_s later: first-order lag toward the command,
    exact for a held command, its change per step limited to rate_limit * dt."""
    gain = servo.step_gain(dt_s)
    limit = servo.rate_limits * dt_s
    return applied + np.clip(gain * (command - applied), -limit, limit)


@dataclass(frozen=True)
class ServoActuators:
    """Servo dynamics per channel (d_col, d_lat, d_lon, d_ped) and a transport delay.

    Attributes:
        time_constant_s: (4,) first-order time constants [s] (> 0).
        rate_limit_radps: (4,) largest blade-pitch rates [rad/s] (> 0; inf for none).
        delay_steps: transport delay of the command [control steps] (>= 0).
    """

    time_constant_s: tuple[float, ...] = (0.04, 0.04, 0.04, 0.02)
    rate_limit_radps: tuple[float, ...] = (4.0, 4.0, 4.0, 8.0)
    delay_steps: int = 0
    name: str = field(default="servo", compare=False)

    def __post_init__(self) -> None:
        tau = np.asarray(self.time_constant_s, dtype=float)
        rate = np.asarray(self.rate_limit_radps, dtype=float)
        if tau.shape != (INPUT_SIZE,) or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
            raise ValueError(
                f"servo time_constant_s must be 4 finite values > 0 s, got {self.time_constant_s!r}"
            )
        if rate.shape != (INPUT_SIZE,) or np.any(np.isnan(rate)) or np.any(rate <= 0):
            raise ValueError(
                f"servo rate_limit_radps must be 4 values > 0 rad/s, got {self.rate_limit_radps!r}"
            )
        if (
            not isinstance(self.delay_steps, int)
            or isinstance(self.delay_steps, bool)
            or self.delay_steps < 0
        ):
            raise ValueError(f"servo delay_steps must be an integer >= 0, got {self.delay_steps!r}")
        object.__setattr__(self, "time_constant_s", tuple(tau.tolist()))
        object.__setattr__(self, "rate_limit_radps", tuple(rate.tolist()))
        object.__setattr__(self, "rate_limits", rate)  # (4,) arrays for the physics-step loop
        object.__setattr__(self, "_tau", tau)
        object.__setattr__(self, "_gains", {})

    def step_gain(self, dt_s: float) -> np.ndarray:
        """(4,) 1 - exp(-dt / tau): the fraction of the gap closed in one physics step (cached per dt)."""
        if dt_s not in self._gains:
            self._gains[dt_s] = 1.0 - np.exp(-dt_s / self._tau)
        return self._gains[dt_s]


class IdealActuators:
    """The command is the blade pitch, at once (no lag, no delay)."""

    name = "ideal"
    delay_steps = 0


ACTUATOR_PRESETS = {"ideal": IdealActuators(), "servo": ServoActuators()}


def make_actuators(spec) -> IdealActuators | ServoActuators:
    """Actuators from a preset name ("ideal", "servo"), an instance, or None (ideal).

    Raises:
        ValueError: for anything else, naming the value.
    """
    return from_option(
        spec, ACTUATOR_PRESETS, "ideal", (IdealActuators, ServoActuators), "actuators", "ServoActuators"
    )


class DelayLine:
    """Holds what was pushed for k steps, for one helicopter (shape (k + 1, ...)) or a batch.

    `reset(value, idx)` fills the line of the indexed rows (all by default) with value; `push(x)` returns
    what was pushed k pushes earlier (x itself for k = 0).
    """

    def __init__(self, delay_steps: int, shape: tuple[int, ...]):
        self.k = int(delay_steps)
        self.buffer = np.zeros((self.k + 1, *shape))
        self.head = 0

    def reset(self, value: np.ndarray, idx=None) -> None:
        if idx is None:
            self.buffer[:] = value
        else:
            self.buffer[:, idx] = value

    def push(self, value: np.ndarray) -> np.ndarray:
        if self.k == 0:
            return np.array(value, dtype=float)
        self.buffer[self.head] = value
        self.head = (self.head + 1) % (self.k + 1)
        return self.buffer[self.head].copy()


__all__ = [
    "ACTUATOR_PRESETS",
    "DelayLine",
    "IdealActuators",
    "ServoActuators",
    "make_actuators",
    "servo_step",
]
