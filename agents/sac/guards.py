"""What stops a training run cleanly: a signal (Ctrl-C, SIGTERM) turned into a request honoured between
iterations, and a diverging run (NaN or infinite losses or weights) stopped before it writes anything."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import torch

from agents.errors import TrainingDiverged, TrainingInterrupted


class GracefulInterrupt:
    """Turns the first Ctrl-C (SIGINT) or SIGTERM (what `timeout`, `docker stop`, systemd and Slurm send) into a
    request the loop honours at the end of an iteration (a second one interrupts at once), so that a checkpoint
    is never written from a half-done update. `signum` is the signal that asked."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise TrainingInterrupted(self.signum)
        self.signum = signum

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def check_finite(loss: torch.nn.Module, metrics: dict, frames: int, checkpoint: Path) -> None:
    """Stop a diverging run (metrics: the train/ losses of its update phase; checkpoint: its checkpoint.pt, to
    say whether one is kept) before its weights are evaluated, checkpointed or flown: the last checkpoint (of
    finite weights, checked here each update phase) stays as it was.

    Raises:
        TrainingDiverged: a loss of the phase's last update, or a weight, is NaN or infinite.
    """
    bad = [
        k.removeprefix("train/")
        for k in ("train/loss_actor", "train/loss_qvalue")
        if not np.isfinite(metrics[k])
    ]
    if not bad and all(torch.isfinite(p).all() for p in loss.parameters()):
        return
    nan = any(np.isnan(metrics[f"train/{k}"]) for k in bad)
    what = (
        f"loss is {'NaN' if nan else 'infinite'} ({', '.join(bad)})" if bad else "a weight is NaN or infinite"
    )
    kept = "last good checkpoint kept" if checkpoint.is_file() else "no checkpoint was written yet"
    raise TrainingDiverged(f"training diverged at frame {frames:,}: {what}; {kept}")
