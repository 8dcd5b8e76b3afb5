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
    state_size = 3
    """Size of the model's per-helicopter state."""

    def reset(self, random: np.random.RandomState) -> np.ndarray:
        """Start an episode: the model state (state_size,) after the episode's first draws."""
        del random
        return np.zeros(self.state_size)

    def noise(self, random: np.random.RandomState, steps: int) -> np.ndarray:
        """The random inputs of the next `steps` control steps, (steps, 3), in the order single steps draw."""
        del random
        return np.zeros((steps, 3))

    def advance(self, state: np.ndarray, noise: np.ndarray, dt_s: float) -> np.ndarray:
        """The model state (..., state_size) one control step of dt_s [s] later, given its noise (..., 3)."""
        del noise, dt_s
        return state

    def wind_ned(self, state: np.ndarray) -> np.ndarray:
        """The NED wind (..., 3) [m/s] of a model state (..., state_size)."""
        return np.zeros((*np.shape(state)[:-1], 3))

    def steady_ned(self, state: np.ndarray) -> np.ndarray:
        """The part of the wind (..., 3) [m/s] that holds through the episode (what `lqr_oracle` is told):
        none for still air and the random walk, which starts from zero."""
        return np.zeros((*np.shape(state)[:-1], 3))


class ConstantWind(Wind):
    """A steady wind vector in NED [m/s]."""

    name = "constant"

    def __init__(self, wind_ned_mps=(2.0, 0.0, 0.0)):
        self.wind_ned_mps = _finite_vector(wind_ned_mps, "constant wind wind_ned_mps")

    def wind_ned(self, state):
        return np.broadcast_to(self.wind_ned_mps, (*np.shape(state)[:-1], 3)).copy()

    steady_ned = wind_ned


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
    horizontal and 0.5 m/s vertical, reference speed V = 5 m/s. With `mean_speed_range_mps` (lo, hi) the
    mean is drawn at each reset instead: a horizontal wind of speed uniform in [lo, hi] m/s from a uniform
    direction. The state is (gust (3), mean (3)).
    """

    name = "dryden"
    draws_per_step = True
    state_size = 6

    def __init__(
        self,
        mean_ned_mps=(0.0, 0.0, 0.0),
        sigma_mps=(1.0, 1.0, 0.5),
        scale_length_m=(20.0, 20.0, 5.0),
        reference_speed_mps: float = 5.0,
        mean_speed_range_mps: tuple[float, float] | None = None,
        name: str | None = None,
    ):
        self.mean_ned_mps = _finite_vector(mean_ned_mps, "Dryden mean_ned_mps")
        self.sigma_mps = _finite_vector(sigma_mps, "Dryden sigma_mps")
        self.scale_length_m = _finite_vector(scale_length_m, "Dryden scale_length_m")
        if np.any(self.sigma_mps < 0) or np.any(self.scale_length_m <= 0):
            raise ValueError("Dryden sigma_mps must be >= 0 and scale_length_m > 0")
        self.reference_speed_mps = _non_negative(reference_speed_mps, "Dryden reference_speed_mps")
        if mean_speed_range_mps is not None:
            lo, hi = (_non_negative(v, "Dryden mean_speed_range_mps") for v in mean_speed_range_mps)
            if lo > hi:
                raise ValueError(
                    f"Dryden mean_speed_range_mps must be (lo, hi) with lo <= hi, got {mean_speed_range_mps!r}"
                )
            mean_speed_range_mps = (lo, hi)
        self.mean_speed_range_mps = mean_speed_range_mps
        if name is not None:
            self.name = name

    def reset(self, random):
        gust = self.sigma_mps * random.standard_normal(3)  # start in the stationary distribution
        mean = self.mean_ned_mps
        if self.mean_speed_range_mps is not None:
            speed = random.uniform(*self.mean_speed_range_mps)
            heading = random.uniform(0.0, 2.0 * np.pi)
            mean = np.array([speed * np.cos(heading), speed * np.sin(heading), 0.0])
        return np.concatenate([gust, mean])

    def noise(self, random, steps):
        return random.standard_normal((steps, 3))

    def advance(self, state, noise, dt_s):
        decay = np.exp(-self.reference_speed_mps * dt_s / self.scale_length_m)
        out = np.array(state, dtype=float)
        out[..., :3] = decay * state[..., :3] + self.sigma_mps * np.sqrt(1.0 - decay**2) * noise
        return out

    def wind_ned(self, state):
        return state[..., 3:] + state[..., :3]

    def steady_ned(self, state):
        return np.array(state[..., 3:], dtype=float)  # the mean; the gust is the turbulence on it


def mil_dryden(
    intensity: str, height_m: float = 5.0, reference_speed_mps: float = 5.0, **kwargs
) -> DrydenWind:
    """Dryden turbulence at MIL-F-8785C's low-altitude intensities ("light", "moderate", "severe").

    Below 1000 ft: sigma_w = 0.1 W20 and sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, with W20
    the wind speed at 20 ft (15, 30, 45 knots) and h in feet; scale lengths L_w = h and
    L_u = L_v = h / (0.177 + 0.000823 h)^1.2. At h = 5 m: light sigma (1.50, 1.50, 0.77) m/s, moderate
    (3.0, 3.0, 1.54) m/s; L = (36.6, 36.6, 5.0) m.
    """
    w20_knots = {"light": 15.0, "moderate": 30.0, "severe": 45.0}[intensity]
    h_ft = height_m / 0.3048
    sigma_w = 0.1 * w20_knots * 0.514444
    sigma_uv = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    length_uv_m = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048
    return DrydenWind(
        sigma_mps=(sigma_uv, sigma_uv, sigma_w),
        scale_length_m=(length_uv_m, length_uv_m, height_m),
        reference_speed_mps=reference_speed_mps,
        **kwargs,
    )


WIND_MODELS = {
    "none": Wind,
    "constant": ConstantWind,
    "random_walk": RandomWalkWind,
    "dryden": DrydenWind,
    "dryden_light": lambda: mil_dryden("light", name="dryden_light"),
    "dryden_moderate": lambda: mil_dryden("moderate", name="dryden_moderate"),
    "gusty": lambda: mil_dryden("light", mean_speed_range_mps=(0.0, 5.0), name="gusty"),
}
"""Wind model names -> factories: "dryden_light"/"dryden_moderate" are MIL-F-8785C's low-altitude
turbulence at 5 m; "gusty" is a steady wind of 0-5 m/s from a random direction (drawn per episode) with
light turbulence on top."""


def make_wind(spec: str | Wind | None) -> Wind:
    """A wind model from a name (a key of WIND_MODELS), an instance, or None (still air).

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


__all__ = ["WIND_MODELS", "ConstantWind", "DrydenWind", "RandomWalkWind", "Wind", "make_wind", "mil_dryden"]
