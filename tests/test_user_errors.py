"""Bad input to every `heli` command ends in one line naming the bad value and a non-zero exit, and writes
nothing: argparse errors, config checks, output paths, and write failures found only at the end."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import pytest
from helpers import heli, tool


def tree(folder: Path) -> dict:
    """Every path under folder with its content (files) or None (folders)."""
    return {p: (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


@pytest.fixture
def places(tmp_path) -> dict:
    """A file and a folder to aim outputs at, and the state of tmp_path before the command."""
    (tmp_path / "a_file").write_text("keep me\n")
    (tmp_path / "a_dir.json").mkdir()
    (tmp_path / "a_dir.mp4").mkdir()
    (tmp_path / "a_dir.rrd").mkdir()
    return {"FILE": str(tmp_path / "a_file"), "DIR": str(tmp_path)}


CASES = [
    # seeds outside numpy's RandomState range once the evaluation adds its 27 start offsets
    (["eval", "--seed", "-1"], "--seed: expected an integer in 0..4294967, got '-1'"),
    (["eval", "--seed", "4294968"], "got '4294968'"),
    (["render", "--seed", "-5", "--out", "DIR/v.mp4"], "--seed"),
    (["train", "--seed", "99999999999", "--out", "DIR/run"], "--seed"),
    (["tune", "--seed", "-1", "--out", "DIR/t"], "--seed"),
    # durations that never finish or mean nothing
    (
        ["eval", "--duration", "inf"],
        "--duration: expected a finite number of seconds in (0, 3600], got 'inf'",
    ),
    (["record", "--duration", "nan", "--out", "DIR/r.rrd"], "got 'nan'"),
    (["plot", "--duration", "0"], "--duration"),
    # outputs that are folders, or inside a file
    (["eval", "--json", "DIR/a_dir.json"], "is a folder; give a file name"),
    (["eval", "--json", "FILE/x.json"], "not a folder"),
    (["render", "--out", "DIR/a_dir.mp4"], "is a folder"),
    (["record", "--out", "FILE/x.rrd"], "not a folder"),
    (["plot", "--out", "FILE"], "is a file, not a folder"),
    (["demo", "--out", "FILE"], "is a file, not a folder"),  # checked before its two evaluations
    (["train", "--out", "FILE"], "is a file, not a folder"),
    (["tune", "--out", "FILE", "--trials", "1"], "is a file, not a folder"),
    # train options
    (["train", "--task", "nope", "--out", "DIR/run"], "unknown task 'nope'"),
    (["train", "--frames", "0", "--out", "DIR/run"], "--frames must be a positive integer, got 0"),
    (
        ["train", "--frames-per-batch", "0", "--out", "DIR/run"],
        "--frames-per-batch must be a positive integer",
    ),
    (["train", "--batch-size", "0", "--out", "DIR/run"], "--batch-size must be a positive integer, got 0"),
    (["train", "--eval-every", "0", "--out", "DIR/run"], "--eval-every must be a positive integer, got 0"),
    (["train", "--buffer-size", "0", "--out", "DIR/run"], "--buffer-size must be a positive integer, got 0"),
    (["train", "--threads", "-1", "--out", "DIR/run"], "--threads must be an integer >= 0, got -1"),
    (["train", "--lr", "nan", "--out", "DIR/run"], "--lr must be a finite number > 0, got nan"),
    (["train", "--gamma", "1.5", "--out", "DIR/run"], "--gamma must be a finite number in (0, 1]"),
    (["train", "--buffer-size", "50", "--out", "DIR/run"], "must hold at least one collection"),
    # tune options and storages
    (["tune", "--task", "nope", "--out", "DIR/t"], "unknown task 'nope'"),
    (["tune", "--frames", "0", "--out", "DIR/t"], "--frames must be a positive integer, got 0"),
    (["tune", "--trials", "0"], "--trials: expected a positive integer, got '0'"),
    (["tune", "--reward", "fancy", "--out", "DIR/t"], "--reward: invalid choice: 'fancy'"),
    (["tune", "--batch-size", "0", "--out", "DIR/t"], "--batch-size must be a positive integer"),
    (["tune", "--storage", "sqlite:///FILE/x.db", "--out", "DIR/t"], "not a folder"),
    (["tune", "--storage", "journal:DIR", "--out", "DIR/t"], "is a folder"),
    (["tune", "--storage", "nosuchdb://x", "--out", "DIR/t"], "--storage nosuchdb://x"),
    (["render", "--width", "0", "--out", "DIR/a.mp4"], "--width: expected a positive integer, got '0'"),
    # no run without an end (they ran until killed)
    (["robust", "--count", "100000000"], "--count: expected an integer in 1..1000"),
    (["train", "--envs", "10000000", "--out", "DIR/run"], "--envs must be at most 2160"),
    (["train", "--threads", "100000", "--out", "DIR/run"], "--threads must be at most 256, got 100000"),
    (["train", "--workers", "100000", "--out", "DIR/run"], "--workers must be at most 64, got 100000"),
    # sizes this machine cannot hold, refused before anything is built (they were torch allocation errors)
    (["train", "--buffer-size", "10000000000000", "--out", "DIR/run"], "GiB of memory; this machine has"),
    (["train", "--actor-hidden", "1000000000", "--out", "DIR/run"], "GiB of memory; this machine has"),
    (["tune", "--critic-hidden", "1000000000,2", "--out", "DIR/t"], "GiB of memory; this machine has"),
    (
        ["train", "--task-options", '{"action_mode": "gains"}', "--out", "DIR/run"],
        "action_mode is not a task option here; --action-mode sets it",
    ),
    (["eval", "--json", "DIR/" + "a" * 300 + ".json"], "characters; this file system takes at most"),
    (["train", "--out", "DIR/" + "b" * 300], "characters; this file system takes at most"),
    (["tune", "--study", "../../x", "--out", "DIR/t"], "--study: expected letters, digits, _ . -"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_bad_input_is_one_line_and_writes_nothing(capsys, places, tmp_path, argv, message):
    argv = [a.replace("FILE", places["FILE"]).replace("DIR", places["DIR"]) for a in argv]
    before = tree(tmp_path)
    rc, lines, _ = heli(capsys, *argv)
    assert rc == 2
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    assert lines[0].startswith(f"heli {argv[0]}: error: ") and message in lines[0], lines
    assert tree(tmp_path) == before  # nothing written, nothing half-written, no run folder


BENCHMARK_CASES = [
    (["sim", "--json", "DIR/a_dir.json"], "is a folder"),
    (["sim", "--repeats", "0"], "--repeats: expected an integer in 1..100"),
    (["sim", "--min-time", "1e308"], "--min-time: expected seconds in (0, 60]"),  # no run without an end
    (["solve", "--out", "FILE"], "is a file, not a folder"),
    (["inference", "--controller", "lqr", "--onnx", "x.onnx"], "--controller must be sac:PATH"),
]


@pytest.mark.parametrize("argv, message", BENCHMARK_CASES, ids=[" ".join(c[0]) for c in BENCHMARK_CASES])
def test_bad_benchmark_input_is_one_line_and_writes_nothing(capsys, places, tmp_path, argv, message):
    """`python -m benchmarks` takes heli's argument types and its one error translation."""
    argv = [a.replace("FILE", places["FILE"]).replace("DIR", places["DIR"]) for a in argv]
    before = tree(tmp_path)
    rc, lines, _ = tool(capsys, "benchmarks.__main__", *argv)
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"python -m benchmarks {argv[0]}: error: ") and message in lines[0], lines
    assert tree(tmp_path) == before


