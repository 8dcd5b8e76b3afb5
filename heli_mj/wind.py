"""Wind models for the `helicopter` tasks: one definition for one helicopter or a batch.

A model keeps a small per-helicopter state (..., 3) and is advanced once per control step:

    state = model.reset(random)                       # the episode's first draws, from the task's RNG
    state = model.advance(state, noise, dt_s)         # noise: model.noise(random, steps) row by row
    wind_ned = model.wind_ned(state)                  # the NED wind [m/s] that holds for the step

`noise(random, k)` draws k control steps' worth at once in exactly the order k single draws take them,
so a batched environment can draw ahead in chunks and still follow the single environment's stream.
"""

from __future__ import annotations

import numbers

import numpy as np


class Wind:
    """Still air; the base class of the wind models."""

    name = "none"
    draws_per_step = False
    """Whether `noise` draws from the RNG (False: the model's steps use no randomness)."""

    def reset(self, random: np.random.RandomState) -> np.ndarray:
        """Start an episode: the model state (3,) after the episode's first draws."""
        del random
        return np.zeros(3)

    def noise(self, random: np.random.RandomState, steps: int) -> np.ndarray:
        """The random inputs of the next `steps` control steps, (steps, 3), in the order single steps draw."""
        del random
        return np.zeros((steps, 3))

    def advance(self, state: np.ndarray, noise: np.ndarray, dt_s: float) -> np.ndarray:
        """The model state (..., 3) one control step of dt_s [s] later, given that step's noise (..., 3)."""
        del noise, dt_s
        return state

    def wind_ned(self, state: np.ndarray) -> np.ndarray:
        """The NED wind (..., 3) [m/s] of a model state (..., 3)."""
        return np.zeros_like(state)


class ConstantWind(Wind):
    """A steady wind vector in NED [m/s]."""

    name = "constant"

    def __init__(self, wind_ned_mps=(2.0, 0.0, 0.0)):
        self.wind_ned_mps = _finite_vector(wind_ned_mps, "constant wind wind_ned_mps")

    def wind_ned(self, state):
        return np.broadcast_to(self.wind_ned_mps, np.shape(state)).copy()


class RandomWalkWind(Wind):
    """The thesis's wind (eq. 4.1): from 0, each NED component takes a uniform step in [-s, s] per step."""

    name = "random_walk"
    draws_per_step = True

    def __init__(self, step_mps: float = 0.1):
        self.step_mps = _non_negative(step_mps, "random-walk wind step_mps")

    def noise(self, random, steps):
        return random.uniform(-self.step_mps, self.step_mps, size=(steps, 3))

    def advance(self, state, noise, dt_s):
        del dt_s
        return state + noise

    def wind_ned(self, state):
        return np.array(state, dtype=float)


class DrydenWind(Wind):
    """Mean wind plus Dryden-type turbulence: a first-order Gauss-Markov process per NED axis.

    Each component follows dg/dt = -(V / L) g + sigma sqrt(2 V / L) n(t), the first-order (exponential
    correlation) form of the Dryden spectrum, discretised exactly per step. Defaults: low-altitude scale
    lengths L (about 20 m horizontal, 5 m vertical at a few metres of height), intensities sigma of 1 m/s
    horizontal and 0.5 m/s vertical ("moderate" at low altitude), reference speed V = 5 m/s.
    """

    name = "dryden"
    draws_per_step = True

    def __init__(
        self,
        mean_ned_mps=(0.0, 0.0, 0.0),
        sigma_mps=(1.0, 1.0, 0.5),
        scale_length_m=(20.0, 20.0, 5.0),
        reference_speed_mps: float = 5.0,
    ):
        self.mean_ned_mps = _finite_vector(mean_ned_mps, "Dryden mean_ned_mps")
        self.sigma_mps = _finite_vector(sigma_mps, "Dryden sigma_mps")
        self.scale_length_m = _finite_vector(scale_length_m, "Dryden scale_length_m")
        if np.any(self.sigma_mps < 0) or np.any(self.scale_length_m <= 0):
            raise ValueError("Dryden sigma_mps must be >= 0 and scale_length_m > 0")
        self.reference_speed_mps = _non_negative(reference_speed_mps, "Dryden reference_speed_mps")

    def reset(self, random):
        return self.sigma_mps * random.standard_normal(3)  # start in the stationary distribution

    def noise(self, random, steps):
        return random.standard_normal((steps, 3))

    def advance(self, state, noise, dt_s):
        decay = np.exp(-self.reference_speed_mps * dt_s / self.scale_length_m)
        return decay * state + self.sigma_mps * np.sqrt(1.0 - decay**2) * noise

    def wind_ned(self, state):
        return self.mean_ned_mps + state


WIND_MODELS = {cls.name: cls for cls in (Wind, ConstantWind, RandomWalkWind, DrydenWind)}


def make_wind(spec: str | Wind | None) -> Wind:
    """A wind model from a name ('none', 'constant', 'random_walk', 'dryden'), an instance, or None.

    Raises:
        ValueError: for anything else (an unknown name, a list, a number), naming the value.
    """
    if spec is None:
        return Wind()
    if isinstance(spec, Wind):
        return spec
    if not isinstance(spec, str) or spec not in WIND_MODELS:
        raise ValueError(
            f"unknown wind {spec!r}; choose one of {sorted(WIND_MODELS)} or pass a heli_mj.wind.Wind instance"
        )
    return WIND_MODELS[spec]()


def _finite_vector(value, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{what} must be 3 finite NED components, got {value!r}")
    return v


def _non_negative(value, what: str) -> float:
    if not isinstance(value, numbers.Real) or not (float(value) >= 0 and np.isfinite(value)):
        raise ValueError(f"{what} must be a finite number >= 0, got {value!r}")
    return float(value)


__all__ = ["WIND_MODELS", "ConstantWind", "DrydenWind", "RandomWalkWind", "Wind", "make_wind"]
