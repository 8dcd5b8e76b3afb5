"""`heli train` through the real command line: a smoke run, evaluation of its policy, interrupt and resume."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
import torch
from helpers import TRAIN_TINY, heli, signal_after_first_checkpoint

from agents.sac.config import preset_config
from agents.sac.logs import RETURNS_HEADER
from agents.sac.presets import PRESETS
from agents.sac.sac import thesis_alpha

TINY = TRAIN_TINY


def test_smoke_train_then_eval(tmp_path, run_heli):
    out = tmp_path / "run"
    r = run_heli(
        "train", "--frames", "550", "--eval-every", "300", "--out", str(out), *TINY, "--eval-workers", "1"
    )
    assert r.returncode == 0, r.stderr[-2000:]
    # said before it starts, and nothing else: no TorchRL warning or log line
    assert (
        r.stderr
        == "heli train: --frames 550 rounds up to 600, whole collections of 100 frames (--frames-per-batch)\n"
    )
    assert re.fullmatch(r"trained 600 frames, \d+ updates in \d+ s; best eval \d+/27 \(max settle (-|\d+\.\d\d) s\); "
                        r"(never 27/27|first 27/27 at [\d,]+ frames, \d+ s)\nrun folder: .*\n", r.stdout), r.stdout  # fmt: skip
    for name in ("config.json", "returns.csv", "evals.jsonl", "curve.png", "policy_best.pt", "policy_last.pt",
                 "checkpoint.pt", "summary.json"):  # fmt: skip
        assert (out / name).is_file(), name
    assert any((out / "log").rglob("*.csv"))  # TorchRL's CSV logger
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 600 and summary["updates"] > 0
    evals = [json.loads(line) for line in (out / "evals.jsonl").read_text().splitlines()]
    assert [e["frames"] for e in evals] == [300, 600]
    assert 0 < evals[0]["updates"] < evals[1]["updates"] == summary["updates"]  # the weights' updates
    assert all(e["summary"]["total"] == 27 for e in evals)
    # The checkpoint loads without executing code, and the policy is a heli eval controller.
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["counters"]["frames"] == 600
    r = run_heli("eval", "--controller", f"sac:{out / 'policy_best.pt'}", "--duration", "1")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "success" in r.stdout
    # The same folder again is refused rather than overwritten.
    r = run_heli("train", "--frames", "600", "--out", str(out), *TINY)
    assert r.returncode == 2 and "--resume" in r.stderr and "Traceback" not in r.stderr
    # Its evaluations ran in a worker process (--eval-workers 1, the default); in the training process (TINY's
    # --eval-workers 0) the run is the same: the same evaluations of the same weights, the same best policy.
    inline = tmp_path / "inline"
    r = run_heli("train", "--frames", "550", "--eval-every", "300", "--out", str(inline), *TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [json.loads(line) for line in (inline / "evals.jsonl").read_text().splitlines()]
    assert [(e["frames"], e["updates"], e["summary"]) for e in rows] == [
        (e["frames"], e["updates"], e["summary"]) for e in evals
    ]
    ours, theirs = (torch.load(d / "policy_best.pt", weights_only=True)["actor"] for d in (out, inline))
    assert all(torch.equal(ours[k], theirs[k]) for k in ours)


def test_interrupted_run_resumes_from_saved_counters(tmp_path, run_heli, heli_exe):
    out, frames = tmp_path / "run", 1500  # the first checkpoint comes at 300 frames, the Ctrl-C 1 s after it
    args = [
        heli_exe,
        "train",
        "--frames",
        str(frames),
        "--eval-every",
        "300",
        "--out",
        str(out),
        *TINY,
        "--eval-workers",
        "1",
    ]
    proc, err = signal_after_first_checkpoint(
        args, out, signal.SIGINT
    )  # Ctrl-C, as a terminal sends it: to the evaluation worker too
    assert proc.returncode == 130, err[-2000:]
    assert "--resume" in err and "Traceback" not in err
    saved = torch.load(out / "checkpoint.pt", weights_only=True)["counters"]
    assert 0 < saved["frames"] < frames
    iterations_before = (out / "returns.csv").read_text().splitlines()
    r = run_heli("train", "--resume", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    final = torch.load(out / "checkpoint.pt", weights_only=True)["counters"]
    assert final["frames"] == frames
    assert final["iteration"] == saved["iteration"] + (frames - saved["frames"]) // 100
    assert final["updates"] > saved["updates"]
    rows = (out / "returns.csv").read_text().splitlines()
    assert rows[: len(iterations_before)] == iterations_before  # history kept, appended to
    resumed_iters = [int(r.split(",")[0]) for r in rows[len(iterations_before) :]]
    assert resumed_iters and min(resumed_iters) > saved["iteration"] - 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == frames


@pytest.mark.parametrize(
    "args, message",
    [
        (["--resume", "/no/such/run"], "not a heli train run folder"),
        (["--preset", "slow"], "invalid choice"),
        (["--actor-hidden", "12,x"], "comma-separated integers"),
        (["--envs", "4", "--nominal-envs", "4"], "--nominal-envs must be 0 or between 1 and --envs - 1 (3)"),
    ],
)
def test_train_bad_input_is_one_line(args, message, run_heli):
    r = run_heli("train", *args)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert message in r.stderr


def test_corrupt_checkpoint_resume_is_one_line(tmp_path, run_heli):
    (tmp_path / "config.json").write_text(json.dumps(preset_config("fast").to_json()))
    (tmp_path / "checkpoint.pt").write_bytes(b"truncated")
    r = run_heli("train", "--resume", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "cannot read checkpoint" in r.stderr


def test_paper_preset_is_the_thesis_table():
    cfg = preset_config("paper")
    assert cfg.actor_hidden == (128, 128) and cfg.critic_hidden == (256, 256)
    assert cfg.batch_size == 2048 and cfg.lr == 3e-3 and cfg.gamma == 0.99 and cfg.tau == 5e-3
    assert (cfg.log_std_min, cfg.log_std_max) == (-20.0, 1.0) and cfg.action_mode == "gains"
    assert thesis_alpha(0) == 3.0 and thesis_alpha(100) == pytest.approx(3.0 * 2.718281828**-0.9)
    # the --preset choices of heli train and tune
    assert set(PRESETS) == {"fast", "minute", "paper", "quick", "robust", "flight"}


def test_two_collection_workers(tmp_path, run_heli):
    """`--workers 2`: TorchRL's MultiSyncCollector steps two environment processes."""
    out = tmp_path / "run"
    r = run_heli(
        "train", "--frames", "400", "--eval-every", "400", "--workers", "2", "--out", str(out), *TINY
    )
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 400 and summary["updates"] > 0
    assert json.loads((out / "config.json").read_text())["workers"] == 2


