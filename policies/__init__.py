"""The shipped SAC policies (policies/README.md), as the package data `agents.policies`.

The repository keeps them here; pyproject.toml maps this folder to the package `agents.policies`, so that an
installed wheel and a clone find the same files with `importlib.resources`. A command line names a shipped
policy by its file name, `sac:hover_sac` (or `sac:hover_sac.pt`, or the clone's `sac:policies/hover_sac.pt`),
from any folder; any other policy by its path.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

SHIPPED_DIR = Path(str(files(__name__)))
"""The folder of the shipped policy files (policies/ in a clone, agents/policies/ in an installed wheel)."""

POLICY_SUFFIX = ".pt"


def shipped_names() -> tuple[str, ...]:
    """The shipped policies' names (file names without .pt), sorted."""
    return tuple(sorted(p.stem for p in SHIPPED_DIR.glob(f"*{POLICY_SUFFIX}")))


def policy_file(name_or_path: str | Path) -> Path:
    """The file a command line's policy names: the path itself where it exists; otherwise a shipped policy
    named by its file name (with or without .pt, bare or under policies/). A path that is neither is returned
    as it is, so that reading it reports the missing file."""
    path = Path(name_or_path)
    if path.exists():
        return path
    name = path.name if path.suffix else path.name + POLICY_SUFFIX
    shipped = SHIPPED_DIR / name
    if path.parent in (Path(), Path("policies")) and shipped.is_file():
        return shipped
    return path
