"""Helpers shared by the test modules (plain functions and constants; conftest.py wraps some as fixtures)."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import optuna
import pytest

from agents.sac.tune import make_storage
from heli.cli import main, run_command

HELI = str(Path(sys.executable).with_name("heli"))
"""The `heli` console script of the interpreter running the tests."""

TRAIN_TINY = ["--actor-hidden", "16,16", "--critic-hidden", "16,16", "--batch-size", "32", "--frames-per-batch", "100",
        "--init-random-frames", "200", "--utd-ratio", "0.5", "--threads", "1", "--eval-workers", "0"]  # fmt: skip
"""Tiny `heli train` overrides: a smoke run in seconds. Its evaluations run in the training process: a run this
small would wait seconds for an evaluation worker to start (its imports); the tests of that worker add
`--eval-workers 1` after these (the last flag given wins)."""
TUNE_TINY = ["--actor-hidden", "16,16", "--critic-hidden", "16,16", "--batch-size", "32", "--frames-per-batch", "100",
        "--init-random-frames", "200", "--threads", "1", "--eval-workers", "0"]  # fmt: skip
"""Tiny `heli tune` fixed settings (heli train's flags), evaluating in the training process as TRAIN_TINY."""


def run_heli(*args: str, timeout: float = 600, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run `heli ARGS...` as a user would (in folder cwd, with environment env); capture its output as text."""
    return subprocess.run([HELI, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


ROOT = Path(__file__).resolve().parents[1]
"""The checkout: `python -m benchmarks` and `python -m tools...` run from it."""


def heli(capsys, *argv: str) -> tuple[int, list[str], str]:
    """Run the CLI in this process: (exit status, the non-empty stderr lines, stdout)."""
    rc = main(list(argv))  # argparse's errors too: main returns their status
    out, err = capsys.readouterr()
    return rc, [ln for ln in err.splitlines() if ln.strip() and "%|" not in ln], out


def tool(capsys, module: str, *argv: str) -> tuple[int, list[str], str]:
    """Run `python -m MODULE ARGV` (benchmarks, tools.check_recording) in this process, as `heli` above."""
    import importlib

    rc = run_command(importlib.import_module(module).build_parser, list(argv))
    out, err = capsys.readouterr()
    return rc, [ln for ln in err.splitlines() if ln.strip() and "%|" not in ln], out


def run_module(module: str, *args: str, timeout: float = 600, env=None) -> subprocess.CompletedProcess:
    """Run `python -m MODULE ARGS...` from the checkout as a developer would; capture its output as text."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT, env=env)  # fmt: skip


def one_line_error(r) -> str:
    """The one line the command wrote to stderr besides progress bars and Python warnings (and their source
    lines); fails if there is more, or a traceback."""
    lines, skip_next = [], False
    for ln in r.stderr.splitlines():
        if skip_next and ln.startswith(" "):
            skip_next = False
            continue
        skip_next = bool(re.match(r"^\S+:\d+: \w*Warning: ", ln))
        if ln.strip() and "%|" not in ln and not skip_next:
            lines.append(ln)
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    return lines[0]


ENV = dict(os.environ)
"""The environment of the worker processes (MUJOCO_GL=egl from tests/conftest.py)."""


def tune_args(storage: str, out: Path, *extra: str) -> list[str]:
    return [HELI, "tune", "--study", "s", "--storage", storage, "--frames", "300", "--eval-every", "300",
            "--out", str(out), *TUNE_TINY, *extra]  # fmt: skip


def _open_at_once(url: str, barrier) -> str:
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    barrier.wait()
    try:
        storage = make_storage(url)
        optuna.create_study(study_name="s", storage=storage, directions=["maximize", "minimize"],
                            load_if_exists=True)  # fmt: skip
        return "ok"
    except Exception as e:
        return f"{type(e).__name__}: {e}"


def open_storage_together(url: str, workers: int = 4) -> list[str]:
    """Open one fresh storage from `workers` processes released together: each one's outcome."""
    ctx = multiprocessing.get_context("fork")
    with ctx.Manager() as manager, ctx.Pool(workers) as pool:
        barrier = manager.Barrier(workers)
        return pool.starmap(_open_at_once, [(url, barrier)] * workers)


@contextlib.contextmanager
def small_disk(size: str, options: str = ""):
    """A tmpfs of `size` (mount's units, e.g. 600k), unmounted at the end whatever happens."""
    folder = Path(tempfile.mkdtemp(prefix="heli_full_"))
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}{options}", "tmpfs", str(folder)],
                           capture_output=True, text=True)  # fmt: skip
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        try:
            yield folder
        finally:
            subprocess.run(["umount", "-l", str(folder)], check=False)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def fill(disk: Path, room_bytes: int = 0) -> None:
    """Write a filler file until the disk is full, then give back room_bytes of it (tmpfs counts whole 4 KiB
    pages): a write of more than room_bytes then fails part-way, not at its first byte."""
    filler = disk / "filler"
    with contextlib.suppress(OSError), filler.open("wb") as f:
        while True:
            f.write(b"\0" * 4096)
            f.flush()
    if room_bytes:
        os.truncate(filler, max(0, filler.stat().st_size - room_bytes))


def signal_after_first_checkpoint(args: list[str], out, signum: int):
    """Start a training command in its own process group, wait for its first checkpoint in out (at most
    300 s), send signum to the whole group a second later, and return (the process, its stderr)."""
    import time

    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.time() + 300
    while not (out / "checkpoint.pt").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(proc.pid, signum)
    _, err = proc.communicate(timeout=300)
    return proc, err
