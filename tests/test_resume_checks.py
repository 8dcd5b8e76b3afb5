"""Resume checks what it loads: the replay file against its size and SHA-256 in the checkpoint, the logs cut
back to the checkpoint's frames (torn lines too), and a refused resume changes nothing. The replay folder
grows with the frames stored, not with the buffer's capacity."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from helpers import TRAIN_TINY as TINY
from helpers import heli, one_line_error, run_heli

from agents.sac.logs import RETURNS_HEADER
from agents.sac.replay import WRITTEN_NAME

FRAMES_PER_BATCH = 100  # TINY's


def snapshot(run: Path) -> dict:
    return {p.relative_to(run): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


def replay_file(run: Path) -> Path:
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    return run / state["replay"]["file"]


def test_replay_folder_grows_with_the_frames_stored(run):
    """Issue 13: not a full-capacity buffer (1,000,000 frames) on disk but what 600 and then 1,200 frames take."""
    files = [p for p in (run / "replay").iterdir() if p.name != WRITTEN_NAME]
    assert files == [replay_file(run)]  # one file: the checkpoint's (beside the record of what was written)
    size_600 = files[0].stat().st_size
    assert 600 * 100 < size_600 < 600 * 1000  # about 270 B per frame, 16-float observations
    r = run_heli("train", "--resume", str(run), "--frames", "1200")
    assert r.returncode == 0, r.stderr[-2000:]
    files = [p for p in (run / "replay").iterdir() if p.name != WRITTEN_NAME]
    assert files == [replay_file(run)]  # the 600-frame file was replaced, not kept beside it
    assert files[0].stat().st_size == pytest.approx(2 * size_600, rel=0.05)


@pytest.mark.parametrize(
    "damage, message",
    [
        ("truncate", "is damaged ("),
        ("flip", "is damaged (its SHA-256 differs"),
        ("delete", "is missing"),
    ],
)
def test_damaged_replay_buffer_is_refused_in_one_line(run, damage, message):
    path = replay_file(run)
    data = path.read_bytes()
    if damage == "truncate":  # a disk that filled mid-write, a copy cut short
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":  # same size, one byte changed
        path.write_bytes(data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:])
    else:
        path.unlink()
    before = snapshot(run)
    r = run_heli("train", "--resume", str(run), "--frames", "900")
    assert r.returncode == 2
    line = one_line_error(r)
    assert line.startswith("heli train: error: ") and message in line and "cannot resume" in line
    assert snapshot(run) == before  # config.json, checkpoint, logs: untouched


@pytest.mark.parametrize("frames", ["300", "600"])
def test_rejected_resume_does_not_rewrite_the_config(run, frames):
    before = snapshot(run)
    r = run_heli("train", "--resume", str(run), "--frames", frames)
    assert r.returncode == 2
    assert "already has 600 frames" in one_line_error(r)
    assert snapshot(run) == before


def test_resume_cuts_every_log_back_to_the_checkpoint(run):
    """A run killed after its checkpoint at 600 frames: rows logged after it, and torn last lines."""
    with (run / "returns.csv").open("a") as f:
        f.write("7,700,1,1.0,0.0,1.0,1.0\n8,800,1,1.")  # a row after the checkpoint, then a torn one
    with (run / "evals.jsonl").open("a") as f:
        f.write('{"frames": 700, "wall_s": 1.0, "summary": {}}\n{"frames": 8')
    scalars = sorted((run / "log").rglob("*.csv"))
    assert scalars
    for csv in scalars:
        with csv.open("a") as f:
            f.write("700,123.0\n80")
    # the temporary files of writes a SIGKILL cut short (atomic_file's, whose rename never came)
    stale = [run / ".checkpoint.pt.k1ll3d0.tmp", run / "replay" / ".frames.bin.x7y8z9.tmp"]
    for p in stale:
        p.parent.mkdir(exist_ok=True)
        p.write_bytes(b"half")
    r = run_heli("train", "--resume", str(run), "--frames", "900")
    assert r.returncode == 0, r.stderr[-2000:]
    assert not any(p.exists() for p in stale) and not list(run.rglob("*.tmp"))
    lines = (run / "returns.csv").read_text().splitlines()
    assert lines[0] == RETURNS_HEADER.strip()
    assert "7,700,1,1.0,0.0,1.0,1.0" not in lines and all(len(row.split(",")) == 7 for row in lines)
    frames = [int(row.split(",")[1]) for row in lines[1:]]
    assert frames == sorted(set(frames)) and max(frames) == 900
    evals = [line for line in (run / "evals.jsonl").read_text().splitlines()]
    assert [int(e.split('"frames": ')[1].split(",")[0]) for e in evals] == [300, 600, 900]
    for csv in scalars:
        steps = [int(line.split(",")[0]) for line in csv.read_text().splitlines()]
        assert steps == sorted(set(steps)), csv  # each step once: the resumed run's rows, not the dead one's
        assert max(steps) == 900, csv
        assert all(float(line.split(",")[1]) != 123.0 for line in csv.read_text().splitlines())


def test_resumed_buffer_holds_the_checkpoint_frames(run):
    from agents.sac.checkpoint import load_run
    from agents.sac.config import TrainConfig
    from agents.sac.replay import load_replay
    from agents.sac.sac import make_replay_buffer

    cfg, state = load_run(run)
    buffer = make_replay_buffer(TrainConfig.from_json(state["config"]))
    load_replay(buffer, run, state["replay"])
    assert len(buffer) == 600 == cfg.frames
    assert buffer.writer.state_dict()["_cursor"] == 600
    assert torch.isfinite(buffer.storage[:600]["observation"]).all()
    assert buffer.storage[:600]["observation"].abs().sum(-1).gt(0).all()  # not zeros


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


@pytest.mark.parametrize(
    "extra, named",
    [(["--preset", "paper", "--lr", "0.5", "--task", "track"], "--preset, --task, --lr"),
     (["--out", "elsewhere"], "--out"), (["--seed", "3", "--envs", "2"], "--seed, --envs")],
)  # fmt: skip
def test_resume_refuses_the_flags_it_cannot_apply_in_one_line(capsys, tmp_path, extra, named):
    """--resume DIR --preset paper --lr 0.5 --task track used to exit 0 and ignore all three."""
    rc, lines, _ = heli(capsys, "train", "--resume", str(tmp_path), *extra)
    assert rc == 2 and len(lines) == 1
    assert lines[0] == (f"heli train: error: --resume continues the run as it was set up: {named} cannot change "
                        "(only --frames, --threads, --stop-on-success and --stop-settle may); start a new run with --out, "
                        "or --init-from it")  # fmt: skip


def test_policy_best_is_the_checkpoints_best_after_a_kill_between_them(run):
    """A SIGKILL after the checkpoint that records a new best, before policy_best.pt was written, left a
    policy_best.pt that was not the best the run (and its summary.json) reported; --resume writes it anew."""
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    stale = torch.load(run / "policy_last.pt", weights_only=True)
    stale["actor"] = {k: torch.zeros_like(v) for k, v in stale["actor"].items()}  # what the kill left
    torch.save(stale, run / "policy_best.pt")
    r = run_heli("train", "--resume", str(run), "--frames", "700")
    assert r.returncode == 0, r.stderr[-2000:]
    best = torch.load(run / "policy_best.pt", weights_only=True)["actor"]
    final = torch.load(run / "checkpoint.pt", weights_only=True)
    assert final["best"]["frames"] == state["best"]["frames"]  # no better evaluation came: the same best
    assert all(torch.equal(best[k], final["best_actor"][k]) for k in final["best_actor"])
    assert any(v.abs().sum() > 0 for v in best.values())
