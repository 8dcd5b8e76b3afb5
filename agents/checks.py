"""Checks of the values a user hands in (command-line flags, config fields, output paths).

Each check raises ValueError with one line that names the bad value, so the CLI can print it as it is.
The argparse types in heli/args.py and TrainConfig's own validation (agents/sac/config.py) both call these,
so each rule lives here once.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

SEEDS_PER_BASE = 1000
"""Seed stride of the 27-start evaluation: start i of base seed s is seeded s * SEEDS_PER_BASE + i."""
MAX_SEED = (2**32 - 1 - 26) // SEEDS_PER_BASE
"""Largest base seed [-]: numpy's RandomState takes 0 .. 2**32 - 1 and the evaluation seeds start i (0..26)
with seed * 1000 + i, so a base seed above 4,294,967 would overflow on the last starts."""
MAX_SEEDS = 100
"""Most base seeds one many-seed evaluation flies (each adds 27 helicopters to the batch; `heli robust` 27 per
airframe)."""

HEARTBEAT_MAX_S = 86_400
"""The longest interval between a tuning worker's heartbeats [s] (a day; `heli tune --heartbeat`): Optuna's
heartbeat thread waits that long, which must fit threading.TIMEOUT_MAX, and a dead worker's trial is retried
only after three of them."""


def check_seed(seed: int, name: str = "--seed") -> int:
    """A base seed in 0 .. MAX_SEED."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{name} must be an integer in 0..{MAX_SEED}, got {seed!r}")
    return seed


def parse_seeds(text: str, name: str = "--seeds") -> list[int]:
    """Base seeds from "A-B" (A to B inclusive), "A,B,C" (these) or "N" (the one seed N; a count of seeds is
    `count_seeds`'s, --num-seeds); each in 0 .. MAX_SEED, at most MAX_SEEDS of them, none twice."""
    text = str(text).strip()
    try:
        if "," in text:
            seeds = [int(v) for v in text.split(",")]
        elif "-" in text.lstrip("-"):
            low, high = (int(v) for v in text.split("-", 1))
            seeds = range(low, high + 1)
        else:
            seeds = [int(text)]
    except ValueError:
        seeds = None
    if isinstance(seeds, range):  # sized before it is listed: "0-99999999" is refused, not built
        seeds = list(seeds) if 0 < len(seeds) <= MAX_SEEDS else None
    if not seeds or len(set(seeds)) != len(seeds) or len(seeds) > MAX_SEEDS:
        raise ValueError(
            f"{name} must be a range A-B, a list A,B,C or one seed N ({MAX_SEEDS} distinct seeds at most; "
            f"a count is --num-seeds N), got {text!r}"
        )
    for seed in seeds:
        check_seed(seed, f"{name}: each seed")
    return seeds


def count_seeds(text: str, name: str = "--num-seeds") -> list[int]:
    """The base seeds 0 .. N-1 from a count "N" in 1 .. MAX_SEEDS."""
    try:
        count = int(str(text).strip())
    except ValueError:
        count = 0
    if not 1 <= count <= MAX_SEEDS:
        raise ValueError(f"{name} must be a count of seeds in 1..{MAX_SEEDS}, got {text!r}")
    return list(range(count))


def seeds_text(seeds: list[int]) -> str:
    """Seeds as the flags write them: "0-9" for a run of consecutive seeds, else "3,5,8"."""
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def check_int(value: int, name: str, minimum: int) -> int:
    """An integer >= minimum."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return value


def check_float(value: float, name: str, low: float, high: float = math.inf, low_open: bool = True) -> float:
    """A finite number in (low, high] (or [low, high] with low_open=False)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    inside = (v > low if low_open else v >= low) and v <= high
    if not (math.isfinite(v) and inside):
        if high == math.inf:
            where = "" if low == -math.inf else f" {'>' if low_open else '>='} {low:g}"
        else:
            where = f" in {'(' if low_open else '['}{low:g}, {high:g}]"
        raise ValueError(f"{name} must be a finite number{where}, got {value!r}")
    return v


def check_duration(duration_s: float, name: str = "--duration") -> float:
    """An episode length in (0, MAX_DURATION_S] seconds (heli_mj.rules's rule, which the environments apply to
    their time limit)."""
    from heli_mj.rules import checked_time_limit  # not at the top: heli's parsers import this module

    return checked_time_limit(duration_s, name)


def _nearest_existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists():
        path = path.parent
    return path


def _writable_dir(folder: Path, name: str, target: Path) -> None:
    if not folder.is_dir():
        raise ValueError(f"{name} {target}: cannot write in {folder}: not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{name} {target}: cannot write in {folder} (permission denied or read-only)")


def _check_name_lengths(p: Path, name: str) -> None:
    """Each component of p fits the file system's name limit (atomic writes add about 16 characters)."""
    try:  # asked of the root or the current folder: a too long name cannot even be looked at (ENAMETOOLONG)
        limit = os.pathconf(p.anchor or ".", "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # no pathconf (Windows): the usual limit
        limit = 255
    for part in p.parts:
        if len(part) + 16 > limit:
            raise ValueError(f"{name + ': ' if name else ''}the name {part[:40]}... is {len(part)} characters; this file system takes "
                             f"at most {limit - 16} here")  # fmt: skip


def check_output_file(path: str | os.PathLike, name: str = "--out") -> Path:
    """A file path that can be written: not a folder, inside a folder that exists or can be made.

    Nothing is created here; the file is written later, atomically.
    """
    p = Path(path)
    _check_name_lengths(p, name)
    if str(path).endswith(os.sep) or p.is_dir():
        raise ValueError(f"{name} {path} is a folder; give a file name")
    _writable_dir(_nearest_existing(p.parent), name, p)
    return p


def check_output_dir(path: str | os.PathLike, name: str = "--out") -> Path:
    """A folder path that can be written into: an existing folder, or one that can be made."""
    p = Path(path)
    _check_name_lengths(p, name)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{name} {path} is a file, not a folder")
    _writable_dir(_nearest_existing(p), name, p)
    return p
