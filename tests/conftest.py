"""Shared fixtures: the hover trim, a host flight under constant input, and the `heli` command."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import aero
from heli_mj import Physics

HELI = str(Path(sys.executable).with_name("heli"))
"""The `heli` console script of the interpreter running the tests."""


@pytest.fixture(scope="session")
def trim() -> tuple[np.ndarray, np.ndarray]:
    return aero.hover_trim()


def _fly_host(x0: np.ndarray, u: np.ndarray, duration_s: float, wind_ned=None) -> tuple[Physics, np.ndarray]:
    """Fly the MuJoCo host from x0 under constant u for duration_s; return the physics and final 16-state."""
    physics = Physics.from_scene()
    physics.set_state(x0)
    physics.set_controls(u)
    if wind_ned is not None:
        physics.set_wind_ned(wind_ned)
    physics.step(round(duration_s / physics.model.opt.timestep))
    return physics, physics.state()


def _run_heli(*args: str, timeout: float = 600, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run `heli ARGS...` as a user would (in folder cwd, with environment env); capture its output as text."""
    return subprocess.run([HELI, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


@pytest.fixture(scope="session")
def fly_host() -> Callable[..., tuple[Physics, np.ndarray]]:
    """fly_host(x0, u, duration_s, wind_ned=None) -> (physics, final 16-state)."""
    return _fly_host


@pytest.fixture(scope="session")
def run_heli() -> Callable[..., subprocess.CompletedProcess]:
    """run_heli(*args, timeout=600, cwd=None, env=None) -> the CompletedProcess of `heli ARGS...`."""
    return _run_heli


@pytest.fixture(scope="session")
def heli_exe() -> str:
    """The path of the `heli` console script."""
    return HELI
