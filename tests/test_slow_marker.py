"""The slow marker is checked, not remembered: in a test without it, training, compiling, and starting a
browser, a server or a viewer fail (tests/slow.py's guard). This module is not slow, so the guard is on."""

from __future__ import annotations

import subprocess
import sys

import pytest
import slow
from helpers import HELI


@pytest.mark.parametrize(
    ("argv", "slow_work"),
    [
        ([HELI, "train", "--frames", "100"], "trains SAC (heli train)"),
        ([HELI, "tune", "--trials", "1"], "tunes SAC (heli tune)"),
        ([HELI, "view"], "opens a viewer (heli view)"),
        ([sys.executable, "-m", "benchmarks", "solve"], "trains SAC (python -m benchmarks solve)"),
        (["/usr/bin/Xvfb", ":99"], "starts a display server (Xvfb)"),
        (["/usr/lib/postgresql/15/bin/initdb", "-D", "x"], "starts a database server (PostgreSQL)"),
        ([HELI, "eval", "--controller", "lqr"], None),
        ([sys.executable, "-m", "benchmarks", "--help"], None),
    ],
)
def test_slow_commands_are_named(argv, slow_work):
    assert slow.slow_command(argv) == slow_work


def test_an_unmarked_test_that_trains_fails_before_it_starts():
    with pytest.raises(slow.SlowWorkUnmarked, match=r"trains SAC \(heli train\) but is not marked slow"):
        subprocess.run([HELI, "train", "--frames", "100"], check=False)
    import torch

    import agents.sac.train

    with pytest.raises(slow.SlowWorkUnmarked, match="trains SAC but is not marked slow"):
        agents.sac.train.train(None, "unused")
    with pytest.raises(slow.SlowWorkUnmarked, match="compiles"):
        torch.compile(lambda x: x)
    assert subprocess.run([HELI, "--version"], capture_output=True, check=True).returncode == 0


@pytest.mark.slow
def test_a_marked_test_may():
    """The guard is off for a slow test: torch.compile returns its compiled function (compiled lazily: no
    compile happens here)."""
    import torch

    assert callable(torch.compile(lambda x: x))


def test_every_slow_module_exists():
    from pathlib import Path

    here = Path(__file__).parent
    assert all((here / f"{m}.py").is_file() for m in slow.SLOW_MODULES)
