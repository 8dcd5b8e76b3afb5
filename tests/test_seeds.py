"""Evaluation over many seeds, its interval and margins, and the seed-drawn conditions (`track`'s phase and
start, `start_jitter`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import heli_mj
from aero.state import POSITION_NED
from agents.checks import MAX_SEEDS, count_seeds, parse_seeds
from agents.evaluate import evaluate
from agents.metrics import margin_ratio, wilson_interval
from agents.robust import robust
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.starts import START_POINTS_NED


@pytest.mark.parametrize(
    "k, n, low, high",
    [(5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (27, 27, 0.8754, 1.0),
     (264, 270, 0.9524, 0.9898)],
)  # fmt: skip
def test_wilson_interval_on_known_counts(k, n, low, high):
    """The Wilson score interval, 95 %: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)."""
    z = 1.959963984540054
    p = k / n
    centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    expected = ((centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n))
    assert wilson_interval(k, n) == pytest.approx(expected, abs=1e-9)
    assert wilson_interval(k, n) == pytest.approx((low, high), abs=1e-4)


@pytest.mark.parametrize(
    "text, seeds", [("0-3", [0, 1, 2, 3]), ("7", [7]), ("0", [0]), ("7,2", [7, 2]), ("5-5", [5])]
)
def test_seed_specs(text, seeds):
    """Ranges and lists; a bare N is the one seed N (it was a count, seeds 0..N-1)."""
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "5-1", "1,1", "a-b", "-3", "0-99999999", f"0-{MAX_SEEDS}"])
def test_bad_seed_specs_are_one_line(text):
    with pytest.raises(ValueError, match="--seeds"):
        parse_seeds(text)


def test_a_count_of_seeds_needs_its_own_flag():
    assert count_seeds("3") == [0, 1, 2]
    for bad in ("0", "x", f"{MAX_SEEDS + 1}", "0-3"):
        with pytest.raises(ValueError, match="--num-seeds"):
            count_seeds(bad)


@pytest.mark.parametrize("flags, seeds", [(["--seeds", "7"], [7]), (["--num-seeds", "2"], [0, 1]),
                                          (["--seeds", "3,5"], [3, 5]), (["--seed", "4"], [4])])  # fmt: skip
def test_eval_and_robust_flags_read_seeds_and_counts(flags, seeds):
    from heli.cli import build_parser

    for command in ("eval", "robust"):
        args = build_parser().parse_args([command, *flags])
        assert (args.seeds or [args.seed]) == seeds


def test_bench_solve_seeds_and_count():
    from benchmarks.__main__ import build_parser

    assert build_parser().parse_args(["solve", "--seeds", "7"]).seeds == [7]
    assert build_parser().parse_args(["solve", "--num-seeds", "2"]).seeds == [0, 1]
    assert build_parser().parse_args(["solve"]).seeds == list(range(100, 110))


@pytest.fixture(scope="module")
def two_seeds() -> dict:
    return evaluate("lqr", "track", seed=[3, 5], duration_s=3.0, progress=False)[0]


def test_many_seed_document_keeps_every_episode_with_its_seed(two_seeds):
    doc = two_seeds
    assert doc["seeds"] == [3, 5] and "seed" not in doc and len(doc["episodes"]) == 54
    assert [e["seed"] for e in doc["episodes"]] == [3] * 27 + [5] * 27
    assert [(r["seed"], r["total"]) for r in doc["per_seed"]] == [(3, 27), (5, 27)]
    assert sum(r["success"] for r in doc["per_seed"]) == doc["summary"]["success"]
    s = doc["summary"]
    assert set(s) >= {"success", "total", "success_rate", "success_rate_ci95", "median_settle_time_s",
                      "p90_settle_time_s", "median_final_position_error_m", "p90_final_position_error_m",
                      "worst_window_position_error_m", "worst_window_yaw_error_deg", "worst", "crashes"}  # fmt: skip
    assert s["success_rate_ci95"] == pytest.approx(list(wilson_interval(s["success"], 54)))
    worst = max(doc["episodes"], key=margin_ratio)
    assert s["worst"]["seed"] == worst["seed"] and s["worst"]["start"] == worst["start"]
    json.dumps(doc, allow_nan=False)  # plain JSON


def test_a_seed_of_many_flies_as_that_seed_alone(two_seeds):
    one, _ = evaluate("lqr", "track", seed=5, duration_s=3.0, progress=False)
    assert "seeds" not in one and one["seed"] == 5
    mine = [e for e in two_seeds["episodes"] if e["seed"] == 5]
    for a, b in zip(one["episodes"], mine, strict=True):
        assert a["start"] == b["start"] and a["success"] == b["success"]
        assert a["final_position_error_m"] == pytest.approx(b["final_position_error_m"], rel=0, abs=1e-9)


def test_episode_margins_are_the_window_maxima():
    doc, flights = evaluate("lqr", "hover_wind", seed=0, keep_flights=True, progress=False)
    for e, f in zip(doc["episodes"], flights, strict=True):
        window = f.time_s >= f.time_s[-1] - 2.0 - 1e-9
        error = np.linalg.norm(f.position_error_ned, axis=1)[window]
        assert e["window_max_position_error_m"] == pytest.approx(error.max(), abs=1e-12)
        assert e["success"] == (margin_ratio(e) <= 1.0 + 1e-9)
    wins = [e for e in doc["episodes"] if e["success"]]
    assert doc["summary"]["worst_window_position_error_m"] == max(
        e["window_max_position_error_m"] for e in wins
    )


def test_robust_over_many_seeds():
    doc = robust("lqr", count=1, seed=[0, 2], factors="weather", progress=False)
    assert doc["seeds"] == [0, 2] and len(doc["episodes"]) == 54 and len(doc["per_seed"]) == 2
    alone = robust("lqr", count=1, seed=2, factors="weather", progress=False)
    assert [e["final_position_error_m"] for e in alone["episodes"]] == pytest.approx(
        [e["final_position_error_m"] for e in doc["episodes"] if e["seed"] == 2], rel=0, abs=1e-9
    )


def _first_states(task: str, seeds: list[int], **options) -> np.ndarray:
    benv = BatchedEnvironment(task, seeds=seeds, start=START_POINTS_NED[0], **options)
    benv.reset()
    return np.concatenate([benv.state()[:, POSITION_NED], benv.setpoint_ned()], axis=1)


def test_track_is_drawn_from_its_seed():
    """`track`'s seed moves where on the lap the reference starts and the start; one seed repeats."""
    a, b, again = (_first_states("track", [s]) for s in (1, 2, 1))
    np.testing.assert_array_equal(a, again)
    assert not np.allclose(a[:, 3:], b[:, 3:]) and not np.allclose(a[:, :3] - a[:, 3:], b[:, :3] - b[:, 3:])
    doc_a, _ = evaluate("lqr", "track", seed=1, duration_s=1.0, progress=False)
    doc_b, _ = evaluate("lqr", "track", seed=2, duration_s=1.0, progress=False)
    doc_again, _ = evaluate("lqr", "track", seed=1, duration_s=1.0, progress=False)
    assert doc_a["episodes"] == doc_again["episodes"] and doc_a["episodes"] != doc_b["episodes"]


