"""The evaluation harness, the controllers and `heli eval` as a user runs it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import heli_mj
from aero.state import POSITION_NED
from agents.controllers import LQRController, make_controller
from agents.errors import CheckpointError
from agents.evaluate import evaluate, format_table
from agents.sac.policy import build_actor_net, save_policy
from heli_mj.flight import AERO_FIELDS, fly


@pytest.fixture(scope="module")
def lqr_hover() -> dict:
    return evaluate("lqr", "hover", progress=False)[0]


def test_lqr_succeeds_from_all_27_starts_settling_near_2_s(lqr_hover):
    s = lqr_hover["summary"]
    assert s["success"] == 27 and s["total"] == 27
    assert 1.5 <= s["max_settle_time_s"] <= 2.5
    assert not any(e["crashed"] for e in lqr_hover["episodes"])


def test_lqr_hover_wind_is_reported():
    doc, _ = evaluate("lqr", "hover_wind", progress=False)
    assert len(doc["episodes"]) == 27
    assert doc["summary"]["success"] >= 20  # its numpy prototype held 26/27 (docs/DESIGN.md)


def test_trim_is_the_floor_failing_most_starts_without_crashing():
    doc, _ = evaluate("trim", "hover", progress=False)
    assert doc["summary"]["success"] <= 3  # only the centre start is already at the set-point
    assert not any(e["crashed"] for e in doc["episodes"])


def test_lqr_is_stable_in_discrete_time():
    env = heli_mj.load("hover")
    lqr = make_controller("lqr", env)
    assert isinstance(lqr, LQRController)
    assert lqr.closed_loop_spectral_radius < 1.0
    assert lqr.gain.shape == (4, 16)


def test_fly_records_a_consistent_flight():
    env = heli_mj.load("hover_wind", task_kwargs={"random": 0, "start": (1.0, -1.0, 0.0), "reward": "thesis"})
    flight = fly(env, make_controller("lqr", env).act)
    n = len(flight.reward)
    assert n == 266 and flight.state.shape == (n + 1, 16) and flight.controls.shape == (n, 4)
    assert flight.time_s[-1] == pytest.approx(7.98)
    np.testing.assert_allclose(flight.state[0, POSITION_NED], [1.0, -1.0, 0.0])
    total = sum(flight.reward_terms.values())
    np.testing.assert_allclose(total, flight.reward)
    assert set(flight.aero) == set(AERO_FIELDS)
    assert flight.aero["thrust_n"][0] == pytest.approx(117.755, abs=1e-2)
    assert np.ptp(flight.wind_ned[:, 0]) > 0  # the wind was recorded as it changed
    assert flight.task == "hover_wind" and not flight.crashed


def test_table_lists_every_start(lqr_hover):
    table = format_table(lqr_hover)
    assert table.count("\n") >= 27 + 3
    assert "success 27/27" in table


def _random_policy_file(path, env, keys: list[str], action_mode: str, hidden: tuple[int, ...]):
    """A policy file of a randomly initialised actor (torch seed 0) for env's `keys`; returns its net."""
    obs_dim = sum(int(np.prod(env.observation_spec()[k].shape)) for k in keys)
    action_dim = 4 if action_mode == "direct" else 12
    torch.manual_seed(0)
    net = build_actor_net(obs_dim, action_dim, hidden)
    cfg = {"obs_dim": obs_dim, "action_dim": action_dim, "hidden": list(hidden), "obs_keys": keys,
           "obs_scale": [1.0] * obs_dim, "action_mode": action_mode, "task": "hover"}  # fmt: skip
    save_policy(path, net, cfg)
    return net


def test_sac_policy_file_round_trip(tmp_path):
    env = heli_mj.load("hover")
    keys = list(env.observation_spec())
    path = tmp_path / "p.pt"
    net = _random_policy_file(path, env, keys, "direct", (32, 32))
    policy = make_controller(f"sac:{path}", env)
    ts = env.reset()
    action = policy.act(ts.observation)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1)
    out = net(torch.as_tensor(np.concatenate([ts.observation[k] for k in keys]), dtype=torch.float32))
    np.testing.assert_allclose(action, torch.tanh(out[:4]).detach().numpy(), rtol=1e-6)
    gains_env = heli_mj.load("hover", task_kwargs={"action_mode": "gains"})
    with pytest.raises(CheckpointError, match="12"):
        make_controller(f"sac:{path}", gains_env)


def test_eval_cli_writes_the_contract_json(tmp_path, run_heli):
    path = tmp_path / "e.json"
    r = run_heli("eval", "--controller", "trim", "--task", "hover", "--duration", "3", "--json", str(path))
    assert r.returncode == 0, r.stderr
    doc = json.loads(path.read_text())
    assert doc["task"] == "hover" and doc["controller"] == "trim" and len(doc["episodes"]) == 27
    assert set(doc["episodes"][0]) >= {"start", "crashed", "success", "settle_time_s", "final_position_error_m",
                                       "max_yaw_error_deg", "overshoot_m", "control_effort", "chatter", "return"}  # fmt: skip
    assert set(doc["summary"]) >= {"success", "total", "success_rate", "max_settle_time_s",
                                   "mean_settle_time_s", "max_yaw_error_deg", "mean_chatter"}  # fmt: skip
    assert doc["duration_s"] == pytest.approx(3.0, abs=0.03)
    assert "success" in r.stdout and "+1 +1 +1" in r.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--controller", "pid"], "unknown controller"),
        (["--task", "loop"], "unknown task"),
        (["--controller", "sac:/no/such/file.pt"], "no checkpoint"),
        (["--controller", "sac:CORRUPT"], "cannot read checkpoint"),
        (["--duration", "-1"], "--duration"),
    ],
)
def test_eval_cli_bad_input_is_one_line_no_traceback(tmp_path, args, message, run_heli):
    corrupt = tmp_path / "c.pt"
    corrupt.write_bytes(b"\x80\x02not a checkpoint")
    args = [a.replace("CORRUPT", str(corrupt)) for a in args]
    r = run_heli("eval", *args)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1 and message in lines[0], r.stderr


