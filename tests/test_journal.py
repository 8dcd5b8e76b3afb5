"""A journal study survives a torn record: a worker killed or a disk filled mid-append (agents/sac/journal.py)."""

from __future__ import annotations

import errno

import optuna
import pytest
from helpers import heli
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend

from agents.errors import StorageError, cause_of
from agents.sac.journal import check_journal
from agents.sac.tune import make_storage

optuna.logging.set_verbosity(optuna.logging.WARNING)


def _study(path, trials: int) -> None:
    study = optuna.create_study(study_name="s", storage=make_storage(f"journal:{path}"), load_if_exists=True)
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=trials)


def _complete(path, backend=JournalFileBackend) -> int:
    study = optuna.load_study(study_name="s", storage=JournalStorage(backend(str(path))))
    return sum(t.state.name == "COMPLETE" for t in study.trials)


TORN = b'{"op_code":6,"worker_id":"x","trial_id":3,"state":1,"val'  # a record cut by a kill or a full disk


def test_a_torn_last_record_is_cut_and_no_finished_trial_is_lost(tmp_path, capsys):
    path = tmp_path / "journal.log"
    _study(path, 3)
    with open(path, "ab") as f:
        f.write(TORN)
    _study(path, 1)  # a worker starting after the kill
    assert "repaired the journal" in capsys.readouterr().err
    assert _complete(path) == 4  # Optuna's own reader loads it whole
    assert path.read_bytes().endswith(b"\n")


def test_an_append_cuts_a_tail_torn_while_it_was_open(tmp_path):
    """A worker that opened the journal before another one was killed mid-append does not glue onto it."""
    path = tmp_path / "journal.log"
    study = optuna.create_study(study_name="s", storage=make_storage(f"journal:{path}"))
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=2)
    with open(path, "ab") as f:
        f.write(TORN)
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=2)
    assert _complete(path) == 4


def test_a_torn_record_glued_to_a_whole_one_is_mended(tmp_path):
    """What Optuna's own backend leaves after appending onto a torn record: a glued line, after which its
    reader fails on the whole study. The check mends it back to the whole record."""
    path = tmp_path / "journal.log"
    _study(path, 3)
    lines = path.read_bytes().splitlines(keepends=True)
    lines[-3] = TORN + lines[-3]
    path.write_bytes(b"".join(lines))
    with pytest.raises(ValueError):  # json.JSONDecodeError: Optuna cannot load the study
        _complete(path)
    assert "mended 1 line" in check_journal(path)
    assert _complete(path) == 3


def test_a_file_that_is_not_a_journal_is_refused_and_left_as_it_was(tmp_path, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("my notes\nno newline at the end")
    before = path.read_bytes()
    with pytest.raises(StorageError, match="is not an Optuna journal"):
        make_storage(f"journal:{path}")
    rc, lines, _ = heli(
        capsys, "tune", "--storage", f"journal:{path}", "--trials", "1", "--out", str(tmp_path / "t")
    )
    assert rc == 2 and len(lines) == 1 and "is not an Optuna journal" in lines[0], lines
    assert path.read_bytes() == before


def test_a_disk_that_fills_during_a_study_loses_no_finished_trial(tmp_path):
    """The journal on a small full file system: the failing append is one OSError (heli tune's one line,
    exit 1); once there is room again the next worker repairs any torn tail and every finished trial is
    there."""
    import os
    import shutil

    from helpers import fill, small_disk

    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a small file system")
    with small_disk("256k") as disk:
        path = disk / "journal.log"
        _study(path, 3)
        fill(disk)
        with pytest.raises((OSError, AssertionError)) as failed:  # Optuna's bookkeeping fails after the write
            _study(path, 5)
        assert cause_of(failed.value, OSError).errno == errno.ENOSPC  # what heli tune reports, exit 1
        finished = _complete(path)  # the 3, and any that finished before the disk was quite full
        assert finished >= 3
        (disk / "filler").unlink()
        _study(path, 1)
        assert _complete(path) == finished + 1
