"""Optuna's heartbeat thread in `heli tune` (issue 41, item 4): its error is held back for tune's one line,
not printed as a traceback, and the interval is bounded where it is taken."""

from __future__ import annotations

import pytest
from helpers import heli
from optuna.storages._heartbeat import HeartbeatThread

from agents.checks import HEARTBEAT_MAX_S
from agents.sac import tune


class LostDatabase:
    """A storage whose heartbeat fails as a database that went away does."""

    def get_heartbeat_interval(self) -> int:
        return 1

    def record_heartbeat(self, trial_id: int) -> None:
        raise ConnectionError("server closed the connection unexpectedly")


def test_the_heartbeat_thread_s_error_is_kept_for_the_one_line_not_printed(capfd):
    with tune._heartbeat_errors() as errors:
        thread = HeartbeatThread(0, LostDatabase())
        thread.start()
        thread.join()
    assert [str(e) for e in errors] == ["server closed the connection unexpectedly"]
    assert "Traceback" not in capfd.readouterr().err


def test_a_huge_heartbeat_is_one_line(capsys, tmp_path):
    rc, err, _ = heli(
        capsys, "tune", "--heartbeat", "100000000000000000000", "--storage", f"sqlite:///{tmp_path}/s.db"
    )
    assert rc == 2 and len(err) == 1
    assert err[0].startswith(
        f"heli tune: error: argument --heartbeat: expected 1 to {HEARTBEAT_MAX_S} seconds"
    )
    with pytest.raises(ValueError, match="heartbeat_s must be 1 to 86400 s"):
        tune.make_storage(f"sqlite:///{tmp_path}/s.db", heartbeat_s=10**20)
