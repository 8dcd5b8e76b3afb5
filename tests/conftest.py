"""Shared fixtures: the hover trim, a host flight under constant input, and the `heli` command."""

from __future__ import annotations

import os

# The tests render off-screen, display or not (MuJoCo's convention; importing heli_mj sets nothing). Worker
# processes and `heli` subprocesses inherit it; tests/test_viewer.py removes it for its window.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import subprocess
import tempfile
from collections.abc import Callable

import numpy as np
import pytest
import slow
from helpers import HELI
from helpers import run_heli as _run_heli

import aero
from heli_mj import Physics

# The compiled SAC loss (agents.sac.compiled) is kept for the session, not in the user's ~/.cache: the first
# `--preset minute` run of the suite compiles it, the later ones (subprocesses inherit this) load it. Under
# pytest-xdist (`make test`) the controller makes the folder and its workers inherit it, so that the workers
# share one compile (agents.sac.aot's lock makes the second wait for the first).
if "PYTEST_XDIST_WORKER" not in os.environ:
    _COMPILED_CACHE = tempfile.TemporaryDirectory(prefix="heli-mj-test-cache-")
    os.environ["HELI_MJ_CACHE"] = _COMPILED_CACHE.name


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


slow.install()  # a test that trains, compiles, or starts a browser, server or viewer must be marked slow


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    slow.enter(item)


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item: pytest.Item) -> None:
    slow.leave()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The `slow` marker on every test of tests/slow.py's SLOW_MODULES. Under pytest-xdist's `--dist
    loadgroup` (`make test`): the tests of a module that share a module-scoped fixture (a training run, a
    database server, a subprocess flying beside them) go to one worker, so that the fixture is built once;
    every other test goes wherever a worker is free."""
    for item in items:
        if item.module.__name__ in slow.SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        fixtures = getattr(item, "_fixtureinfo", None)
        defs = fixtures.name2fixturedefs.values() if fixtures is not None else ()
        if any(d[-1].scope == "module" for d in defs):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
