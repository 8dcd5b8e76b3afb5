"""`heli tune` on a real PostgreSQL server: a throw-away server on 127.0.0.1 (initdb into a temporary folder,
a free port), two workers started together on one fresh database, every trial completes.

The server binaries are Debian's `postgresql` package (`make test` installs it where missing, as root
with apt-get); the test is skipped where there are none. initdb refuses to run as root, so as root the
server runs as the `postgres` user.
"""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import optuna
import pytest
from helpers import ENV, open_storage_together, tune_args
from optuna.trial import TrialState

from agents.sac.tune import make_storage


def server_binaries() -> Path | None:
    """The folder of initdb and pg_ctl: the newest /usr/lib/postgresql/N/bin, else the PATH's."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(p.split("/")[4]))
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).parent if initdb else None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def postgres_server():
    """A PostgreSQL server listening on 127.0.0.1 only; yields its URL and a function that stops it at once
    (as a crash would); stopped and removed at the end."""
    bindir = server_binaries()
    if bindir is None:
        pytest.skip("no PostgreSQL server binaries (Debian's postgresql package; `make test` installs it)")
    folder = Path(tempfile.mkdtemp(prefix="heli_pg_"))
    as_owner = []
    if os.geteuid() == 0:
        try:
            owner = pwd.getpwnam("postgres")
        except KeyError:
            shutil.rmtree(folder)
            pytest.skip("running as root and there is no postgres user to run the server as")
        os.chown(folder, owner.pw_uid, owner.pw_gid)
        as_owner = ["runuser", "-u", "postgres", "--"]
    data, port = folder / "data", free_port()

    def run(*cmd: str) -> None:
        r = subprocess.run([*as_owner, *cmd], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, f"{cmd[0]}: {r.stdout[-1000:]} {r.stderr[-1000:]}"

    started = False
    try:
        run(
            str(bindir / "initdb"),
            "-D",
            str(data),
            "-U",
            "postgres",
            "--auth=trust",
            "-E",
            "UTF8",
            "--no-sync",
        )
        options = f"-p {port} -k {folder} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=50"
        started = True
        run(str(bindir / "pg_ctl"), "-D", str(data), "-o", options, "-l", str(folder / "log"), "-w", "-t", "30",
            "start")  # fmt: skip

        def stop() -> None:
            subprocess.run([*as_owner, str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop"],
                           capture_output=True, timeout=60)  # fmt: skip

        yield f"postgresql://postgres@127.0.0.1:{port}", stop
    finally:
        if started:
            stop()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="module")
def server():
    with postgres_server() as (url, _):
        yield url


def fresh_database(server: str, name: str) -> str:
    """CREATE DATABASE name; its URL."""
    import psycopg

    with psycopg.connect(f"{server}/postgres", autocommit=True) as con:
        con.execute(f'CREATE DATABASE "{name}"')
    return f"{server}/{name}"


def test_two_workers_started_together_on_a_fresh_database(server, tmp_path):
    url = fresh_database(server, "two_workers")
    workers = [subprocess.Popen([*tune_args(url, tmp_path / "runs", "--trials", "1"), "--sampler-seed", str(i)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
               for i in range(2)]  # fmt: skip
    for w in workers:
        _, err = w.communicate(timeout=300)
        assert w.returncode == 0, err[-2000:]
    study = optuna.load_study(study_name="s", storage=make_storage(url))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    assert len({t.user_attrs["run_dir"] for t in study.trials}) == 2
    assert all(0 <= t.values[0] <= 27 and t.values[1] > 0 for t in study.trials)


def test_four_workers_create_the_schema_at_once(server):
    """The race that killed one of two workers on a fresh database (UniqueViolation) is retried."""
    url = fresh_database(server, "four_at_once")
    assert open_storage_together(url) == ["ok"] * 4
    assert optuna.get_all_study_names(make_storage(url)) == ["s"]


def test_the_database_going_away_mid_study_is_one_line_exit_1(tmp_path):
    """It was 397 lines and 10 tracebacks (Optuna's own UnboundLocalError escaped), exit 1. Its own server:
    the test stops it while the first trial trains."""
    with postgres_server() as (server, stop):
        url = fresh_database(server, "gone")
        runs = tmp_path / "runs"
        worker = subprocess.Popen([*tune_args(url, runs, "--trials", "2"), "--frames", "900"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)  # fmt: skip
        deadline = time.monotonic() + 120
        while not (runs / "trial_0000" / "config.json").exists() and worker.poll() is None:
            assert time.monotonic() < deadline, "the first trial never started"
            time.sleep(0.2)
        stop()
        _, err = worker.communicate(timeout=300)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("[I ")]  # Optuna's INFO lines
    assert worker.returncode == 1 and len(lines) == 1 and "Traceback" not in err, err[-3000:]
    assert lines[0].startswith(f"heli tune: error: the storage {url} failed mid-study (OperationalError: ")
    assert lines[0].endswith("the trials it recorded are kept: run the same command again once it is back")
    assert (runs / "trial_0000" / "checkpoint.pt").is_file()  # the trial's own run folder is kept
