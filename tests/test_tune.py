"""`heli tune`: two worker processes on one Optuna journal storage fill one study."""

from __future__ import annotations

import json
import subprocess
import types
from pathlib import Path

import optuna
from helpers import TUNE_TINY

from agents.sac.tune import make_storage, objective_values
from heli import cli

TINY = TUNE_TINY


def test_two_workers_share_one_study(tmp_path, heli_exe):
    storage = f"journal:{tmp_path / 'journal.log'}"
    args = [heli_exe, "tune", "--study", "smoke", "--storage", storage, "--trials", "1", "--frames", "600",
            "--eval-every", "300", "--out", str(tmp_path / "runs"), *TINY]  # fmt: skip
    workers = [subprocess.Popen([*args, "--sampler-seed", str(i)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True) for i in range(2)]  # fmt: skip
    for w in workers:
        _, err = w.communicate(timeout=600)
        assert w.returncode == 0, err[-2000:]
    study = optuna.load_study(study_name="smoke", storage=make_storage(storage))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 2
    assert len({t.user_attrs["run_dir"] for t in complete}) == 2
    for t in complete:
        assert 0 <= t.values[0] <= 27 and t.values[1] > 0
        assert t.params["lr"] > 0 and "actor_hidden" not in t.params  # fixed fields are not searched
        evals = [json.loads(line) for line in (Path(t.user_attrs["run_dir"]) / "evals.jsonl").open()]
        assert [e["frames"] for e in evals] == [300, 600]  # every --eval-every frames, not only at the end
        best = max(
            evals, key=lambda e: (e["summary"]["success"], -(e["summary"]["max_settle_time_s"] or 1e9))
        )
        assert t.values[0] == best["summary"]["success"]


def test_eval_every_defaults_to_the_presets(tmp_path, monkeypatch):
    import agents.sac.tune
    from heli import cli

    bases = []
    monkeypatch.setattr(agents.sac.tune, "tune", lambda *a, **k: bases.append(a[4]) or optuna.create_study())
    storage = f"sqlite:///{tmp_path / 'x.db'}"
    assert cli.main(["tune", "--frames", "20000", "--storage", storage, "--out", str(tmp_path)]) == 0
    assert cli.main(["tune", "--frames", "20000", "--eval-every", "2500", "--storage", storage]) == 0
    assert [b.eval_every for b in bases] == [5000, 2500] and bases[0].frames == 20000
    assert cli.main(["tune", "--eval-every", "0", "--storage", storage]) == 2


def test_objectives():
    assert objective_values({"best": {"summary": {"success": 27, "max_settle_time_s": 1.5}}}) == (27.0, 1.5)
    assert objective_values({"best": {"summary": None}}) == (0.0, 10.0)


def test_tune_takes_heli_trains_flags_as_fixed_settings(monkeypatch, tmp_path):
    """`heli tune --actor-hidden 8,8 --lr 0.001` fixes those settings (read as `heli train` reads them); the
    flags tune declares itself and the sampler's seed are not settings."""
    seen = {}

    def fake_tune(name, storage, trials, out, base, fixed, seed=None, progress=False):
        seen.update(fixed=fixed, seed=seed, base=base)
        return types.SimpleNamespace(trials=[], best_trials=[])

    monkeypatch.setattr("agents.sac.tune.tune", fake_tune)
    storage = f"journal:{tmp_path / 'j.log'}"
    argv = ["tune", "--storage", storage, "--out", str(tmp_path / "t"), "--actor-hidden", "8,8", "--lr", "0.001",
            "--reward", "shaped", "--no-stop-on-success", "--sampler-seed", "4", "--frames", "9000"]  # fmt: skip
    assert cli.main(argv) == 0
    assert seen["fixed"] == {
        "actor_hidden": (8, 8),
        "lr": 0.001,
        "reward": "shaped",
        "stop_on_success": False,
    }
    assert seen["seed"] == 4 and seen["base"].frames == 9000


def test_tune_bad_input_is_one_line(tmp_path, run_heli, heli_exe):
    r = run_heli("tune", "--warp", "9", "--trials", "1")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "unrecognized arguments: --warp" in r.stderr
    r = run_heli("tune", "--batch-size", "big", "--trials", "1")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--batch-size" in r.stderr
    r = run_heli("tune", "--storage", "nosuchdb://x", "--trials", "1", "--out", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert subprocess.run([heli_exe, "tune", "--help"], capture_output=True, text=True).returncode == 0
