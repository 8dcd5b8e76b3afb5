"""A full disk in `heli tune` (issue 41, item 20): SQLite's "database or disk is full" is a full disk naming
the database file (exit 1, not a user's mistake: 2), and a failed write that names no file names the
trials' folder."""

from __future__ import annotations

import sqlite3

import sqlalchemy.exc
from helpers import TUNE_TINY, fill, one_line_error, run_heli, small_disk

from agents.sac.tune import disk_full


def test_sqlite_s_disk_is_full_is_the_os_error_of_a_full_disk_naming_the_database():
    e = sqlalchemy.exc.OperationalError(
        "INSERT ...", None, sqlite3.OperationalError("database or disk is full")
    )
    full = disk_full(e, "sqlite:////data/study.db")
    assert isinstance(full, OSError) and full.errno == 28 and full.filename == "/data/study.db"
    assert (
        disk_full(sqlalchemy.exc.OperationalError("x", None, Exception("locked")), "sqlite:///s.db") is None
    )


def test_heli_tune_on_a_full_disk_names_the_database_and_exits_1(tmp_path):
    with small_disk("256k") as disk:
        fill(disk)
        db = disk / "study.db"
        r = run_heli("tune", "--storage", f"sqlite:///{db}", "--trials", "1", "--out", str(tmp_path / "runs"),
                     *TUNE_TINY, timeout=300)  # fmt: skip
        assert r.returncode == 1, r.stderr[-2000:]
        line = one_line_error(r)
        assert line.startswith("heli tune: error: cannot write ") and str(db) in line, line
        assert "No space left on device" in line
