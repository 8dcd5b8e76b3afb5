"""`heli tune`: Optuna studies over the SAC hyperparameters, objectives from the 27-start evaluation.

Every `heli tune` process is one worker: start several (in several shells, or on several machines) with
the same --study and --storage and they share one study. Storage URLs: anything Optuna's RDBStorage
takes (`sqlite:///runs/tune.db`, `postgresql://user:pass@host/db`, `mysql://...`) or
`journal:PATH` for Optuna's journal file (safe for several processes on one machine or a shared disk).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import logging
import os
import random
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import optuna
import sqlalchemy.exc
from optuna.storages._heartbeat import HeartbeatThread

from agents.checks import HEARTBEAT_MAX_S, check_output_file
from agents.errors import StorageError, TrainingDiverged, cause_of
from agents.sac.config import TrainConfig
from agents.sac.train import train
from heli_mj.files import WriteError

NO_SETTLE_PENALTY_S = 10.0
"""The settle-time objective of a trial that never settled everywhere [s] (longer than any episode)."""


STORAGE_ATTEMPTS = 8
"""Tries at opening a database storage before giving up (workers starting together race to create the
schema; the losers of the race see an integrity or operational error and try again)."""
STALE_HEARTBEATS = 3
"""A RUNNING trial whose worker has missed this many heartbeats is failed and retried."""
STALE_RETRIES = 2
"""Times a trial of a dead worker is retried (Optuna's RetryHeartbeatStaleTrialCallback)."""


def shown_url(url: str) -> str:
    """The URL with its password hidden, for messages."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return url.split("@")[-1] if "@" in url else url


def _open_rdb(url: str, heartbeat_s: int) -> optuna.storages.RDBStorage:
    """RDBStorage with a heartbeat, retried while workers that start together race to create the schema.

    The retry is written out rather than taken from tenacity or backoff: neither is installed with this
    project's dependencies (its tuning extra is Optuna's), and three errors to retry, jittered exponential
    sleeps and a one-line StorageError on the last attempt are ten lines here against a new dependency."""
    rng = random.Random()
    for attempt in range(STORAGE_ATTEMPTS):
        try:
            with warnings.catch_warnings():  # the heartbeat is marked experimental
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(
                    url,
                    engine_kwargs={"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {},
                    heartbeat_interval=heartbeat_s,
                    grace_period=STALE_HEARTBEATS * heartbeat_s,
                    heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                        max_retry=STALE_RETRIES
                    ),
                )
        except ImportError:
            raise StorageError(
                f"--storage {shown_url(url)}: no database driver for it; for PostgreSQL install the extra: "
                ".venv/bin/pip install -e '.[postgresql]'"
            ) from None
        except (
            sqlalchemy.exc.IntegrityError,
            sqlalchemy.exc.OperationalError,
            sqlalchemy.exc.ProgrammingError,
        ) as e:
            full = disk_full(e, url)
            if full is not None:
                raise full from None
            if attempt == STORAGE_ATTEMPTS - 1:
                raise StorageError(
                    f"--storage {shown_url(url)}: {type(e).__name__}: {_first_line(e)}"
                ) from None
            time.sleep(min(2.0, 0.1 * 2**attempt) * (0.5 + rng.random()))
        except (sqlalchemy.exc.SQLAlchemyError, ValueError) as e:
            raise StorageError(f"--storage {shown_url(url)}: {type(e).__name__}: {_first_line(e)}") from None
    raise AssertionError("unreachable")


def disk_full(error: BaseException, url: str | None) -> WriteError | None:
    """SQLite's "database or disk is full" as the OSError of a full disk naming the database file (the
    command line's one line for a failed write, exit 1: not the user's mistake), or None for any other
    error."""
    if "disk is full" not in _first_line(error):
        return None
    path = url.removeprefix("sqlite:///") if url and url.startswith("sqlite:///") else url
    return WriteError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)


def _first_line(e: BaseException) -> str:
    return (str(getattr(e, "orig", None) or e).strip().splitlines() or [type(e).__name__])[0]


def make_storage(url: str, heartbeat_s: int = 60) -> optuna.storages.BaseStorage:
    """An Optuna storage from a URL: `journal:PATH` (journal file) or an RDB URL such as sqlite:///x.db.

    Database storages get Optuna's heartbeat: every heartbeat_s [s] a worker marks its trial alive, and a
    trial silent for STALE_HEARTBEATS heartbeats (its worker was killed) is failed and retried up to
    STALE_RETRIES times. A journal file has no heartbeat in Optuna: a dead worker's trial stays RUNNING. A
    journal is checked and repaired before it is opened, and every append cuts a torn tail first
    (agents/sac/journal.py): a killed worker or a full disk loses no finished trial.

    Raises:
        StorageError: a path that cannot be made, a missing driver, an unreachable or broken database, a
            file that is not a journal.
        ValueError: heartbeat_s outside 1..HEARTBEAT_MAX_S.
    """
    if not 1 <= heartbeat_s <= HEARTBEAT_MAX_S:
        raise ValueError(f"heartbeat_s must be 1 to {HEARTBEAT_MAX_S} s, not {heartbeat_s}")
    for prefix in ("journal:", "sqlite:///"):
        if url.startswith(prefix):
            try:
                path = check_output_file(url.removeprefix(prefix), f"--storage {prefix}")
                path.parent.mkdir(parents=True, exist_ok=True)
            except (ValueError, OSError) as e:
                raise StorageError(str(e) if isinstance(e, ValueError) else f"--storage {url}: {e}") from None
    if url.startswith("journal:"):
        from agents.sac.journal import RepairingJournalFileBackend, check_journal

        path = url.removeprefix("journal:")
        try:
            note = check_journal(Path(path))
            if note is not None:
                print(f"heli tune: {note}", file=sys.stderr)
            return optuna.storages.JournalStorage(RepairingJournalFileBackend(path))
        except OSError as e:
            raise StorageError(f"--storage {url}: {e.strerror or e}") from None
    return _open_rdb(url, heartbeat_s)


def suggest_config(trial: optuna.Trial, base: TrainConfig, fixed: dict) -> TrainConfig:
    """The trial's TrainConfig: the search space below over `base`, with `fixed` fields not searched."""
    space = {
        "lr": lambda: trial.suggest_float("lr", 1e-4, 3e-3, log=True),
        "alpha_init": lambda: trial.suggest_float("alpha_init", 0.005, 1.0, log=True),
        "utd_ratio": lambda: trial.suggest_float("utd_ratio", 0.125, 1.0, log=True),
        "init_log_std": lambda: trial.suggest_float("init_log_std", -3.0, 0.0),
        "gamma": lambda: trial.suggest_float("gamma", 0.97, 0.995),
        "batch_size": lambda: trial.suggest_categorical("batch_size", [128, 256, 512]),
        "reward": lambda: trial.suggest_categorical("reward", ["tolerance", "shaped", "thesis"]),
    }
    values = {name: suggest() for name, suggest in space.items() if name not in fixed}
    if values.get("reward", base.reward) == "tolerance":
        values["reward_scale"] = 1.0
    elif "reward" in values:
        values["reward_scale"] = 0.05
    return dataclasses.replace(base, **values, **fixed)


