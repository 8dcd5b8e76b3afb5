"""Opening a Rerun recording in the Rerun viewer: where the viewer is, whether it can open here, the command
that opens a recording from any folder."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path


def viewer_executable() -> Path | None:
    """The Rerun viewer: `rerun` on PATH, else the one the rerun-sdk package installed beside this Python."""
    found = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    return Path(found).absolute() if found else None


def viewer_problem() -> str | None:
    """Why a Rerun viewer cannot be opened here (no viewer executable, or no display), or None."""
    if viewer_executable() is None:
        return f"no Rerun viewer: `rerun` is neither on PATH nor in {Path(sys.executable).parent}"
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display: $DISPLAY and $WAYLAND_DISPLAY are unset"
    return None


def open_command(path: str | Path) -> str:
    """A shell command that opens the recording in the Rerun viewer from any folder (absolute paths)."""
    viewer = viewer_executable() or Path("rerun")
    return f"{shlex.quote(str(viewer))} {shlex.quote(str(Path(path).absolute()))}"


def open_viewer(path: str | Path) -> subprocess.Popen:
    """Start the Rerun viewer on the recording, detached from this process.

    Raises:
        RuntimeError: viewer_problem() names a reason the viewer cannot run here.
    """
    problem = viewer_problem()
    if problem is not None:
        raise RuntimeError(problem)
    return subprocess.Popen(
        [str(viewer_executable()), str(Path(path).absolute())],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
