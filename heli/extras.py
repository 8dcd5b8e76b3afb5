"""Which of heli-mj's extras a missing module belongs to, read from the installed package's metadata
(pyproject.toml's [project.optional-dependencies] is the one list)."""

from __future__ import annotations

import importlib.metadata
import re

DISTRIBUTION_OF_MODULE = {"rerun": "rerun-sdk", "imageio_ffmpeg": "imageio-ffmpeg", "warp": "warp-lang"}
"""Import names that differ from their distribution's name (the others are the same, up to - and _)."""
_EXTRA_REQUIREMENT = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)[^;]*;\s*extra\s*==\s*[\"']([^\"']+)[\"']")


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def extra_of(module: str) -> str | None:
    """The extra whose requirements list the distribution of `module` (a dotted import name), e.g. "torch" ->
    "learning"; None for a module no extra lists, or where heli-mj's metadata is not installed."""
    top = module.split(".")[0]
    wanted = _normal(DISTRIBUTION_OF_MODULE.get(top, top))
    try:
        requirements = importlib.metadata.requires("heli-mj") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for requirement in requirements:
        match = _EXTRA_REQUIREMENT.match(requirement)
        if match and _normal(match[1]) == wanted and match[2] != "all":
            return match[2]
    return None


def missing_extra_message(error: ModuleNotFoundError) -> str | None:
    """One line naming the extra to install for a missing module; None where no extra provides it."""
    extra = extra_of(error.name or "")
    if extra is None:
        return None
    return f"this needs {error.name}, from the extra {extra!r}: pip install 'heli-mj[{extra}]'"
