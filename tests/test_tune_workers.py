"""`heli tune` workers: several opening one fresh database at once, a killed worker's trial retried through
Optuna's heartbeat, and Ctrl-C reported in one line. The PostgreSQL versions are in test_tune_postgres.py."""

from __future__ import annotations

import signal
import subprocess
import time

import optuna
import pytest
from helpers import ENV, open_storage_together, tune_args
from optuna.trial import TrialState

from agents.sac.tune import make_storage


def test_workers_open_a_fresh_sqlite_database_together(tmp_path):
    """Without the retry, 4 processes creating the schema at once lose the race ('table ... already exists',
    'UNIQUE constraint failed: alembic_version') every time on this machine."""
    url = f"sqlite:///{tmp_path / 'fresh.db'}"
    assert open_storage_together(url) == ["ok"] * 4
    study = optuna.load_study(study_name="s", storage=make_storage(url))
    assert study.trials == [] and len(optuna.get_all_study_names(make_storage(url))) == 1


def wait_for(predicate, timeout_s: float = 120.0) -> None:
    deadline = time.time() + timeout_s
    while not predicate():
        assert time.time() < deadline, "timed out"
        time.sleep(0.2)


def trials(url: str) -> list[optuna.trial.FrozenTrial]:
    """The study's trials; none while the study does not exist yet."""
    try:
        return optuna.load_study(study_name="s", storage=make_storage(url)).trials
    except KeyError:
        return []


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_trial_of_a_killed_worker_is_failed_and_retried(tmp_path):
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    killed = subprocess.Popen(tune_args(url, tmp_path / "runs", "--heartbeat", "1", "--trials", "1"),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)  # fmt: skip
    try:
        wait_for(
            lambda: (
                (tmp_path / "tune.db").exists()
                # killed once its parameters are stored (run_dir is set after them): before, it has none to retry
                and any(t.state == TrialState.RUNNING and "run_dir" in t.user_attrs for t in trials(url))
            )
        )
    finally:
        killed.send_signal(signal.SIGKILL)
        killed.wait()
    assert [t.state for t in trials(url)] == [TrialState.RUNNING]  # what a dead worker leaves
    time.sleep(4.0)  # past the grace period of 3 heartbeats of 1 s
    r = subprocess.run(tune_args(url, tmp_path / "runs", "--heartbeat", "1", "--trials", "1"),
                       capture_output=True, text=True, timeout=300, env=ENV)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    dead, retry = trials(url)
    assert dead.state == TrialState.FAIL
    assert retry.state == TrialState.COMPLETE and retry.params == dead.params
    assert optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(retry) == dead.number


def test_ctrl_c_on_tune_is_one_line(tmp_path):
    storage = f"journal:{tmp_path / 'journal.log'}"
    # trials long enough (20k frames) that Ctrl-C lands inside the first: 300-frame ones all finished
    # within the second below on a quiet machine
    proc = subprocess.Popen(tune_args(storage, tmp_path / "runs", "--trials", "3", "--frames", "20000"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)  # fmt: skip
    wait_for(lambda: (tmp_path / "runs" / "trial_0000" / "returns.csv").exists() or proc.poll() is not None)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "failed with parameters" not in err
    assert err.strip().splitlines()[-1] == "heli tune: interrupted; the trials that finished are in the study"
    (trial,) = optuna.load_study(study_name="s", storage=make_storage(storage)).trials
    assert trial.state == TrialState.FAIL  # the interrupted trial is not left RUNNING
    assert (tmp_path / "runs" / "trial_0000" / "checkpoint.pt").is_file()  # train saved on the way out
