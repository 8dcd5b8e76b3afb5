"""`heli tune`'s default storage, Optuna's journal file, made safe against a torn record.

Optuna's journal is one JSON record per line, appended under a lock. A worker killed, or a disk that fills,
in the middle of an append leaves a torn last line. Optuna reads past a torn *last* line, but the next
append glues its record onto it, and from then on every reader fails on that line (`JSONDecodeError`):
the study, with every finished trial, no longer loads. Here:

- every append first cuts a torn tail back to the last whole record, under the journal's own lock
  (`RepairingJournalFileBackend`), so that no record is glued to a torn one;
- opening a journal checks it (`check_journal`): a file whose first line is not a journal record is
  refused (it is not a journal: nothing is appended to it); a torn tail is cut; a line where a torn
  record and a whole one were glued together (by an older writer) is mended to the whole one. A
  finished trial's records are whole lines, so none is lost.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock, JournalFileSymlinkLock

from agents.errors import StorageError
from heli_mj.files import write_atomic

JournalLock = JournalFileSymlinkLock | JournalFileOpenLock
"""The journal locks Optuna exports (their base class is not public); each has acquire() and release()."""
RECORD_KEY = b'{"op_code":'
"""How Optuna writes the start of every journal record (json.dumps with compact separators)."""
_TAIL_CHUNK_BYTES = 1 << 16


@contextlib.contextmanager
def held(lock: JournalLock) -> Iterator[None]:
    """The journal's lock held for the block, through its public acquire() and release() (Optuna's own
    context manager for it lives in a private module that a minor release may move)."""
    lock.acquire()
    try:
        yield
    finally:
        lock.release()


def _is_record(line: bytes) -> bool:
    try:
        doc = json.loads(line)
    except ValueError:
        return False
    return isinstance(doc, dict) and "op_code" in doc


def cut_torn_tail(path: Path) -> int:
    """Truncate the file after its last newline; returns the number of bytes cut (0: it ended whole)."""
    with open(path, "r+b") as f:
        size = f.seek(0, os.SEEK_END)
        end = size
        while end > 0:
            start = max(0, end - _TAIL_CHUNK_BYTES)
            f.seek(start)
            chunk = f.read(end - start)
            newline = chunk.rfind(b"\n")
            if newline >= 0:
                keep = start + newline + 1
                break
            end = start
        else:
            keep = 0
        if keep < size:
            f.truncate(keep)
            f.flush()
            os.fsync(f.fileno())
        return size - keep


def mend_line(line: bytes) -> bytes | None:
    """The whole record at the end of a damaged line (a torn record with a whole one glued after it), or
    None where the line holds no whole record."""
    start = line.rfind(RECORD_KEY)
    while start >= 0:
        if _is_record(line[start:]):
            return line[start:]
        start = line.rfind(RECORD_KEY, 0, start)
    return None


def check_journal(path: Path) -> str | None:
    """Check and repair a journal file before it is opened, under its lock.

    Returns:
        None where it was whole (or new), else one line saying what was repaired.

    Raises:
        StorageError: the file is not an Optuna journal (it does not start with a journal record), or a
            damaged line holds no whole record to keep.
    """
    if not path.is_file() or path.stat().st_size == 0:
        return None
    with open(path, "rb") as f:
        head = f.read(len(RECORD_KEY))
    if head != RECORD_KEY:  # checked before anything is changed: another file is left as it is
        raise StorageError(
            f"--storage journal:{path}: {path} is not an Optuna journal (it does not start with a journal "
            "record); give a new file name or an existing journal"
        )
    with held(JournalFileSymlinkLock(str(path))):
        cut = cut_torn_tail(path)
        lines = path.read_bytes().splitlines(keepends=True)
        mended = 0
        for i, line in enumerate(lines):
            if not _is_record(line):  # splitlines kept each newline: a mended line keeps its own
                whole = mend_line(line)
                if whole is None:
                    raise StorageError(
                        f"--storage journal:{path}: line {i + 1} holds no whole journal record"
                    )
                lines[i], mended = whole, mended + 1
        if mended:
            write_atomic(path, b"".join(lines))
    if not (cut or mended):
        return None
    what = [f"cut a torn last record ({cut} bytes)"] if cut else []
    what += [f"mended {mended} line(s) where a torn record was glued to a whole one"] if mended else []
    return f"repaired the journal {path}: {'; '.join(what)}; every whole record is kept"


class RepairingJournalFileBackend(JournalFileBackend):
    """Optuna's journal file whose appends first cut a torn tail (a record a killed worker or a full disk
    left half-written) back to the last whole record, under the same lock as the append. It keeps its own
    path and lock (the base class's attributes are private)."""

    def __init__(self, file_path: str, lock_obj: JournalLock | None = None) -> None:
        self.journal_path = Path(file_path)
        self.journal_lock = lock_obj or JournalFileSymlinkLock(file_path)
        super().__init__(file_path, lock_obj=self.journal_lock)

    def append_logs(self, logs: list[dict]) -> None:
        data = ("\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n").encode()
        with held(self.journal_lock):
            cut_torn_tail(self.journal_path)
            with open(self.journal_path, "ab") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
