"""The replay buffer on disk: one regular file per checkpoint, as large as what the buffer holds.

The buffer itself is TorchRL's LazyTensorStorage in memory (agents.sac.sac.make_replay_buffer). A checkpoint
writes only its filled rows, with TorchRL's writer state (the round-robin cursor), to
`replay/replay_FRAMES.pt` (torch.save of plain tensors, read back with weights_only=True), written
atomically through heli_mj.files.atomic_file: so the file grows with what is stored (about 240 bytes per
frame for the helicopter's observation), a full disk raises ENOSPC as an ordinary OSError (no memory map
that could SIGBUS) and never leaves a partial file. The checkpoint records the file's name, size and
SHA-256; resuming checks both before loading and refuses a damaged or missing file.

`replay/written.json` records every replay file the training wrote (its name and SHA-256): pruning deletes
only a file of the training's own name whose content still has the recorded digest, never one a user put
in `replay/`, and the replay folder is refused where it is a symbolic link (agents.sac.trust).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import ReplayBuffer

from agents.errors import CheckpointError, UnsafePath
from agents.sac.io import sha256_file
from agents.sac.policy import read_checkpoint
from agents.sac.trust import NOFOLLOW
from heli_mj.files import as_write_error, atomic_file, write_json

REPLAY_FORMAT = "heli-mj-replay/1"
REPLAY_DIR = "replay"
"""The run folder's replay subfolder."""

WRITTEN_NAME = "written.json"
"""replay/'s record of the replay files the training wrote: {"files": {name: SHA-256 hex}}."""

REPLAY_FILE = re.compile(r"replay_\d{10}\.pt")
"""The names of the replay files the training writes (replay_name's), in replay/."""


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
    _replay_folder(run_dir)  # not a link
    doc = {"format": REPLAY_FORMAT, "rows": rows, "writer": replay_buffer.writer.state_dict(), "data": data}
    try:
        with atomic_file(path) as f:
            torch.save(doc, f)
    except RuntimeError as e:  # torch's zip writer reports a failed write (ENOSPC) as its own RuntimeError
        if isinstance(e.__context__, OSError):
            raise as_write_error(e.__context__, path) from None
        raise
    record = {"file": name, "bytes": path.stat().st_size, "sha256": sha256_file(path), "rows": rows}
    _note_written(run_dir, record)
    return record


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
    _note_written(run_dir, record)  # its digest was just checked: a run of before written.json prunes it too


def prune_replay(run_dir: str | Path, keep: str) -> None:
    """Remove the replay files the training wrote other than `keep` (a record's "file"): those written.json
    records, of replay_name's form, whose content still has the recorded SHA-256. Files a user put in
    replay/ (or changed) are left as they are.

    Raises:
        UnsafePath: replay/ is a symbolic link (nothing is deleted).
    """
    folder, keep_name = _replay_folder(run_dir), Path(keep).name
    written = _written(folder)
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | NOFOLLOW)
    try:
        for name, sha256 in written.items():
            if name != keep_name and REPLAY_FILE.fullmatch(name) and _sha256_at(fd, name) == sha256:
                os.unlink(name, dir_fd=fd)
    finally:
        os.close(fd)
    kept = {name: sha256 for name, sha256 in written.items() if name == keep_name}
    if kept != written:
        write_json(folder / WRITTEN_NAME, {"files": kept})


def _replay_folder(run_dir: str | Path) -> Path:
    """run_dir's replay folder, refused where it is a symbolic link."""
    folder = Path(run_dir) / REPLAY_DIR
    if folder.is_symlink():
        raise UnsafePath(f"{folder} is a symbolic link; refusing to write or delete through it (remove it)")
    return folder


def _written(folder: Path) -> dict[str, str]:
    """The replay files written.json records in folder (name -> SHA-256); {} where it is missing, a link or
    not what this module writes."""
    try:
        fd = os.open(folder / WRITTEN_NAME, os.O_RDONLY | NOFOLLOW)
        with os.fdopen(fd, "rb") as f:
            files = json.loads(f.read()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return {k: v for k, v in files.items() if isinstance(k, str) and isinstance(v, str)}


def _note_written(run_dir: str | Path, record: dict) -> None:
    """Add a replay file the training wrote (a checkpoint record) to written.json."""
    folder = _replay_folder(run_dir)
    written = _written(folder)
    name = Path(record["file"]).name
    if written.get(name) != record["sha256"]:
        write_json(folder / WRITTEN_NAME, {"files": {**written, name: record["sha256"]}})


def _sha256_at(folder_fd: int, name: str, chunk_bytes: int = 1 << 20) -> str | None:
    """The SHA-256 of the regular file `name` in the folder open as folder_fd (not following a link), or None
    where there is none."""
    try:
        fd = os.open(name, os.O_RDONLY | NOFOLLOW, dir_fd=folder_fd)
    except OSError:
        return None
    digest = hashlib.sha256()
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            return None
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()
