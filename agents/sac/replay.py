"""The replay buffer on disk: one regular file per checkpoint, as large as what the buffer holds.

The buffer itself is TorchRL's LazyTensorStorage in memory (agents.sac.sac.make_replay_buffer). A checkpoint
writes only its filled rows, with TorchRL's writer state (the round-robin cursor), to
`replay/replay_FRAMES.pt` (torch.save of plain tensors, read back with weights_only=True), written
atomically through heli_mj.files.atomic_file: so the file grows with what is stored (about 240 bytes per
frame for the helicopter's observation), a full disk raises ENOSPC as an ordinary OSError (no memory map
that could SIGBUS) and never leaves a partial file. The checkpoint records the file's name, size and
SHA-256; resuming checks both before loading and refuses a damaged or missing file.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import ReplayBuffer

from agents.errors import CheckpointError
from agents.sac.io import sha256_file
from agents.sac.policy import read_checkpoint
from heli_mj.files import as_write_error, atomic_file

REPLAY_FORMAT = "heli-mj-replay/1"
REPLAY_DIR = "replay"
"""The run folder's replay subfolder."""


def replay_name(frames: int) -> str:
    """The replay file of the checkpoint taken at `frames` frames, relative to the run folder."""
    return f"{REPLAY_DIR}/replay_{frames:010d}.pt"


def save_replay(replay_buffer: ReplayBuffer, run_dir: str | Path, frames: int) -> dict:
    """Write the buffer's filled rows and writer state; return the record the checkpoint keeps.

    Returns:
        {"file": path relative to run_dir, "bytes": size [B], "sha256": hex digest, "rows": stored frames}.

    Raises:
        WriteError: the write failed (a full disk, no permission); no file is left behind.
    """
    rows = len(replay_buffer)
    data = replay_buffer.storage[:rows].clone().to_dict() if rows else {}
    name = replay_name(frames)
    path = Path(run_dir) / name
    doc = {"format": REPLAY_FORMAT, "rows": rows, "writer": replay_buffer.writer.state_dict(), "data": data}
    try:
        with atomic_file(path) as f:
            torch.save(doc, f)
    except RuntimeError as e:  # torch's zip writer reports a failed write (ENOSPC) as its own RuntimeError
        if isinstance(e.__context__, OSError):
            raise as_write_error(e.__context__, path) from None
        raise
    return {"file": name, "bytes": path.stat().st_size, "sha256": sha256_file(path), "rows": rows}


def check_replay(run_dir: str | Path, record: dict) -> Path:
    """The replay file of a checkpoint record, after checking its size and SHA-256 against the record.

    Raises:
        CheckpointError: the file is missing, of another size, or its content changed.
    """
    path = Path(run_dir) / record["file"]
    if not path.is_file():
        raise CheckpointError(f"the replay buffer {path} that checkpoint.pt needs is missing; cannot resume")
    size = path.stat().st_size
    if size != record["bytes"]:
        raise CheckpointError(
            f"the replay buffer {path} is damaged ({size} bytes, checkpoint.pt recorded {record['bytes']}); "
            "cannot resume"
        )
    if sha256_file(path) != record["sha256"]:
        raise CheckpointError(
            f"the replay buffer {path} is damaged (its SHA-256 differs from checkpoint.pt's); cannot resume"
        )
    return path


def load_replay(replay_buffer: ReplayBuffer, run_dir: str | Path, record: dict) -> None:
    """Fill an empty buffer from a checkpoint's replay file (checked first), cursor included.

    Raises:
        CheckpointError: a missing, damaged or foreign file.
    """
    path = check_replay(run_dir, record)
    doc = read_checkpoint(path)
    if not isinstance(doc, dict) or doc.get("format") != REPLAY_FORMAT or doc.get("rows") != record["rows"]:
        raise CheckpointError(f"{path} is not the replay buffer checkpoint.pt recorded")
    if doc["rows"]:
        replay_buffer.extend(TensorDict(doc["data"], batch_size=[doc["rows"]]))
    replay_buffer.writer.load_state_dict(doc["writer"])


def prune_replay(run_dir: str | Path, keep: str) -> None:
    """Remove the replay files other than `keep` (a record's "file"), and temporaries a kill left."""
    folder = Path(run_dir) / REPLAY_DIR
    for path in folder.glob("*"):
        if path.is_file() and f"{REPLAY_DIR}/{path.name}" != keep:
            path.unlink(missing_ok=True)