def test_lqr_tracks_the_figure_eight():
    """On `track` the LQR feeds back the error to the moving reference, with stiffer position weights."""
    env = heli_mj.load("track")
    lqr = make_controller("lqr", env)
    assert lqr.state_weights[POSITION_NED].min() > 20 and lqr.closed_loop_spectral_radius < 1
    doc, _ = evaluate("lqr", "track", progress=False)
    assert doc["summary"]["success"] >= 25
    assert doc["summary"]["median_final_position_error_m"] < 0.1


def test_the_demo_flies_the_shipped_policy():
    """`heli demo` flies policies/heli_sac.pt; what it is claimed to fly is checked in tests/test_claims.py."""
    from heli.demo import SHIPPED_POLICY, best_controller

    assert SHIPPED_POLICY.is_file() and best_controller() == f"sac:{SHIPPED_POLICY}"


def test_a_gains_policy_file_names_its_mode():
    from agents.controllers import open_controller

    path = Path(__file__).resolve().parents[1] / "policies" / "hover_sac_gains.pt"
    assert open_controller(f"sac:{path}").task_options == {"action_mode": "gains"}


@pytest.mark.parametrize("task", heli_mj.TASKS)
def test_batched_and_sequential_evaluations_agree(task):
    """The 27 starts flown as one batched environment and one by one through dm_control: the same
    successes, settle times, final errors, yaw errors and returns (to 1e-9)."""
    batched, flights_b = evaluate("lqr", task, progress=False, keep_flights=True)
    sequential, flights_s = evaluate("lqr", task, progress=False, keep_flights=True, batched=False)
    assert batched["summary"]["success"] == sequential["summary"]["success"] >= 25
    for eb, es in zip(batched["episodes"], sequential["episodes"], strict=True):
        assert (
            eb["start"] == es["start"] and eb["success"] == es["success"] and eb["crashed"] == es["crashed"]
        )
        for key in ("settle_time_s", "final_position_error_m", "max_yaw_error_deg", "overshoot_m", "return"):
            if es[key] is None:
                assert eb[key] is None, key
            else:
                assert eb[key] == pytest.approx(es[key], rel=0, abs=1e-9), key
    for fb, fs in zip(flights_b, flights_s, strict=True):
        assert fb.state.shape == fs.state.shape
        np.testing.assert_allclose(fb.state, fs.state, rtol=0, atol=1e-9)
        for name in AERO_FIELDS:
            np.testing.assert_allclose(fb.aero[name], fs.aero[name], rtol=0, atol=1e-6)


def test_eval_sequential_flag_gives_the_same_json(tmp_path, run_heli):
    docs = []
    for flag in ([], ["--sequential"]):
        path = tmp_path / f"eval{len(flag)}.json"
        r = run_heli(
            "eval",
            "--controller",
            "lqr",
            "--task",
            "hover_wind",
            "--duration",
            "2.5",
            "--json",
            str(path),
            *flag,
        )
        assert r.returncode == 0, r.stderr[-2000:]
        docs.append(json.loads(path.read_text()))
    assert docs[0]["summary"]["success"] == docs[1]["summary"]["success"]
    for eb, es in zip(docs[0]["episodes"], docs[1]["episodes"], strict=True):
        assert eb["final_position_error_m"] == pytest.approx(es["final_position_error_m"], rel=0, abs=1e-9)


def test_a_gains_policy_flies_in_the_mode_its_file_names(tmp_path):
    """`heli eval` / `heli robust` take the action mode from the policy file (.pt and its ONNX export)."""
    from agents.controllers import open_controller
    from agents.robust import robust
    from agents.sac.export import export_onnx

    env = heli_mj.load("hover")
    path = tmp_path / "g.pt"
    _random_policy_file(
        path, env, ["position_error", "velocity_body", "euler", "controls"], "gains", (16, 16)
    )
    onnx_path = tmp_path / "g.onnx"
    export_onnx(path, onnx_path)
    needs = [open_controller(f"sac:{path}").task_options, open_controller(f"onnx:{onnx_path}").task_options]
    assert needs == [{"action_mode": "gains"}] * 2 and open_controller("lqr").task_options == {}
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        open_controller(f"sac:{tmp_path / 'none.pt'}")
    doc, _ = evaluate(f"sac:{path}", "hover", duration_s=0.3, progress=False)  # no action_mode given
    assert len(doc["episodes"]) == 27
    doc_onnx, _ = evaluate(f"onnx:{onnx_path}", "hover", duration_s=0.3, progress=False)
    assert [e["final_position_error_m"] for e in doc_onnx["episodes"]] == pytest.approx(
        [e["final_position_error_m"] for e in doc["episodes"]], abs=1e-4
    )
    with pytest.raises(CheckpointError, match="12 actions"):  # an explicit mode still wins, and is checked
        evaluate(
            f"sac:{path}", "hover", duration_s=0.3, task_kwargs={"action_mode": "direct"}, progress=False
        )
    assert robust(f"sac:{path}", count=1, factors="actuators", progress=False)["summary"]["total"] == 27