def objective_values(summary: dict) -> tuple[float, float]:
    """(27-start successes of the best evaluation, its max settle time or the penalty)."""
    best = summary["best"]["summary"] or {"success": 0, "max_settle_time_s": None}
    settle = best["max_settle_time_s"]
    return float(best["success"]), float(
        settle if settle is not None and best["success"] else NO_SETTLE_PENALTY_S
    )


class _QuietInterrupt(logging.Filter):
    """Drops Optuna's report of a trial that failed because of Ctrl-C or a failed write (a warning with the
    traceback): the CLI says it in one line. Attached to the logger of optuna.study._optimize, which writes that report."""

    interrupted = False

    def filter(self, record: logging.LogRecord) -> bool:
        return not self.interrupted


def tune(study_name: str, storage: optuna.storages.BaseStorage, trials: int, out_dir: str | Path,
         base: TrainConfig, fixed: dict, seed: int | None = None, progress: bool = False) -> optuna.Study:  # fmt: skip
    """Run `trials` trials of the shared study in this process (one worker).

    Each trial trains with `base.eval_every` frames between its 27-start evaluations; its objectives come
    from the best of them (whose policy is the trial's policy_best.pt). progress: a bar (tqdm, stderr) per
    trial, labelled with its run folder, and one per evaluation.

    Ctrl-C stops the running trial at the end of its iteration (its run folder keeps a checkpoint), marks
    it failed, and raises KeyboardInterrupt.

    Raises:
        StorageError: the storage failed mid-study (the database went away or refused).
    """
    try:
        with _heartbeat_errors() as heartbeat:
            study = _optimize(study_name, storage, trials, Path(out_dir), base, fixed, seed, progress)
        if heartbeat:  # the trials ended, but the storage failed the heartbeat meanwhile
            raise heartbeat[0]
        return study
    except (
        Exception
    ) as e:  # the database gone mid-trial ends in Optuna's own UnboundLocalError: find the cause
        if cause_of(e, OSError) is not None:  # a full disk (the CLI's one line, exit 1)
            raise
        failed = cause_of(e, sqlalchemy.exc.SQLAlchemyError) or cause_of(e, optuna.exceptions.OptunaError)
        if failed is None:
            raise
        full = disk_full(failed, getattr(storage, "url", None))
        if full is not None:
            raise full from None
        raise StorageError(f"{type(failed).__name__}: {(str(failed).splitlines() or [''])[0]}") from None