def test_start_jitter_moves_the_starts_and_zero_leaves_them():
    exact = _first_states("hover", [1, 2])
    np.testing.assert_array_equal(exact[:, :3], np.tile(START_POINTS_NED[0], (2, 1)))
    np.testing.assert_array_equal(_first_states("hover", [1, 2], start_jitter=0.0), exact)
    moved = _first_states("hover", [1, 2], start_jitter=0.2)
    offsets = np.linalg.norm(moved[:, :3] - exact[:, :3], axis=1)
    assert np.all(offsets > 0) and np.all(offsets <= 0.2) and offsets[0] != offsets[1]
    env = heli_mj.load("hover", task_kwargs={"random": 1, "start_jitter": 0.2})  # the dm_control task too
    env.reset()
    assert np.linalg.norm(env.physics.position_ned() - env.task.start_ned) < 1e-12
    assert 0 < np.linalg.norm(env.task.start_ned - np.round(env.task.start_ned)) <= 0.2


@pytest.mark.parametrize("bad", [-0.1, 0.6, "x", True, float("nan")])
def test_bad_start_jitter_is_refused(bad):
    with pytest.raises(ValueError, match="start_jitter"):
        heli_mj.load("hover", task_kwargs={"start_jitter": bad})


def test_eval_cli_many_seeds_and_task_options(tmp_path, run_heli):
    path = tmp_path / "m.json"
    r = run_heli("eval", "--controller", "trim", "--seeds", "0-1", "--duration", "2.5",
                 "--task-options", '{"start_jitter": 0.1}', "--json", str(path))  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(path.read_text())
    assert doc["seeds"] == [0, 1] and doc["task_options"] == {"start_jitter": 0.1}
    assert "95 % interval" in r.stdout and "worst episode" in r.stdout
    assert r.stdout.splitlines()[0] == "heli eval trim on hover: 2 seeds 0-1, 54 episodes"  # before flying
    for args, message in ((["--seeds", "3-1"], "--seeds"), (["--seed", "1", "--seeds", "2"], "not allowed"),
                          (["--task-options", "{"], "--task-options"),
                          (["--task-options", '{"start_jitter": 9}'], "start_jitter")):  # fmt: skip
        r = run_heli("eval", "--duration", "0.3", *args)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and message in lines[0], r.stderr
