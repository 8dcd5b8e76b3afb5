"""Every shipped policy's claims (agents/claims.py) hold here and on a second float path: numpy's SIMD dispatch
lowered to X86_V2 (`NPY_DISABLE_CPU_FEATURES=X86_V3`), as another CPU would round."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from agents.claims import CLAIMS, Claim, check

LOWERED = {**os.environ, "NPY_DISABLE_CPU_FEATURES": "X86_V3"}
"""The environment of the lowered-dispatch subprocess (on a CPU without X86_V3 it changes nothing)."""


def _claims_process(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "agents.claims", *args], env=LOWERED, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


@pytest.fixture(scope="module")
def lowered():
    """`python -m agents.claims` under the lowered dispatch, started first so that it flies beside the
    in-process checks (one core each)."""
    process = _claims_process()
    yield process
    if process.poll() is None:
        process.kill()


@pytest.mark.parametrize("claim", CLAIMS, ids=[f"{c.controller}-{c.task}-{i}" for i, c in enumerate(CLAIMS)])
def test_claim_holds(claim, lowered):
    ok, line = check(claim)
    assert ok, line


def test_every_claim_holds_with_numpy_dispatch_lowered(lowered):
    out, err = lowered.communicate(timeout=900)
    assert lowered.returncode == 0, out + err[-2000:]
    assert out.count(": holds") == len(CLAIMS), out


def test_a_claim_raised_above_what_the_policy_flies_fails_with_the_dispatch_lowered(tmp_path):
    """hover_sac.pt's worst success uses about 0.8 of the tolerances: a claim of 0.5 must fail."""
    raised = tmp_path / "raised.json"
    raised.write_text(json.dumps([{"name": "raised", "controller": "hover_sac.pt", "task": "hover", "seeds": [0],
                                   "max_margin_ratio": 0.5}]))  # fmt: skip
    process = _claims_process("--claims", str(raised))
    out, err = process.communicate(timeout=600)
    assert process.returncode == 1, out + err[-2000:]
    assert "raised" in out and "FAILS: worst margin ratio" in out


def test_a_raised_success_claim_fails():
    """hover_sac.pt never learnt `track` (0 successes on seeds 0-9): a claim of half of it must fail."""
    ok, line = check(Claim("raised", "hover_sac.pt", "track", seeds=(10,), min_success_rate=0.5))
    assert not ok and "success rate 0.000 < 0.5" in line, line