@contextlib.contextmanager
def _heartbeat_errors() -> Iterator[list[BaseException]]:
    """Hold back the traceback of Optuna's heartbeat thread (the database gone, say): its error is kept in
    the yielded list for tune's one line instead of being printed by threading.excepthook."""
    errors: list[BaseException] = []
    previous = threading.excepthook

    def hook(args) -> None:
        tb, code = args.exc_traceback, HeartbeatThread._record_heartbeat.__code__
        while tb is not None and tb.tb_frame.f_code is not code:
            tb = tb.tb_next
        if tb is not None and args.exc_value is not None:  # raised inside the heartbeat loop
            errors.append(args.exc_value)
        else:
            previous(args)

    threading.excepthook = hook
    try:
        yield errors
    finally:
        threading.excepthook = previous


def _optimize(study_name: str, storage: optuna.storages.BaseStorage, trials: int, out: Path, base: TrainConfig,
              fixed: dict, seed: int | None, progress: bool) -> optuna.Study:  # fmt: skip
    """tune's work, its storage errors as they come."""
    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        directions=["maximize", "minimize"],
        sampler=optuna.samplers.TPESampler(seed=seed),
        load_if_exists=True,
    )
    quiet = _QuietInterrupt()

    def objective(trial: optuna.Trial) -> tuple[float, float]:
        cfg = suggest_config(trial, base, fixed)
        run = out / f"trial_{trial.number:04d}"
        trial.set_user_attr("run_dir", str(run))
        try:
            summary = train(cfg, run, progress=progress)
        except (KeyboardInterrupt, OSError):  # the CLI reports these in one line
            quiet.interrupted = True
            raise
        except TrainingDiverged as e:  # a learning rate too high: this trial ends, the study goes on
            trial.set_user_attr("diverged", str(e))
            raise optuna.TrialPruned(str(e)) from None
        trial.set_user_attr("first_27_of_27", summary["first_27_of_27"])
        return objective_values(summary)

    logger = logging.getLogger("optuna.study._optimize")
    logger.addFilter(quiet)
    try:
        study.optimize(objective, n_trials=trials)
    finally:
        logger.removeFilter(quiet)
    return study
