"""Atomic file writes, the one way the project writes a file: a temporary file beside the target, fsynced,
given the umask's permissions and renamed over the target, so that an interrupted run or a full disk never
leaves a half-written file and the previous one stays intact. In the lowest package that writes files, so
that `viz` and `agents` both use it without `viz` importing `agents`."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

TEMPORARY_SUFFIX = ".tmp"
"""The temporary files are `.NAME.XXXXXXXX.tmp` beside their target (`.tmp.mp4` for a video, whose writer
picks its format from the name)."""


class WriteError(OSError):
    """An OSError met while writing a file (a full disk, no permission, a folder that cannot be made), with
    the errno, reason and file of the failure: what every writer here raises, so that a caller tells a failed
    write from a failed read (os_failure)."""


def as_write_error(e: OSError, path: str | os.PathLike) -> WriteError:
    """e as a WriteError naming the file (e's own, else path)."""
    if isinstance(e, WriteError):
        return e
    if e.errno is None:  # an OSError with a message only
        return WriteError(errno.EIO, str(e), str(path))
    return WriteError(e.errno, e.strerror, e.filename or str(path))


def _fsync(path: Path, folder: bool = False) -> None:
    """Make path's content (a file) or a rename in it (a folder, where the platform lets one be opened)
    durable."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        if folder:
            return
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not folder:
            raise
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = TEMPORARY_SUFFIX) -> Iterator[Path]:
    """A temporary path beside path for a writer that wants a file name (ffmpeg, or atomic_file's own open
    file): once the block ends it is fsynced, given the usual permissions (0666 less the umask) and
    os.replace'd over path. On any error (a full disk, Ctrl-C) the temporary file is removed, the folders
    this made are removed again, and path keeps its old content; a failed write() that named no file is
    re-raised naming path. Raises WriteError for any OSError of the block."""
    path = Path(path)
    made = [p for p in path.parents if not p.exists()]  # the folders this write creates, deepest first
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
        os.close(fd)
        tmp = Path(name)
        yield tmp
        _fsync(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        for folder in made:  # leave no empty folders behind either
            with contextlib.suppress(OSError):
                folder.rmdir()
        if isinstance(e, OSError):  # a write that failed, as a WriteError naming its file
            raise as_write_error(e, path) from e
        raise
    _fsync(path.parent, folder=True)


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary file to write that appears at path only once complete (atomic_path)."""
    with atomic_path(path) as tmp, tmp.open("wb") as f:
        yield f


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to path atomically (atomic_file)."""
    with atomic_file(path) as f:
        f.write(data)


def write_json(path: str | os.PathLike, doc: object) -> None:
    """Write a JSON document atomically (indented, trailing newline)."""
    write_atomic(path, (json.dumps(doc, indent=2) + "\n").encode())


def disk_full_note(path: str | os.PathLike) -> str:
    """ "; the disk is full" when path's file system has under 1 MiB free, else "": for tools (ffmpeg, the
    Rerun SDK) whose own error on a full disk does not say so."""
    try:
        return "; the disk is full" if shutil.disk_usage(Path(path).parent).free < 2**20 else ""
    except OSError:
        return ""


def write_failure(e: OSError, folder: str | os.PathLike | None = None) -> str:
    """One line for a failed write: what could not be written (the file, else the folder written into) and
    why (disk full, permission, ...)."""
    where = f" {e.filename}" if e.filename else (f" in {folder}" if folder else "")
    return f"cannot write{where}: {e.strerror or e}"


def os_failure(e: OSError) -> str:
    """One line for an OSError that ended a command: a WriteError as write_failure says it; any other
    (opening or reading a file, a folder that is not there) as "cannot read FILE: why", or its reason alone
    where it names no file."""
    if isinstance(e, WriteError):
        return write_failure(e)
    return f"cannot read {e.filename}: {e.strerror or e}" if e.filename else str(e.strerror or e)