def test_paper_preset_runs_with_the_thesis_temperature(tmp_path, run_heli):
    """`--preset paper`: gains actions and alpha = 3 e^(-0.009 i) set every iteration i (logged by TorchRL)."""
    out = tmp_path / "run"
    r = run_heli("train", "--preset", "paper", "--frames", "500", "--eval-every", "500", "--out", str(out),
                 "--batch-size", "32", "--actor-hidden", "16,16", "--critic-hidden", "16,16",
                 "--frames-per-batch", "100", "--init-random-frames", "200", "--threads", "1")  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["action_mode"] == "gains" and cfg["alpha_schedule"] == "thesis" and cfg["lr"] == 3e-3
    rows = [line.split(",") for line in next((out / "log").rglob("alpha.csv")).read_text().split()]
    assert rows
    for frames, alpha in rows:
        assert float(alpha) == pytest.approx(thesis_alpha(int(frames) // 100), rel=1e-5)


def test_resume_drops_logs_written_after_the_checkpoint(tmp_path, run_heli):
    """A run killed (not Ctrl-C) after its last checkpoint leaves log rows the resumed run must not repeat."""
    out = tmp_path / "run"
    r = run_heli("train", "--frames", "400", "--eval-every", "400", "--out", str(out), *TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    with (out / "returns.csv").open("a") as f:
        f.write("99,9900,1,1.0,0.0,1.0,1.0\n")  # as if logged after the checkpoint, then killed
    with (out / "evals.jsonl").open("a") as f:
        f.write(json.dumps({"frames": 9900, "wall_s": 1.0, "summary": {}}) + "\n")
    r = run_heli("train", "--resume", str(out), "--frames", "600")
    assert r.returncode == 0, r.stderr[-2000:]
    frames = [int(row.split(",")[1]) for row in (out / "returns.csv").read_text().splitlines()[1:]]
    assert 9900 not in frames and frames == sorted(frames) and max(frames) == 600
    evals = [json.loads(line)["frames"] for line in (out / "evals.jsonl").read_text().splitlines()]
    assert evals == [400, 600]


def test_train_collects_from_the_batched_environment(tmp_path, run_heli):
    """--envs 4: the frames come from one BatchedHelicopterEnv of 4 helicopters, and the run folder and its
    policy are those of any run."""
    out = tmp_path / "run"
    r = run_heli("train", "--task", "recover", "--envs", "4", "--frames", "400", "--eval-every", "400",
                 "--out", str(out), *TINY)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 400
    assert json.loads((out / "config.json").read_text())["envs"] == 4
    r = run_heli(
        "eval", "--controller", f"sac:{out / 'policy_last.pt'}", "--task", "recover", "--duration", "0.3"
    )
    assert r.returncode == 0, r.stderr[-2000:]


def test_bench_spread_report_warns_when_rounds_disagree():
    from benchmarks.timing import BUSY_SPREAD, spread_report

    calm = spread_report({"updates_per_s": [100.0, 110.0, 105.0]})
    assert "warning" not in calm and calm["updates_per_s_spread"] == pytest.approx(1.1)
    busy = spread_report({"updates_per_s": [1.0, 144.0], "other": [10.0, 10.5]})
    assert busy["updates_per_s_spread"] == 144.0 > BUSY_SPREAD
    assert (
        "too busy" in busy["warning"]
        and "updates_per_s" in busy["warning"]
        and "other" not in busy["warning"]
    )


def test_training_defaults_to_one_torch_thread():
    assert preset_config("fast").threads == 1
    code = "import torch; from agents.sac.sac import set_threads; set_threads(1); print(torch.get_num_threads(), torch.get_num_interop_threads())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "1"]


def test_init_from_starts_from_another_runs_networks(tmp_path, run_heli):
    """--init-from: the networks of another run (a curriculum's first stage), not its counters; networks of
    another observation size are refused in one line, before a run folder is made."""
    first = tmp_path / "first"
    r = run_heli("train", "--observe-integral", "--frames", "300", "--out", str(first), *TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    second = tmp_path / "second"  # all its frames random: no update, so its actor is the first run's
    r = run_heli("train", "--observe-integral", "--init-from", str(first), "--frames", "200", "--out", str(second),
                 *TINY, "--init-random-frames", "300")  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads((second / "summary.json").read_text())["updates"] == 0
    a, b = (torch.load(run / "policy_last.pt", weights_only=True) for run in (first, second))
    assert "error_integral" in a["config"]["obs_keys"] and a["actor"].keys() == b["actor"].keys()
    assert all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])
    r = run_heli(
        "train", "--init-from", str(first), "--frames", "200", "--out", str(tmp_path / "third"), *TINY
    )
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "do not fit" in r.stderr.strip().splitlines()[-1] and not (tmp_path / "third").exists()


def test_privileged_critic_sees_the_hidden_state_and_the_policy_does_not(tmp_path, run_heli):
    """--privileged-critic: the critics take the observation, the action and `privileged`; the saved policy
    takes only the observation, so it flies without the hidden state. It needs the batched environment."""
    from heli_mj.batched_env import PRIVILEGED_SIZE

    out = tmp_path / "run"
    r = run_heli("train", "--privileged-critic", "--envs", "2", "--task-options", '{"sensors": "typical"}',
                 "--frames", "400", "--eval-every", "400", "--out", str(out), *TINY)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    state = torch.load(out / "checkpoint.pt", weights_only=False)["loss"]
    policy = torch.load(out / "policy_last.pt", weights_only=True)
    obs_dim = policy["config"]["obs_dim"]
    critic_in = [
        v.shape[-1] for k, v in state.items() if k.startswith("qvalue_network_params") and v.ndim == 3
    ]
    assert critic_in[0] == obs_dim + 4 + PRIVILEGED_SIZE
    assert "privileged" not in policy["config"]["obs_keys"]
    r = run_heli("train", "--privileged-critic", "--frames", "200", "--out", str(tmp_path / "single"), *TINY)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "--envs" in r.stderr.strip().splitlines()[-1] and not (tmp_path / "single").exists()


def test_minute_preset_trains_as_documented(tmp_path, run_heli):
    """`--preset minute` as a user runs it, for two of its batches: 32 batched helicopters give 2,048 frames per
    batch, each followed by 128 SAC updates (one per 16 frames) and a 27-start evaluation."""
    out = tmp_path / "run"
    r = run_heli("train", "--preset", "minute", "--frames", "4096", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["frames"], summary["updates"]) == (4096, 256)
    evals = [json.loads(line)["frames"] for line in (out / "evals.jsonl").read_text().splitlines()]
    assert evals == [2048, 4096]
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["envs"], cfg["actor_hidden"], cfg["critic_hidden"]) == (32, [64, 64], [64, 64])


def test_a_run_in_which_no_episode_ends_finishes_without_a_curve(tmp_path, run_heli):
    """100 envs of 2 steps each: no episode ends, so there is no return to plot (it used to exit 2)."""
    out = tmp_path / "run"
    r = run_heli(
        "train", "--frames", "200", "--envs", "100", "--eval-every", "100000", "--out", str(out), *TINY
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "summary.json").is_file() and (out / "checkpoint.pt").is_file()
    assert (out / "returns.csv").read_text() == RETURNS_HEADER and not (out / "curve.png").exists()


def test_ctrl_c_before_the_first_checkpoint_says_there_is_nothing_to_resume(capsys, monkeypatch, tmp_path):
    import agents.sac.train

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.sac.train, "_build", interrupted)
    rc, lines, _ = heli(capsys, "train", "--frames", "200", "--out", str(tmp_path / "run"), *TINY)
    assert rc == 130 and lines == ["heli train: interrupted; before its first checkpoint: nothing to resume"]
    assert not (tmp_path / "run").exists()  # and no empty run folder is left


