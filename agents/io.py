"""Small file helpers: atomic writes, so an interrupted run or a full disk never leaves a half-written file."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO


def _fsync_dir(folder: Path) -> None:
    """Make a rename in folder durable (where the platform lets a folder be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


TEMPORARY_SUFFIX = ".tmp"
"""atomic_file's temporary files are `.NAME.XXXXXXXX.tmp` beside their target."""


def remove_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files a killed writer left under folder (atomic_file's, whose rename never came);
    call it only while holding the folder (folder_lock), so that no live writer's file is taken. Returns
    them."""
    found = [p for p in Path(folder).rglob(f".*{TEMPORARY_SUFFIX}") if p.is_file()]
    for p in found:
        p.unlink(missing_ok=True)
    return found


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary file to write that appears at path only once complete: a temporary file in the same folder,
    flushed and fsynced, then os.replace'd over path. On any error (a full disk, Ctrl-C) the temporary
    file is removed and path keeps its old content."""
    path = Path(path)
    made = [p for p in path.parents if not p.exists()]  # the folders this write creates, deepest first
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        for folder in made:  # leave no empty folders behind either
            with contextlib.suppress(OSError):
                folder.rmdir()
        if isinstance(e, OSError) and e.filename is None:  # a failed write() names no file: name it
            raise OSError(e.errno, e.strerror, str(path)) from e
        raise
    _fsync_dir(path.parent)


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to path through a temporary file in the same folder and a rename."""
    with atomic_file(path) as f:
        f.write(data)


def write_json(path: str | os.PathLike, doc: object) -> None:
    """Write a JSON document atomically (indented, trailing newline)."""
    write_atomic(path, (json.dumps(doc, indent=2) + "\n").encode())


def sha256_file(path: str | os.PathLike, chunk_bytes: int = 1 << 20) -> str:
    """The SHA-256 of a file's content, as hex, read in chunks of chunk_bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


def write_failure(e: OSError, folder: str | os.PathLike | None = None) -> str:
    """One line for a failed write: what could not be written (the file, else the folder written into) and
    why (disk full, permission, ...)."""
    where = f" {e.filename}" if e.filename else (f" in {folder}" if folder else "")
    return f"cannot write{where}: {e.strerror or e}"


def disk_full_note(path: str | os.PathLike) -> str:
    """ "; the disk is full" when path's file system has under 1 MiB free, else "": for tools (ffmpeg, the
    Rerun SDK) whose own error on a full disk does not say so."""
    try:
        return "; the disk is full" if shutil.disk_usage(Path(path).parent).free < 2**20 else ""
    except OSError:
        return ""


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
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    folder = Path(folder)
    made = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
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
