"""`heli robust`: the robustness benchmark through the command line and its summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.metrics import many_summary
from agents.robust import robust
from heli_mj.tasks import BENCHMARK_FACTORS


def test_robust_cli_writes_the_documented_json(tmp_path, run_heli):
    out = tmp_path / "robust.json"
    r = run_heli("robust", "--controller", "lqr", "--count", "2", "--seed", "3", "--json", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "success" in r.stdout and "p90 final error" in r.stdout
    doc = json.loads(out.read_text())
    assert (doc["controller"], doc["seed"], doc["count"], doc["spread"]) == ("lqr", 3, 2, 0.2)
    assert len(doc["episodes"]) == 54
    for key in (
        "success",
        "total",
        "success_rate",
        "crashes",
        "median_settle_time_s",
        "p90_final_position_error_m",
    ):
        assert key in doc["summary"], key
    frames = [e["airframe"] for e in doc["episodes"]]
    assert frames[0] == frames[26] and frames[0] != frames[27]  # one airframe per group of 27 starts
    assert 0.8 * 11.5 <= frames[0]["mass_kg"] <= 1.2 * 11.5


def test_each_factor_alone_and_all_together_cost_the_lqr_successes():
    """The nominal airframe in still air with ideal parts is LQR's 27/27; each factor alone costs at most a
    little; all of them together cost more than any one of them."""
    alone = {
        f: robust("lqr", count=1, seed=1, factors=f, progress=False)["summary"] for f in BENCHMARK_FACTORS
    }
    together = robust("lqr", count=1, seed=1, progress=False)["summary"]
    assert together["success"] <= min(s["success"] for s in alone.values())
    assert together["p90_final_position_error_m"] > max(
        s["p90_final_position_error_m"] for s in alone.values()
    )
    assert alone["actuators"]["success"] == 27


def test_many_episode_summary_statistics():
    episodes = [
        {"success": i % 2 == 0, "crashed": i == 3, "settle_time_s": None if i == 3 else float(i),
         "final_position_error_m": 0.01 * i, "max_yaw_error_deg": 1.0, "chatter": 0.0, "return": 1.0}
        for i in range(10)
    ]  # fmt: skip
    s = many_summary(episodes)
    assert s["crashes"] == 1 and s["success"] == 5
    assert s["median_settle_time_s"] == pytest.approx(np.median([0, 1, 2, 4, 5, 6, 7, 8, 9]))
    assert s["p90_final_position_error_m"] == pytest.approx(np.percentile(0.01 * np.arange(10), 90))


@pytest.mark.parametrize(("args", "message"), [
    (["--count", "0"], "count"),
    (["--spread", "1.5"], "spread"),
    (["--controller", "pid"], "unknown controller"),
    (["--controller", "sac:/nonexistent.pt"], "no checkpoint"),
])  # fmt: skip
def test_robust_bad_input_is_one_line(args, message, run_heli):
    r = run_heli("robust", *args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
