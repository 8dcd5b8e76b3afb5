"""The training checkpoint (`checkpoint.pt`) of a run folder: written with its SHA-256, read back only if it is
intact, whole and of the run its `config.json` describes (what `heli train --resume` and `--init-from` load).

Format TRAIN_FORMAT: the bytes of `torch.save(state)` (plain containers and tensors, read back with
`torch.load(weights_only=True)`), then a trailer `DIGEST_PREFIX` + the SHA-256 of those bytes as 64 hex
digits + newline. torch checks no CRC of its zip, so without the trailer a flipped byte would load silently.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from pathlib import Path

import torch

from agents.errors import CheckpointError
from agents.sac.config import TrainConfig, flag
from agents.sac.replay import check_replay, prune_replay, replay_name, save_replay
from heli_mj.files import write_atomic

TRAIN_FORMAT = "heli-mj-train/3"
"""Checkpoint format; 2 recorded the replay file (name, size, SHA-256) it goes with, 3 adds the digest trailer
and the frames of the next evaluation (counters["next_eval_frames"])."""
DIGEST_PREFIX = b"\nheli-mj-sha256:"
_TRAILER_BYTES = len(DIGEST_PREFIX) + 64 + 1

RESUME_MAY_CHANGE = ("frames", "threads", "stop_on_success", "stop_settle")
"""The settings `heli train --resume` may change: the new total of frames, torch's threads (how fast, not what
it computes) and when to stop (a run that stopped at its first 27/27 trains on with --no-stop-on-success);
every other setting would be a different run, and is refused."""
COUNTERS = ("frames", "iteration", "updates")
"""The integer counters every checkpoint holds (and wall_s, the run's clock [s])."""


def encode_checkpoint(state: dict) -> bytes:
    """The bytes of checkpoint.pt for a state: torch.save's, then the digest trailer."""
    buf = io.BytesIO()
    torch.save(state, buf)
    body = buf.getvalue()
    return body + DIGEST_PREFIX + hashlib.sha256(body).hexdigest().encode() + b"\n"


def read_train_checkpoint(path: str | Path) -> dict:
    """The state of a checkpoint file, after checking its digest trailer.

    Raises:
        CheckpointError: missing, damaged (a changed or cut byte) or not a checkpoint of this version.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint at {path}") from None
    except OSError as e:
        raise CheckpointError(f"cannot read checkpoint {path}: {e.strerror}") from None
    body, trailer = data[:-_TRAILER_BYTES], data[-_TRAILER_BYTES:]
    if not trailer.startswith(DIGEST_PREFIX):
        raise CheckpointError(
            f"cannot read checkpoint {path}: damaged, or written by another heli-mj version (no SHA-256 trailer; "
            f"this one reads {TRAIN_FORMAT}); cannot resume"
        )
    if hashlib.sha256(body).hexdigest().encode() != trailer[len(DIGEST_PREFIX) : -1]:
        raise CheckpointError(
            f"{path} is damaged (its SHA-256 differs from the one it records); cannot resume"
        )
    try:
        state = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(
            f"cannot read checkpoint {path}: not a torch file ({type(e).__name__})"
        ) from None
    _check_state(path, state)
    return state


def _check_state(path: Path, state: object) -> None:
    """The parts of a checkpoint's state the run reads, each of its kind (CheckpointError naming the first
    that is not)."""
    if not isinstance(state, dict) or state.get("format") != TRAIN_FORMAT:
        raise CheckpointError(f"{path} is not a heli train checkpoint of this version ({TRAIN_FORMAT})")
    for key in ("config", "loss", "optimizer", "counters", "best", "replay"):
        if not isinstance(state.get(key), dict):
            raise CheckpointError(f"{path}: its {key} is missing or malformed; cannot resume")
    counters = state["counters"]
    for key in COUNTERS:
        value = counters.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise CheckpointError(
                f"{path}: counter {key} is missing or not a count ({value!r}); cannot resume"
            )
    wall_s = counters.get("wall_s")
    if isinstance(wall_s, bool) or not isinstance(wall_s, int | float) or not 0 <= wall_s < math.inf:
        raise CheckpointError(f"{path}: counter wall_s is missing or not a time ({wall_s!r}); cannot resume")
    record = state["replay"]
    if record.get("file") != replay_name(counters["frames"]) or not isinstance(record.get("bytes"), int):
        raise CheckpointError(
            f"{path}: its replay record is malformed ({record.get('file')!r}); cannot resume"
        )
    if not isinstance(state.get("torch_rng"), torch.Tensor) or state["torch_rng"].dtype != torch.uint8:
        raise CheckpointError(f"{path}: its torch_rng is missing or malformed; cannot resume")


def save_checkpoint(out: Path, state: dict, replay_buffer, previous: dict | None) -> dict:
    """Write the replay file, then checkpoint.pt that records it (both atomic), then drop older replay files.

    A failure at any point (a full disk) leaves the previous checkpoint and its replay file as they were.
    Returns the replay record now in checkpoint.pt.
    """
    frames = state["counters"]["frames"]
    record = previous
    if previous is None or previous["file"] != replay_name(frames):
        record = save_replay(replay_buffer, out, frames)
    try:
        write_atomic(
            out / "checkpoint.pt", encode_checkpoint({**state, "format": TRAIN_FORMAT, "replay": record})
        )
    except BaseException:
        if record is not previous:
            (out / record["file"]).unlink(missing_ok=True)
        raise
    prune_replay(out, keep=record["file"])
    return record


def config_differences(saved: dict, written: dict) -> list[str]:
    """The settings (as flags, with both values) in which config.json differs from the checkpoint's config,
    but for RESUME_MAY_CHANGE."""
    saved, written = json.loads(json.dumps(saved)), json.loads(json.dumps(written))  # tuples as lists
    return [
        f"{flag(k)} ({written.get(k, 'missing')!r} there, {saved.get(k, 'missing')!r} in checkpoint.pt)"
        for k in sorted(set(saved) | set(written))
        if k not in RESUME_MAY_CHANGE and saved.get(k) != written.get(k)
    ]


def _read_config(run_dir: Path) -> tuple[dict, TrainConfig]:
    """config.json of a run folder: its document and the config it makes (CheckpointError in one line)."""
    path = run_dir / "config.json"
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict):
            raise TypeError(f"a JSON object is needed, got {type(doc).__name__}")
        return doc, TrainConfig.from_json(doc)
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise CheckpointError(f"{run_dir} is not a heli train run folder ({path.name}: {e})") from None


def load_run(run_dir: Path, with_replay: bool = True) -> tuple[TrainConfig, dict]:
    """The config and training checkpoint of a run folder (for --resume): config.json must describe the run
    the checkpoint saved (but for RESUME_MAY_CHANGE, which config.json's values set) and fit in this machine's
    memory; the replay file is checked unless not `with_replay` (a warm start takes the networks only, and
    neither the memory nor config.json's agreement matters to it).

    Raises:
        CheckpointError: not a run folder, a damaged or edited checkpoint or config, or a missing or damaged
            replay buffer.
        ValueError: the replay buffer and networks would not fit in memory (agents.sac.preflight).
    """
    from agents.sac.preflight import check_memory

    run_dir = Path(run_dir)
    doc, cfg = _read_config(run_dir)
    if with_replay:
        check_memory(cfg)
    state = read_train_checkpoint(run_dir / "checkpoint.pt")
    differ = config_differences(state["config"], doc)
    if with_replay and differ:
        raise CheckpointError(
            f"{run_dir / 'config.json'} differs from the run checkpoint.pt saved in {'; '.join(differ)}: --resume "
            "may change only --frames, --threads and the stop flags; restore it, or start a new run with --init-from"
        )
    if with_replay:
        check_replay(run_dir, state["replay"])
    return cfg, state


def network_mismatch(ours: dict, theirs: dict) -> str | None:
    """The first parameter (name) in which two state dicts differ in name or shape, or None."""
    shape = {k: tuple(getattr(v, "shape", ())) for k, v in theirs.items()}
    differ = sorted(set(shape) ^ set(ours)) + [
        k for k in ours if k in shape and shape[k] != tuple(ours[k].shape)
    ]
    return differ[0] if differ else None


def warm_start(loss, run_dir: Path) -> None:
    """Load the networks and temperature of run_dir's checkpoint into loss (--init-from).

    Raises:
        CheckpointError: not a run folder, or networks of other sizes (observations, actions, layers).
    """
    _, state = load_run(run_dir, with_replay=False)
    first = network_mismatch(loss.state_dict(), state["loss"])
    if first is not None:
        raise CheckpointError(
            f"--init-from {run_dir}: its networks do not fit this run's (observations, actions or layer sizes "
            f"differ, first at {first})"
        )
    loss.load_state_dict(state["loss"])
