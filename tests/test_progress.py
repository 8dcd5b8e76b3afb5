"""Progress bars (tqdm on stderr, only on a terminal, --no-progress) and `heli --version`."""

from __future__ import annotations

import importlib.metadata
import sys

import pytest

import benchmarks.__main__ as benchmarks_main
from heli import cli
from heli.args import show_progress

RENDER = ["render", "--controller", "trim", "--start", "0,0,1", "--duration", "0.1", "--width", "64",
          "--height", "48"]  # fmt: skip


def test_version(run_heli):
    r = run_heli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"heli-mj {importlib.metadata.version('heli-mj')}"


@pytest.mark.parametrize("command", ["eval", "train", "record --out x.rrd", "render --out x.mp4",
                                     "plot", "tune", "demo", "robust", "export --controller sac:x.pt --out x.onnx"])  # fmt: skip
def test_every_command_takes_no_progress(command):
    args = cli.build_parser().parse_args([*command.split(), "--no-progress"])
    assert args.no_progress and not show_progress(args)


@pytest.mark.parametrize("command", ["sim", "train", "solve", "inference --controller sac:x --onnx x.onnx"])
def test_every_benchmark_takes_no_progress(command):
    args = benchmarks_main.build_parser().parse_args([*command.split(), "--no-progress"])
    assert args.no_progress and not show_progress(args)


def _terminal(monkeypatch) -> None:
    """The stderr capsys installed claims to be a terminal, as in an interactive shell (call in the test:
    capsys installs its stream for each test phase)."""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)


def test_render_and_record_show_their_phases_on_a_terminal(tmp_path, capsys, monkeypatch):
    _terminal(monkeypatch)
    assert cli.main([*RENDER, "--out", str(tmp_path / "f.mp4")]) == 0
    err = capsys.readouterr().err
    assert (
        "eval trim on hover" in err and "render:" in err and "0/5" in err
    )  # 4 steps of 0.03 s + the first sample
    assert cli.main(["record", *RENDER[1:-4], "--out", str(tmp_path / "f.rrd")]) == 0
    assert "record:" in capsys.readouterr().err


def test_no_bars_with_no_progress_or_off_a_terminal(tmp_path, capsys, monkeypatch):
    assert cli.main([*RENDER, "--out", str(tmp_path / "a.mp4")]) == 0  # capsys's stderr is no terminal
    assert capsys.readouterr().err == ""
    _terminal(monkeypatch)
    assert cli.main([*RENDER, "--out", str(tmp_path / "b.mp4"), "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def test_bench_shows_its_rounds(capsys):
    from benchmarks.sim import bench_batched, bench_sim

    doc = bench_sim(repeats=2, min_time_s=0.01, pin_core=False, progress=True)
    assert len(doc["samples"]["host_physics_steps_per_s"]) == 2
    batched = bench_batched(
        ns=(1,), repeats=1, min_time_s=0.01, pin_core=False, progress=True, compiled_aero=False
    )
    # the aero's share timed inside the simulator's own steps: a part of them, so above 0 and finite
    assert 0 < batched["aero_over_rest_of_flown_step"] < 100
    err = capsys.readouterr().err
    assert "bench sim:" in err and "0/2" in err and "bench batched:" in err


def test_training_evaluations_show_progress(monkeypatch):
    from agents.sac import evaluator
    from agents.sac.config import preset_config
    from agents.sac.policy import build_actor_net

    seen = []
    monkeypatch.setattr(evaluator, "evaluate", lambda *a, **k: (seen.append(k["progress"]), ({}, []))[1])
    cfg = preset_config("fast")
    evaluator.evaluate_actor(_TinyNet(), {"obs_keys": [], "obs_scale": []}, cfg, progress=True)
    evaluator.evaluate_actor(_TinyNet(), {"obs_keys": [], "obs_scale": []}, cfg)
    # in the training process (--eval-workers 0) the evaluation shows its bar when asked
    net, policy_cfg = build_actor_net(3, 2, (4,)), {"obs_dim": 3, "action_dim": 2, "hidden": [4]}
    evaluator.Evaluations(0, progress=True).start(
        net.state_dict(), {**policy_cfg, "obs_keys": [], "obs_scale": []}, cfg
    )
    assert seen == [True, False, True]


class _TinyNet:
    def eval(self):
        return self
