"""Issue 41 items 12 and 13: SIGTERM (what `timeout`, `docker stop`, systemd and Slurm send) saves as Ctrl-C
does and exits 143 without leaking semaphores; a diverging run stops in one line with its last good
checkpoint kept."""

from __future__ import annotations

import signal

import torch
from helpers import HELI, one_line_error, run_heli, signal_after_first_checkpoint
from helpers import TRAIN_TINY as TINY

from agents.sac.checkpoint import load_run


def test_sigterm_saves_a_checkpoint_and_exits_143(tmp_path):
    """It used to kill `heli train` without the save, the evaluation worker with it, and leak semaphores."""
    out = tmp_path / "run"
    args = [HELI, "train", "--frames", "100000", "--eval-every", "300", "--out", str(out), *TINY,
            "--eval-workers", "1"]  # fmt: skip
    proc, err = signal_after_first_checkpoint(
        args, out, signal.SIGTERM
    )  # as systemd sends it: to the evaluation worker too
    assert proc.returncode == 143, err[-2000:]
    lines = [ln for ln in err.splitlines() if ln.strip() and "%|" not in ln and "GLFWError" not in ln
             and "warnings.warn(message, GLFWError)" not in ln]  # fmt: skip
    assert lines == [
        f"heli train: stopped by SIGTERM; the last checkpoint is in {out} (continue with --resume {out})"
    ]
    assert "leaked semaphore" not in err and "Traceback" not in err
    _, state = load_run(out)  # whole, digest and replay file checked
    assert 300 <= state["counters"]["frames"] < 100_000


def test_a_diverging_run_stops_in_one_line_and_keeps_its_last_good_checkpoint(tmp_path):
    """--lr 1e30: 32 lines of [nan nan nan nan] and no checkpoint. The first checkpoint comes at 100 frames,
    the first update phase (NaN) at 200."""
    out = tmp_path / "run"
    r = run_heli("train", "--frames", "1000", "--eval-every", "100", "--lr", "1e30", "--out", str(out), *TINY)
    assert r.returncode == 1
    assert one_line_error(r) == (
        "heli train: error: training diverged at frame 200: loss is NaN (loss_actor, loss_qvalue); "
        "last good checkpoint kept"
    )
    _, state = load_run(out)
    assert state["counters"]["frames"] == 100
    assert all(torch.isfinite(v).all() for v in state["loss"].values() if v.is_floating_point())
