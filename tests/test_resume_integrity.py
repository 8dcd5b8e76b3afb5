"""Issue 41 (items 5-7) and 47: --resume restores exactly what was saved. checkpoint.pt carries a SHA-256
checked on load; its config is compared with config.json; hand-edited configs and checkpoints are one line;
the memory check runs on resume; the evaluation a kill cut short is flown again; a run that stopped on
success trains on with --no-stop-on-success; --print-config prints what a run writes."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from helpers import ENV, ROOT, one_line_error, run_heli
from helpers import TRAIN_TINY as TINY

from agents.errors import CheckpointError
from agents.sac.checkpoint import encode_checkpoint, read_train_checkpoint


def snapshot(run: Path) -> dict:
    """Every file of the run folder but its lock (which holds the pid of the last process that took it)."""
    return {
        p.relative_to(run): p.read_bytes()
        for p in sorted(run.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


@pytest.fixture(scope="module")
def run_600(tmp_path_factory) -> Path:
    """A finished tiny run of 600 frames (checkpoints at 300 and 600)."""
    out = tmp_path_factory.mktemp("trained") / "run"
    r = run_heli("train", "--frames", "600", "--eval-every", "300", "--out", str(out), *TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.fixture
def run(run_600, tmp_path) -> Path:
    return Path(shutil.copytree(run_600, tmp_path / "run"))


def refused(run: Path, *extra: str) -> str:
    """The one line of a refused `heli train --resume run --frames 900`, after checking nothing changed."""
    before = snapshot(run)
    r = run_heli("train", "--resume", str(run), "--frames", "900", *extra)
    assert r.returncode == 2, r.stderr[-2000:]
    assert snapshot(run) == before
    line = one_line_error(r)
    assert line.startswith("heli train: error: ")
    return line


def edit_state(run: Path, edit) -> None:
    """Change checkpoint.pt as a deliberate user would (its digest written again)."""
    state = read_train_checkpoint(run / "checkpoint.pt")
    edit(state)
    (run / "checkpoint.pt").write_bytes(encode_checkpoint(state))


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9, -3])
def test_a_flipped_checkpoint_byte_is_refused_in_one_line(run, where):
    """Issue 41 item 6: torch checks no CRC; a byte flipped anywhere in checkpoint.pt used to load."""
    path = run / "checkpoint.pt"
    data = bytearray(path.read_bytes())
    i = int(len(data) * where) if where > 0 else len(data) + where
    data[i] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="damaged"):
        read_train_checkpoint(path)
    line = refused(run)
    assert "checkpoint.pt is damaged" in line and "cannot resume" in line


@pytest.mark.parametrize(
    "config, message",
    [
        ("[1, 2]", "config.json: a JSON object is needed, got list"),
        ("null", "config.json: a JSON object is needed, got NoneType"),
        ("{", "config.json: Expecting property name"),
    ],
)
def test_a_config_json_that_is_not_a_config_is_one_line(run, config, message):
    (run / "config.json").write_text(config)
    assert message in refused(run)


@pytest.mark.parametrize(
    "field, value, named",
    [
        ("envs", 2, "--envs (2 there, 1 in checkpoint.pt)"),
        ("seed", 5, "--seed (5 there, 0 in checkpoint.pt)"),
        ("frames_per_batch", 50, "--frames-per-batch (50 there, 100 in checkpoint.pt)"),
        ("actor_hidden", [32, 32], "--actor-hidden ([32, 32] there, [16, 16] in checkpoint.pt)"),
    ],
)
def test_an_edited_config_json_is_named_and_refused(run, field, value, named):
    """Issue 41 item 7: envs, seed and frames_per_batch changed silently; another network size was a 46-line
    TensorDict dump."""
    doc = json.loads((run / "config.json").read_text())
    doc[field] = value
    (run / "config.json").write_text(json.dumps(doc))
    line = refused(run)
    assert "config.json differs from the run checkpoint.pt saved in " in line and named in line


def test_a_config_json_buffer_of_a_terabyte_is_refused_by_the_memory_check(run):
    """Issue 41 item 7: buffer_size 10**12 in config.json tried to allocate 8 TB (no memory check on resume)."""
    doc = json.loads((run / "config.json").read_text())
    doc["buffer_size"] = 10**12
    (run / "config.json").write_text(json.dumps(doc))
    line = refused(run)
    assert "--buffer-size 1,000,000,000,000" in line and "GiB of memory" in line


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s["counters"].pop("frames"), "counter frames is missing or not a count (None)"),
        (lambda s: s["counters"].update(iteration=-1), "counter iteration is missing or not a count (-1)"),
        (lambda s: s.pop("optimizer"), "its optimizer is missing or malformed"),
        (lambda s: s["replay"].update(file="../../elsewhere.pt"), "its replay record is malformed"),
    ],
)
def test_an_edited_checkpoint_is_one_line(run, edit, message):
    """Missing counters used to be a KeyError traceback."""
    edit_state(run, edit)
    assert message in refused(run)


def test_a_checkpoint_of_another_network_size_is_one_line(run):
    """config.json and the checkpoint's config both name 32x32 layers; its weights are 16x16."""
    doc = json.loads((run / "config.json").read_text())
    doc["actor_hidden"] = [32, 32]
    (run / "config.json").write_text(json.dumps(doc))
    edit_state(run, lambda s: s["config"].update(actor_hidden=[32, 32]))
    line = refused(run)
    assert "its networks do not fit its config (layer sizes differ, first at actor" in line