def test_a_second_ctrl_c_that_torchrl_wraps_is_one_line(capsys, monkeypatch, tmp_path):
    """A second Ctrl-C lands inside TorchRL's update, which raises its own RuntimeError from it (a 90-line
    traceback, exit 1): it is an interruption like the first."""
    import agents.sac.train

    def torchrl_update(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as e:
            raise RuntimeError("error in the compiled update") from e

    monkeypatch.setattr(agents.sac.train, "train", torchrl_update)
    rc, lines, _ = heli(capsys, "train", "--frames", "200", "--out", str(tmp_path / "run"), *TINY)
    assert rc == 130 and lines == ["heli train: interrupted; before its first checkpoint: nothing to resume"]
    monkeypatch.setattr(
        agents.sac.train, "train", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("a bug"))
    )
    with pytest.raises(RuntimeError, match="a bug"):  # any other RuntimeError is not taken for one
        heli(capsys, "train", "--frames", "200", "--out", str(tmp_path / "run"), *TINY)


def test_the_evaluation_worker_ends_with_a_killed_training_process():
    """A training process killed outright (no clean-up) takes its evaluation worker with it."""
    code = ("import os, signal; from agents.sac.evaluator import Evaluations; e = Evaluations(1); "
            "print(e._pool.submit(os.getpid).result(), flush=True); os.kill(os.getpid(), signal.SIGKILL)")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == -signal.SIGKILL, r.stderr[-2000:]
    worker = int(r.stdout.split()[0])
    deadline = time.time() + 20
    while os.path.exists(f"/proc/{worker}") and time.time() < deadline:
        time.sleep(0.1)
    assert not os.path.exists(f"/proc/{worker}")
