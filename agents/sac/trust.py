"""Files no other user can have planted or redirected: private folders, ssh's ownership rule, opens that
follow no symbolic link.

The compile cache (`agents.sac.aot`) loads a file only where it and its folder belong to this user and no one
else may write them, the rule ssh applies to its keys: what torch loads from it runs as code. A run folder
(`agents.sac.io`, `agents.sac.replay`) is written only through names that are not symbolic links, so that a
link planted in it cannot turn a write, a truncation or a deletion onto another file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from agents.errors import UnsafePath

OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH
"""The mode bits that let a user other than the owner write a file or a folder (group or world)."""

NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
"""os.open's flag that refuses a symbolic link as the last part of the path (ELOOP); 0 where there is none."""


def current_uid() -> int:
    """This process's user id (-1 where the platform has none: Windows, where nothing is owned this way)."""
    return os.getuid() if hasattr(os, "getuid") else -1


def untrusted_reason(st: os.stat_result) -> str | None:
    """Why a file or folder with this status may have been written by someone else, or None: owned by
    another user, or writable by its group or by everyone."""
    uid = current_uid()
    if uid >= 0 and st.st_uid != uid:
        return f"owned by user {st.st_uid}, not by you (user {uid})"
    if st.st_mode & OTHERS_WRITE:
        who = "everyone" if st.st_mode & stat.S_IWOTH else "its group"
        return f"writable by {who} (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def make_private_dirs(folder: Path) -> list[Path]:
    """Create folder and its missing parents readable and writable by this user only (0700, whatever the
    umask); returns the folders it created, deepest first."""
    made = [p for p in (folder, *folder.parents) if not p.exists()]
    for p in reversed(made):
        try:
            p.mkdir(mode=0o700)
        except FileExistsError:  # made meanwhile by another process: its own mode stands
            continue
        os.chmod(p, 0o700)
    return made


def read_trusted(path: Path) -> bytes | None:
    """The content of path, read through descriptors that follow no link in its last part, or None where
    there is no such file.

    Raises:
        UnsafePath: path or its folder may have been written by another user (untrusted_reason), or path is a
            symbolic link or not a regular file; the message names which and why.
    """
    folder = os.open(path.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        why = untrusted_reason(os.fstat(folder))
        if why is not None:
            raise UnsafePath(f"its folder {path.parent} is {why}")
        try:
            fd = os.open(path.name, os.O_RDONLY | NOFOLLOW, dir_fd=folder)
        except FileNotFoundError:
            return None
        except OSError as e:
            if os.path.islink(path):
                raise UnsafePath("it is a symbolic link") from None
            raise UnsafePath(f"it cannot be opened ({e.strerror})") from None
    finally:
        os.close(folder)
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        why = "not a regular file" if not stat.S_ISREG(st.st_mode) else untrusted_reason(st)
        if why is not None:
            raise UnsafePath(f"it is {why}")
        return f.read()


def folder_problem(folder: Path) -> str | None:
    """Why files in folder may not be trusted (it is another user's or others may write it), or None; None
    too where it does not exist yet (make_private_dirs makes it private)."""
    try:
        return untrusted_reason(os.stat(folder))
    except FileNotFoundError:
        return None


def open_no_follow(path: Path, flags: int, mode: int = 0o600) -> int:
    """os.open(path, flags | O_NOFOLLOW): a descriptor of a regular file, never of what a link points to.

    Raises:
        UnsafePath: path is a symbolic link or not a regular file (nothing was created or truncated).
        OSError: any other failure of the open.
    """
    try:
        fd = os.open(path, flags | NOFOLLOW, mode)
    except OSError as e:
        if os.path.islink(path):
            raise UnsafePath(f"{path} is a symbolic link; refusing to write through it (remove it)") from None
        raise e
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UnsafePath(f"{path} is not a regular file; refusing to write it (remove it)")
    return fd


def refuse_links(folder: Path) -> None:
    """Refuse a run folder holding a symbolic link anywhere inside it: every file the training writes there
    is its own, and a link would turn a write or a deletion onto another file.

    Raises:
        UnsafePath: names the first link found.
    """
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in sorted(dirs + files):
            path = Path(root) / name
            if path.is_symlink():
                raise UnsafePath(
                    f"{path} is a symbolic link; heli train writes only its own files in a run folder "
                    "and refuses to write through one (remove it, or pick another --out)"
                )