@pytest.mark.parametrize("threads", ["-1", "100000"])
def test_resume_with_threads_out_of_bounds_is_one_line(run, threads):
    """Issue 41 item 8: `--threads -1` on resume was a traceback."""
    line = refused(run, "--threads", threads)
    assert "--threads must be" in line


def test_print_config_is_the_config_a_run_writes(run_600, tmp_path):
    """Issue 47: the resolved configuration, then exit (no folder made); on --resume, with its changes."""
    out = tmp_path / "never"
    r = run_heli(
        "train", "--print-config", "--frames", "600", "--eval-every", "300", "--out", str(out), *TINY
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout == (run_600 / "config.json").read_text() and not out.exists()
    r = run_heli("train", "--print-config", "--resume", str(run_600), "--frames", "900")
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout) == {**json.loads((run_600 / "config.json").read_text()), "frames": 900}


def test_a_run_that_stopped_on_success_trains_on(run):
    """Issue 47: a run that stopped at its first 27/27 (--stop-on-success) says so in one line, and trains on
    with --no-stop-on-success (which --resume used to refuse)."""
    first = {"frames": 600, "wall_s": 1.0, "summary": {"success": 27, "total": 27}}

    def stopped(state):
        state["config"].update(stop_on_success=True, frames=3000)
        state["first_success"] = first

    edit_state(run, stopped)
    doc = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**doc, "stop_on_success": True, "frames": 3000}))
    r = run_heli("train", "--resume", str(run))
    assert r.returncode == 2
    assert one_line_error(r) == (
        f"heli train: error: the run in {run} stopped on success (--stop-on-success: 27/27 at 600 frames); "
        f"train on with --resume {run} --no-stop-on-success"
    )
    r = run_heli("train", "--resume", str(run), "--no-stop-on-success", "--frames", "900")
    assert r.returncode == 0, r.stderr[-2000:]
    state = read_train_checkpoint(run / "checkpoint.pt")
    assert state["counters"]["frames"] == 900 and state["config"]["stop_on_success"] is False
    assert json.loads((run / "config.json").read_text())["stop_on_success"] is False


KILLER = textwrap.dedent(
    """
    import os, signal, sys, time
    import agents.sac.evaluator as evaluator

    calls, real = [0], evaluator.Evaluations.start

    def start(self, *args, **kwargs):  # the second evaluation: SIGKILL while its worker flies it
        calls[0] += 1
        future = real(self, *args, **kwargs)
        if calls[0] == 2:
            time.sleep(0.3)
            os.kill(os.getpid(), signal.SIGKILL)
        return future

    evaluator.Evaluations.start = start
    if __name__ == "__main__":  # the spawned worker imports this file too
        from heli.cli import main

        sys.exit(main(sys.argv[1:]))
    """
)


def test_an_evaluation_a_kill_cut_short_is_flown_again_on_resume(tmp_path):
    """Issue 41 item 5: with an evaluation every collection (as `minute`), the checkpoint at frames F is written
    before the evaluation of F's weights starts; a SIGKILL during it, then --resume, left F out of evals.jsonl
    for good."""
    out, killer = tmp_path / "run", tmp_path / "killer.py"
    killer.write_text(KILLER)
    args = [
        "train",
        "--frames",
        "400",
        "--eval-every",
        "100",
        "--out",
        str(out),
        *TINY,
        "--eval-workers",
        "1",
    ]
    r = subprocess.run([sys.executable, str(killer), *args], capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env=ENV)  # fmt: skip
    assert r.returncode == -9, r.stderr[-2000:]
    frames = [json.loads(line)["frames"] for line in (out / "evals.jsonl").read_text().splitlines()]
    assert frames == [100]  # the evaluation of 200 was running
    r = run_heli("train", "--resume", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    frames = [json.loads(line)["frames"] for line in (out / "evals.jsonl").read_text().splitlines()]
    assert frames == [100, 200, 300, 400]
