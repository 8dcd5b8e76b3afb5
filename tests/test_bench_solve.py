"""`python -m benchmarks solve`: time to solve over seeds, and the stop at a good hover it relies on."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest
from helpers import run_module

from agents.sac.config import preset_config
from agents.sac.train import stops_on_success
from benchmarks.solve import _milestones, _over_floor, floor_s, format_solve


def _evals(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def _row(frames, success, settle, t):
    return {"frames": frames, "updates": frames // 16, "wall_s": t - 1, "unix_time_s": 1000.0 + t,
            "summary": {"success": success, "total": 27, "max_settle_time_s": settle}}  # fmt: skip


def test_milestones_are_the_first_27_and_the_first_good_hover(tmp_path):
    evals = _evals(tmp_path / "e.jsonl", [_row(2048, 20, None, 10), _row(4096, 27, 4.0, 20),
                                          _row(6144, 26, 2.0, 30), _row(8192, 27, 2.5, 40)])  # fmt: skip
    m = _milestones(evals, 1000.0, good_settle_s=2.88)
    assert (m["first_27_frames"], m["first_27_s"]) == (4096, 20.0)
    assert (m["good_frames"], m["good_s"], m["good_max_settle_s"]) == (8192, 40.0, 2.5)
    assert (m["first_27_updates"], m["good_updates"]) == (256, 512)
    never = _milestones(_evals(tmp_path / "n.jsonl", [_row(2048, 26, 1.0, 5)]), 1000.0, 2.88)
    assert never["first_27_frames"] is None and never["good_s"] is None


def test_a_milestone_over_its_floor_is_the_floor_seconds_of_its_updates_and_steps_over_the_measured():
    floor = {"envs": 32, "update_floor_s": 1e-4, "control_step_floor_s": 2e-5}
    # 4,096 frames of 32 helicopters are 128 control steps: 256 updates x 0.1 ms + 128 x 0.02 ms = 28.16 ms
    assert floor_s(floor, 4096, 256) == pytest.approx(0.02816)
    row = {"first_27_frames": 4096, "first_27_updates": 256, "first_27_s": 20.0,
           "good_frames": None, "good_updates": None, "good_s": None}  # fmt: skip
    ratios = _over_floor(row, floor)
    assert ratios["first_27_over_floor"] == pytest.approx(0.02816 / 20.0)
    assert ratios["good_floor_s"] is None and ratios["good_over_floor"] is None  # never reached
    old_row = {**row, "first_27_updates": None}  # an evals.jsonl of before its rows counted updates
    assert _over_floor(old_row, floor)["first_27_over_floor"] is None


@pytest.mark.parametrize(
    "stop_settle, best, stops",
    [(None, {"success": 27, "total": 27, "max_settle_time_s": 4.0}, True),
     (2.9, {"success": 27, "total": 27, "max_settle_time_s": 4.0}, False),
     (2.9, {"success": 27, "total": 27, "max_settle_time_s": 2.5}, True)],
)  # fmt: skip
def test_stop_on_success_waits_for_a_good_hover_with_stop_settle(stop_settle, best, stops):
    cfg = preset_config("minute", stop_settle=stop_settle)
    assert stops_on_success(cfg, {"frames": 1}, {"summary": best}) is stops
    assert stops_on_success(cfg, None, {"summary": best}) is False


def test_bench_solve_cli_runs_each_seed_as_a_whole_process(tmp_path):
    out, path = tmp_path / "solve", tmp_path / "solve.json"
    args = (
        "benchmarks",
        "solve",
        "--preset",
        "minute",
        "--seeds",
        "5,2",
        "--frames",
        "2048",
        "--eval-workers",
        "0",
        "--no-compile",
        "--out",
        str(out),
    )
    r = run_module(*args, "--json", str(path))
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(path.read_text())
    assert doc["seeds"] == [5, 2] and [row["seed"] for row in doc["runs"]] == [5, 2]
    assert doc["good_settle_s"] == pytest.approx(1.5 * doc["lqr_max_settle_s"])
    for row in doc["runs"]:
        assert row["exit_status"] == 0 and row["whole_process_s"] > 0
        assert (out / f"minute_seed{row['seed']}" / "evals.jsonl").is_file()
        config = json.loads((out / f"minute_seed{row['seed']}" / "config.json").read_text())
        assert config["eval_workers"] == 0 and config["compile"] is False  # both reached heli train
    assert set(doc["summary"]["first_27_s"]) == {"reached", "median", "q25", "q75", "max"}
    floor = doc["floor"]  # measured on this CPU: a fraction of a millisecond an update and a step
    assert (
        floor["envs"] == 32
        and 0 < floor["update_floor_s"] < 1e-3
        and 0 < floor["control_step_floor_s"] < 1e-3
    )
    assert "first_27_over_floor" in doc["summary"] and "of its floor" in r.stdout
    assert "to a good hover" in format_solve(doc) and "to a good hover" in r.stdout
    r = run_module(*args)  # the run folders exist now: refused in one line, nothing overwritten
    assert r.returncode == 2 and "exists already" in r.stderr and "Traceback" not in r.stderr


def test_busy_process_runs_beside_the_block_and_is_gone_after():
    from benchmarks.solve import busy_process

    with busy_process() as proc:
        time.sleep(0.3)
        assert proc.poll() is None  # alive, spinning
        assert cpu_seconds(proc.pid) > 0.05
    assert proc.poll() is not None
    with busy_process(False) as none:
        assert none is None


def cpu_seconds(pid: int) -> float:
    """The CPU seconds (user + system) a Linux process has used, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
