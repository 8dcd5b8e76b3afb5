"""Sensors between the helicopter and the controller: noise and delay on the observations.

`perfect` (the default): the observation is the state. `SensorModel`: zero-mean Gaussian noise of a
given sigma per observation entry, then a delay of k control steps. Noise touches the observation only:
the simulated state, the reward and the evaluation metrics never see it. The noise comes from a
RandomState seeded, at each reset, by one draw from the task's RandomState, so its stream is private to
the episode (and the batched environment can draw it ahead in chunks).

The `typical` preset, per entry (one sigma for each component):
- position_error 0.02 m: RTK GNSS (centimetre-level horizontal fix of u-blox ZED-F9P class receivers);
- velocity_body 0.05 m/s: GNSS Doppler velocity rotated into the body frame;
- angular_velocity 0.01 rad/s: MEMS gyro noise after the flight computer's filtering;
- euler 0.01 rad (0.6 deg): an IMU attitude filter (EKF/complementary) in hover;
- flapping 0.005 rad: flapping is not measured on most helicopters; this stands for an estimate of it;
- delay 1 control step (30 ms): the loop's one frame of latency (sensor fusion, flight computer, servo
  frame), counted here once (`heli_mj.actuators`' servo preset adds none).
The controls (the flight computer knows what it commanded) and the `track` reference are exact.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

from heli_mj.presets import from_option

MEASURED = ("position_error", "velocity_body", "angular_velocity", "euler", "flapping")
"""The observation entries a sensor measures (noise and delay apply to these only)."""


@dataclass(frozen=True)
class SensorModel:
    """Gaussian noise sigma per measured entry (its unit) and a delay in control steps."""

    sigma: dict = field(
        default_factory=lambda: {
            "position_error": 0.02,  # m
            "velocity_body": 0.05,  # m/s
            "angular_velocity": 0.01,  # rad/s
            "euler": 0.01,  # rad
            "flapping": 0.005,  # rad
        }
    )
    delay_steps: int = 1
    name: str = field(default="typical", compare=False)

    def __post_init__(self) -> None:
        bad = {k: v for k, v in dict(self.sigma).items() if k not in MEASURED}
        if bad:
            raise ValueError(
                f"sensor sigma for unknown entries {sorted(bad)}; the measured ones are {MEASURED}"
            )
        for k, v in dict(self.sigma).items():
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not 0.0 <= float(v) < float("inf"):
                raise ValueError(f"sensor sigma of {k} must be a finite number >= 0, got {v!r}")
        if (
            not isinstance(self.delay_steps, int)
            or isinstance(self.delay_steps, bool)
            or self.delay_steps < 0
        ):
            raise ValueError(f"sensor delay_steps must be an integer >= 0, got {self.delay_steps!r}")

    def sigma_vector(self, sizes: dict[str, int]) -> np.ndarray:
        """The sigma of every element of the measured entries, concatenated in MEASURED order."""
        return np.concatenate([np.full(sizes[k], float(dict(self.sigma).get(k, 0.0))) for k in MEASURED])


class PerfectSensors:
    """The observation is the state: no noise, no delay."""

    name = "perfect"
    delay_steps = 0


SENSOR_PRESETS = {"perfect": PerfectSensors(), "typical": SensorModel()}


def make_sensors(spec) -> PerfectSensors | SensorModel:
    """Sensors from a preset name ("perfect", "typical"), an instance, or None (perfect).

    Raises:
        ValueError: for anything else, naming the value.
    """
    return from_option(
        spec, SENSOR_PRESETS, "perfect", (PerfectSensors, SensorModel), "sensors", "SensorModel"
    )


__all__ = ["MEASURED", "SENSOR_PRESETS", "PerfectSensors", "SensorModel", "make_sensors"]
