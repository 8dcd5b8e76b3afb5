"""The logs of a run folder: returns.csv, evals.jsonl and TorchRL's CSV scalars under log/.

All three are appended to as training goes, so a run killed mid-write can leave a torn last line, and
rows logged after the last checkpoint that a resumed run would log again. `cut_back` rewrites each to
what the checkpoint covers; `read_returns` reads returns.csv for the training curve.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from heli_mj.files import write_atomic

RETURNS_COLUMNS = ("iteration", "frames", "episodes", "mean_return", "std_return", "min_return", "max_return")
"""returns.csv's columns: collection iteration, frames so far, episodes finished in it, and their return
statistics (training reward, divided by the reward scale)."""
RETURNS_HEADER = ",".join(RETURNS_COLUMNS) + "\n"


def returns_row(iteration: int, frames: int, returns) -> str:
    """One returns.csv line for the episode returns (a 1-D tensor) finished in an iteration."""
    return (
        f"{iteration},{frames},{len(returns)},{returns.mean():.4f},{returns.std(unbiased=False):.4f},"
        f"{returns.min():.4f},{returns.max():.4f}\n"
    )


def _parse_returns(line: str) -> dict | None:
    fields = line.split(",")
    if len(fields) != len(RETURNS_COLUMNS):
        return None
    try:
        row = dict(zip(RETURNS_COLUMNS, map(float, fields), strict=True))
    except ValueError:
        return None
    if not all(math.isfinite(v) for v in row.values()):
        return None
    return row


def _lines(path: Path) -> tuple[list[str], bool]:
    """The lines of a text file, and whether the last one is complete (ends with a newline)."""
    text = path.read_text(errors="replace")
    return text.splitlines(), text.endswith("\n") or not text


def read_returns(path: str | Path) -> list[dict]:
    """The rows of a returns.csv as dicts of floats.

    A last line without its newline (a run being written or killed mid-line) is left out.

    Raises:
        ValueError: a wrong header or a malformed complete row, naming the file and line.
    """
    path = Path(path)
    lines, complete = _lines(path)
    if not complete:
        lines = lines[:-1]
    if not lines or lines[0].strip() != RETURNS_HEADER.strip():
        raise ValueError(
            f"{path} is not a heli train returns.csv (expected the header {RETURNS_HEADER.strip()})"
        )
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        row = _parse_returns(line)
        if row is None:
            raise ValueError(
                f"{path} line {number}: expected {len(RETURNS_COLUMNS)} numbers "
                f"({','.join(RETURNS_COLUMNS)}), got {line!r}"
            )
        rows.append(row)
    return rows


def read_evals(run_dir: str | Path) -> list[dict]:
    """A run's evals.jsonl rows ({"frames", "wall_s", "summary"}), a torn last line skipped; [] without one."""
    path = Path(run_dir) / "evals.jsonl"
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "frames" in row and "summary" in row:
            rows.append(row)
    return rows


def _eval_frames(line: str) -> float | None:
    try:
        doc = json.loads(line)
        return (
            float(doc["frames"]) if isinstance(doc, dict) and isinstance(doc.get("summary"), dict) else None
        )
    except (ValueError, KeyError, TypeError):
        return None


def _scalar_step(line: str) -> float | None:
    step, sep, value = line.partition(",")
    try:
        return float(step) if sep and math.isfinite(float(value)) else None
    except ValueError:
        return None


def _keep(path: Path, frames_of, frames: int, header: bool = False) -> None:
    """Rewrite path (atomically) with the lines whose frames_of(line) is at most `frames`; lines that do not
    parse (a torn last line) are dropped. Untouched when nothing changes."""
    lines, complete = _lines(path)
    head, body = (lines[:1], lines[1:]) if header else ([], lines)
    kept = [ln for ln in body if (f := frames_of(ln)) is not None and f <= frames]
    if kept == body and complete:
        return
    write_atomic(path, "".join(f"{ln}\n" for ln in head + kept).encode())


def cut_back(run_dir: str | Path, frames: int) -> None:
    """Cut returns.csv, evals.jsonl and TorchRL's CSV scalars (log/**/*.csv, step = frames) back to the rows
    of the first `frames` frames, the frames of the checkpoint a run resumes from."""
    run = Path(run_dir)
    if (run / "returns.csv").is_file():
        _keep(run / "returns.csv", lambda ln: (r := _parse_returns(ln)) and r["frames"], frames, header=True)
    if (run / "evals.jsonl").is_file():
        _keep(run / "evals.jsonl", _eval_frames, frames)
    for csv in sorted((run / "log").rglob("*.csv")):
        _keep(csv, _scalar_step, frames)
