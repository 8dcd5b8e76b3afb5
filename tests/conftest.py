"""Shared fixtures: the hover trim and a host flight under constant input."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import pytest

import aero
from heli_mj import Physics


@pytest.fixture(scope="session")
def trim() -> tuple[np.ndarray, np.ndarray]:
    return aero.hover_trim()


def fly_host(x0: np.ndarray, u: np.ndarray, duration_s: float, wind_ned=None) -> tuple[Physics, np.ndarray]:
    """Fly the MuJoCo host from x0 under constant u for duration_s; return the physics and final 16-state."""
    physics = Physics.from_scene()
    physics.set_state(x0)
    physics.set_controls(u)
    if wind_ned is not None:
        physics.set_wind_ned(wind_ned)
    physics.step(round(duration_s / physics.model.opt.timestep))
    return physics, physics.state()
