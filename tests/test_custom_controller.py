"""Scoring a policy of one's own: a per-observation controller (SB3-style `predict` on one flat observation)
through agents.evaluate and `heli eval --controller python:MODULE:FACTORY` (agents.custom)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.custom import per_observation, takes_batches
from agents.evaluate import evaluate

SB3_STYLE = '''
import numpy as np


class Predictor:
    """SB3's interface: predict(one flat observation, deterministic) -> (action, state); no batches."""

    def predict(self, observation, deterministic=True):
        assert observation.shape == (32,), observation.shape  # hover's observation, flattened
        return np.zeros(4, dtype=np.float32), None


def controller(env):
    from heli_mj.gym import flat_observation

    model = Predictor()
    return lambda observation: model.predict(flat_observation(observation))[0]
'''


class Sb3StylePolicy:
    """An SB3-style policy behind a controller that declares nothing: act takes one observation."""

    name = "sb3-style"

    def act(self, observation: dict) -> np.ndarray:
        from heli_mj.gym import flat_observation

        flat = flat_observation(observation)
        assert flat.shape == (32,), flat.shape  # one observation, not the batch of 27
        return np.zeros(4)


def test_a_per_observation_controller_scores_27_episodes():
    doc, _ = evaluate(Sb3StylePolicy(), "hover", duration_s=1.0, progress=False)
    assert doc["controller"] == "sb3-style" and doc["summary"]["total"] == 27
    trim, _ = evaluate("trim", "hover", duration_s=1.0, progress=False)  # action zero: the same flights
    assert [e["final_position_error_m"] for e in doc["episodes"]] == pytest.approx(
        [e["final_position_error_m"] for e in trim["episodes"]], abs=1e-12
    )


def test_batches_are_declared_or_detected():
    from agents.controllers import make_controller
    from heli_mj.batched_env import BatchedEnvironment

    benv = BatchedEnvironment("hover", seeds=[0, 1], start=[[0, 0, 1], [1, 0, 0]])
    assert takes_batches(make_controller("lqr", benv)) and not takes_batches(Sb3StylePolicy())
    assert not takes_batches(make_controller("lqr", benv), declared=False)
    seen = []
    act = per_observation(lambda obs: seen.append(obs["controls"].shape) or np.ones(4))
    assert act(benv.reset()).shape == (2, 4) and seen == [(4,), (4,)]


def test_heli_eval_loads_a_python_factory(tmp_path, run_heli):
    module = tmp_path / "my_policy.py"
    module.write_text(SB3_STYLE)
    out = tmp_path / "e.json"
    r = run_heli("eval", "--controller", f"python:{module}:controller", "--duration", "1", "--json", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert doc["controller"] == f"python:{module}:controller" and doc["summary"]["total"] == 27
    r = run_heli("eval", "--controller", "python:my_policy:controller", "--duration", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]  # a dotted module, from the working folder
    for spec, message in ((f"python:{module}:nothing", "has no function nothing"),
                          ("python:no_such_module_here:f", "cannot import"), ("python:x", "python:MODULE:FACTORY")):  # fmt: skip
        r = run_heli("eval", "--controller", spec, "--duration", "0.3")
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and message in lines[0], r.stderr