def test_write_failure_at_the_end_is_one_line(capsys, tmp_path, monkeypatch):
    """A --json that fails only when written (a full disk) says so in one line, exit 1, no file left."""
    import heli_mj.files

    def full(path, data):
        raise heli_mj.files.WriteError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(heli_mj.files, "write_atomic", full)
    out = tmp_path / "e.json"
    rc, lines, stdout = heli(capsys, "eval", "--controller", "trim", "--duration", "0.3", "--json", str(out))
    assert rc == 1
    assert lines == [f"heli eval: error: cannot write {out}: No space left on device"]
    assert "success" in stdout  # the results were printed before the write failed
    assert not any(tmp_path.iterdir())


def test_atomic_file_keeps_the_old_content_when_the_write_fails(tmp_path):
    from heli_mj.files import atomic_file, write_json

    path = tmp_path / "doc.json"
    write_json(path, {"old": True})
    with pytest.raises(OSError, match="No space"), atomic_file(path) as f:
        f.write(b'{"new": tr')
        raise OSError(errno.ENOSPC, "No space left on device")
    assert json.loads(path.read_text()) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["doc.json"]  # no temporary left behind


def _returns(run: Path, tail: str) -> None:
    from agents.sac.logs import RETURNS_HEADER

    run.mkdir()
    rows = "".join(f"{i},{100 * i},1,{10.0 * i},0.0,{10.0 * i},{10.0 * i}\n" for i in range(1, 5))
    (run / "returns.csv").write_text(RETURNS_HEADER + rows + tail)


def test_plot_run_with_a_short_row_is_one_line(capsys, tmp_path):
    _returns(tmp_path / "run", "5,500,1\n6,600,1,60.0,0.0,60.0,60.0\n")
    rc, lines, _ = heli(capsys, "plot", "--run", str(tmp_path / "run"), "--out", str(tmp_path / "fig"))
    assert rc == 2 and len(lines) == 1
    assert lines[0] == (
        f"heli plot: error: {tmp_path / 'run' / 'returns.csv'} line 6: expected 7 numbers "
        "(iteration,frames,episodes,mean_return,std_return,min_return,max_return), got '5,500,1'"
    )
    assert not (tmp_path / "fig").exists()


def test_plot_run_skips_a_torn_last_line(capsys, tmp_path):
    """A run being written (or killed) mid-line: the finished rows are plotted."""
    _returns(tmp_path / "run", "5,500,1,5")
    rc, lines, _ = heli(capsys, "plot", "--run", str(tmp_path / "run"), "--out", str(tmp_path / "fig"))
    assert rc == 0, lines
    assert (tmp_path / "fig" / "curve_run.png").stat().st_size > 1000


def test_a_failed_read_is_not_called_a_write(capsys, tmp_path, monkeypatch):
    """An OSError of a read (an unreadable returns.csv: no permission) is reported as a read, in one line,
    exit 1; a failed write says "cannot write" (the test above)."""
    import agents.sac.logs

    run = tmp_path / "run"
    run.mkdir()
    (run / "returns.csv").write_text("")

    def unreadable(path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(agents.sac.logs, "read_returns", unreadable)
    rc, lines, _ = heli(capsys, "plot", "--run", str(run), "--out", str(tmp_path / "figures"))
    assert rc == 1
    assert lines == [f"heli plot: error: cannot read {run / 'returns.csv'}: Permission denied"]
