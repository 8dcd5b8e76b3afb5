"""Every script in examples/ runs as a user runs it (`python examples/NAME.py ...`), with small arguments."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str, cwd: Path | None = None) -> str:
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                       timeout=900, cwd=cwd)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_every_example_is_listed_and_tested():
    listed = set(re.findall(r"`(\w+\.py)`", (EXAMPLES / "README.md").read_text()))
    tested = set(re.findall(r'run_example\("(\w+\.py)"', Path(__file__).read_text()))
    assert {p.name for p in EXAMPLES.glob("*.py")} == listed == tested


def test_fly_lqr():
    assert "lqr on hover from 1,-1,1: success True" in run_example("fly_lqr.py", "--start", "1,-1,1")


def test_load_suite():
    out = run_example("load_suite.py", "--task", "hover_wind", "--steps", "40")
    assert "'position_error': (3,)" in out and re.search(r"40 steps of helicopter/hover_wind: return \d", out)


def test_batched_flies_the_27_starts():
    assert "lqr on hover: 27/27 starts in one batch of 27 helicopters" in run_example("batched.py")


def test_sb3_sac_trains_and_heli_eval_scores_it_beside_lqr(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = run_example("sb3_sac.py", "--timesteps", "300", "--envs", "4", "--save", str(tmp_path / "m.zip"))
    assert re.search(r"^300 SAC steps on heli_mj/Hover-v\d at \d+ steps/s$", out, re.M), out
    assert re.search(r"^heli eval sb3 sac: success \d+/27, crashes \d+", out, re.M), out
    assert re.search(r"^heli eval lqr: success 27/27, crashes 0", out, re.M), out


def test_train_minute(tmp_path):
    out = run_example("train_minute.py", "--frames", "2048", "--out", str(tmp_path / "run"))
    assert re.search(r"trained 2048 frames; the policy hovers from \d+/27 starts", out), out
    assert (tmp_path / "run" / "policy_last.pt").is_file()


def test_own_airframe_from_the_xcell(tmp_path):
    out = run_example("own_airframe.py", "--out", str(tmp_path / "my_xcell.toml"))
    assert "airframe my_xcell" in out and "hover trim: collective 0.1490 rad" in out
    assert "lqr on my_xcell" in out and "hover: 27/27 starts" in out
