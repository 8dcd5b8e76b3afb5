"""Wind models for the `helicopter` tasks; every draw comes from the task's RandomState.

Each model is stepped once per control step and returns the NED wind [m/s] that holds for that step.
"""

from __future__ import annotations

import numpy as np


class Wind:
    """Still air; the base class of the wind models."""

    name = "none"

    def reset(self, random: np.random.RandomState) -> np.ndarray:
        """Start an episode; return the initial NED wind [m/s]."""
        del random
        return np.zeros(3)

    def step(self, random: np.random.RandomState, dt_s: float) -> np.ndarray:
        """Advance one control step of dt_s; return the NED wind [m/s] for the next step."""
        del random, dt_s
        return np.zeros(3)


class ConstantWind(Wind):
    """A steady wind vector in NED [m/s]."""

    name = "constant"

    def __init__(self, wind_ned_mps=(2.0, 0.0, 0.0)):
        self.wind_ned_mps = np.asarray(wind_ned_mps, dtype=float)
        if self.wind_ned_mps.shape != (3,) or not np.all(np.isfinite(self.wind_ned_mps)):
            raise ValueError(f"constant wind must be 3 finite NED components, got {wind_ned_mps!r}")

    def reset(self, random):
        return self.wind_ned_mps.copy()

    def step(self, random, dt_s):
        return self.wind_ned_mps.copy()


class RandomWalkWind(Wind):
    """The thesis's wind (eq. 4.1): from 0, each NED component takes a uniform step in [-s, s] per step."""

    name = "random_walk"

    def __init__(self, step_mps: float = 0.1):
        self.step_mps = float(step_mps)
        self._wind = np.zeros(3)

    def reset(self, random):
        self._wind = np.zeros(3)
        return self._wind.copy()

    def step(self, random, dt_s):
        self._wind = self._wind + random.uniform(-self.step_mps, self.step_mps, size=3)
        return self._wind.copy()


class DrydenWind(Wind):
    """Mean wind plus Dryden-type turbulence: a first-order Gauss-Markov process per NED axis.

    Each component follows dg/dt = -(V / L) g + sigma sqrt(2 V / L) n(t), the first-order (exponential
    correlation) form of the Dryden spectrum, discretised exactly per step. Defaults: low-altitude scale
    lengths L (about 20 m horizontal, 5 m vertical at a few metres of height), intensities sigma of 1 m/s
    horizontal and 0.5 m/s vertical ("moderate" at low altitude), reference speed V = 5 m/s.
    """

    name = "dryden"

    def __init__(
        self,
        mean_ned_mps=(0.0, 0.0, 0.0),
        sigma_mps=(1.0, 1.0, 0.5),
        scale_length_m=(20.0, 20.0, 5.0),
        reference_speed_mps: float = 5.0,
    ):
        self.mean_ned_mps = np.asarray(mean_ned_mps, dtype=float)
        self.sigma_mps = np.asarray(sigma_mps, dtype=float)
        self.scale_length_m = np.asarray(scale_length_m, dtype=float)
        self.reference_speed_mps = float(reference_speed_mps)
        self._gust = np.zeros(3)

    def reset(self, random):
        self._gust = self.sigma_mps * random.standard_normal(3)  # start in the stationary distribution
        return self.mean_ned_mps + self._gust

    def step(self, random, dt_s):
        decay = np.exp(-self.reference_speed_mps * dt_s / self.scale_length_m)
        self._gust = decay * self._gust + self.sigma_mps * np.sqrt(1.0 - decay**2) * random.standard_normal(3)
        return self.mean_ned_mps + self._gust


WIND_MODELS = {cls.name: cls for cls in (Wind, ConstantWind, RandomWalkWind, DrydenWind)}


def make_wind(spec: str | Wind | None) -> Wind:
    """A wind model from a name ('none', 'constant', 'random_walk', 'dryden'), an instance, or None."""
    if spec is None:
        return Wind()
    if isinstance(spec, Wind):
        return spec
    if spec not in WIND_MODELS:
        raise ValueError(
            f"unknown wind {spec!r}; choose one of {sorted(WIND_MODELS)} or pass a Wind instance"
        )
    return WIND_MODELS[spec]()


__all__ = ["WIND_MODELS", "ConstantWind", "DrydenWind", "RandomWalkWind", "Wind", "make_wind"]
