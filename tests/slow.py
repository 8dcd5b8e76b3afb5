"""The `slow` marker's rule, and its guard: a test that trains, compiles, or starts a browser, a server or a
viewer carries `@pytest.mark.slow` (or sits in a module of SLOW_MODULES), and `make test-fast` (`pytest -m
"not slow"`) leaves it out. The guard (tests/conftest.py installs it) makes the rule checked rather than
remembered: in a test without the marker, each function of SLOW_WORK and each command of `slow_command`
raises SlowWorkUnmarked instead of running, so the test fails naming what it did.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import subprocess
import sys
from collections.abc import Callable, Sequence

SLOW_MODULES = {
    "test_browser_check", "test_bench_solve", "test_claims", "test_compiled", "test_compiled_aero", "test_examples",
    "test_resume_checks", "test_train", "test_tune", "test_tune_postgres", "test_tune_workers", "test_viewer",
    "test_resume_integrity", "test_stops", "test_device", "test_tune_disk_full", "test_warp_host",
}  # fmt: skip
"""The test modules whose every test trains, compiles, or starts a browser, a server or a viewer, and
test_claims, which flies every shipped claim twice (in-process and on the lowered float path): minutes."""

SLOW_WORK = {
    "agents.sac.train": {"train": "trains SAC"},
    "agents.sac.tune": {"tune": "tunes SAC (trains)"},
    "benchmarks.solve": {"bench_solve": "trains SAC (benchmarks solve)"},
    "torch": {"compile": "compiles with torch.compile"},
    "tools.browser_check": {"check_recording": "starts a browser"},
    "viz.viewer": {"view": "opens a viewer window"},
}
"""Module -> {function: what calling it does}: the in-process work only a slow test may do."""

_HELI_SLOW = {
    "train": "trains SAC (heli train)",
    "tune": "tunes SAC (heli tune)",
    "view": "opens a viewer (heli view)",
}
_PROGRAMS = {
    "Xvfb": "starts a display server (Xvfb)", "initdb": "starts a database server (PostgreSQL)",
    "pg_ctl": "starts a database server (PostgreSQL)", "postgres": "starts a database server (PostgreSQL)",
    "chromium": "starts a browser", "chromium-browser": "starts a browser",
}  # fmt: skip


class SlowWorkUnmarked(RuntimeError):
    """A test without the slow marker tried to train, compile, or start a browser, a server or a viewer."""


def slow_command(argv: Sequence[str]) -> str | None:
    """What a subprocess's argv does that only a slow test may (heli train/tune/view, python -m benchmarks
    solve/train, the examples that train, a display, database or browser server), or None."""
    args = [os.path.basename(str(a)) if i == 0 else str(a) for i, a in enumerate(argv)]
    if not args or "--help" in args or "--print-config" in args:  # asks, runs nothing
        return None
    if args[0] in _PROGRAMS:
        return _PROGRAMS[args[0]]
    if args[0] == "heli" and len(args) > 1 and args[1] in _HELI_SLOW:
        return _HELI_SLOW[args[1]]
    if args[0].startswith("python"):
        rest = args[1:]
        if rest[:2] == ["-m", "benchmarks"] and len(rest) > 2 and rest[2] in {"solve", "train"}:
            return f"trains SAC (python -m benchmarks {rest[2]})"
        if rest[:2] == ["-m", "heli"] and len(rest) > 2 and rest[2] in _HELI_SLOW:
            return _HELI_SLOW[rest[2]]
        if rest and rest[0].endswith(("train_minute.py", "sb3_sac.py")):
            return f"trains ({os.path.basename(rest[0])})"
    return None


class _State:
    allowed = True  # outside a test (collection, session fixtures) nothing is guarded


def _guarded(fn: Callable, what: str) -> Callable:
    def guard(*args, **kwargs):
        if not _State.allowed:
            raise SlowWorkUnmarked(
                f"this test {what} but is not marked slow (@pytest.mark.slow; tests/slow.py)"
            )
        return fn(*args, **kwargs)

    guard.__wrapped__ = fn
    return guard


def _wrap(module) -> None:
    for name, what in SLOW_WORK[module.__name__].items():
        if hasattr(module, name):
            setattr(module, name, _guarded(getattr(module, name), what))


class _Finder(importlib.abc.MetaPathFinder):
    """Wraps SLOW_WORK's functions as their modules are first imported."""

    def find_spec(self, name, path, target=None):
        if name not in SLOW_WORK:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader, run = spec.loader, spec.loader.exec_module

        def exec_module(module):
            run(module)
            _wrap(module)

        loader.exec_module = exec_module
        return spec


_POPEN_INIT = subprocess.Popen.__init__


def _popen_init(self, args, *rest, **kwargs):
    argv = [args] if isinstance(args, (str, bytes, os.PathLike)) else list(args)
    what = None if _State.allowed else slow_command(argv)
    if what is not None:
        raise SlowWorkUnmarked(f"this test {what} but is not marked slow (@pytest.mark.slow; tests/slow.py)")
    _POPEN_INIT(self, args, *rest, **kwargs)


def install() -> None:
    """Guard SLOW_WORK (already imported modules now, the others as they are imported) and subprocesses."""
    for name in SLOW_WORK:
        if name in sys.modules:
            _wrap(sys.modules[name])
    sys.meta_path.insert(0, _Finder())
    subprocess.Popen.__init__ = _popen_init


def is_slow(item) -> bool:
    """Whether a collected test carries the marker or sits in a slow module."""
    return item.get_closest_marker("slow") is not None


def enter(item) -> None:
    """Before a test's set-up (its module-scoped fixtures included): guard it unless it is slow."""
    _State.allowed = is_slow(item)


def leave() -> None:
    _State.allowed = True
