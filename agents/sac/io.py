"""The run folder's file helpers: its lock, the temporaries a killed writer left, checksums and the one-line
wording of a failed write. The writes themselves: heli_mj.files."""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Iterator
from pathlib import Path

from agents.sac.trust import open_no_follow
from heli_mj.files import TEMPORARY_SUFFIX


def remove_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files a killed writer left under folder (atomic_file's, whose rename never came);
    call it only while holding the folder (folder_lock), so that no live writer's file is taken. Returns
    them."""
    found = [p for p in Path(folder).rglob(f".*{TEMPORARY_SUFFIX}") if p.is_file()]
    for p in found:
        p.unlink(missing_ok=True)
    return found


def sha256_file(path: str | os.PathLike, chunk_bytes: int = 1 << 20) -> str:
    """The SHA-256 of a file's content, as hex, read in chunks of chunk_bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


LOCK_NAME = ".lock"
"""The lock file of a run folder (it holds the pid of the process that has the folder)."""


class FolderInUse(Exception):
    """Another live process holds the folder's lock."""


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike) -> Iterator[None]:
    """Hold an exclusive lock on folder (created if missing) while the block runs, so that two processes
    never write one run folder. The lock is the kernel's (flock on folder/.lock): a process that dies drops
    it, so a stale lock file of a dead process is simply taken over. Where flock does not exist (Windows)
    the block runs unlocked. A folder this made is removed again if the block fails having written nothing
    else into it.

    Raises:
        FolderInUse: another process holds it (the message names its pid).
        UnsafePath: folder/.lock is a symbolic link or not a regular file (its target is left untouched).
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    folder = Path(folder)
    made = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    fd = open_no_follow(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)  # a link: refused, not written
    failed = False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise FolderInUse(f"{folder} is in use by another process (pid {holder})") from None
        with contextlib.suppress(OSError):  # the pid is for messages only: a full disk does not stop the run
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        except BaseException:
            failed = True
            raise
    finally:
        os.close(fd)  # closing drops the lock
        if failed and made and [p.name for p in folder.iterdir()] == [LOCK_NAME]:
            with contextlib.suppress(OSError):
                (folder / LOCK_NAME).unlink()
                folder.rmdir()
