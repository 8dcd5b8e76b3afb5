"""Issue 41 items 9 and 10: every count, duration, time limit and start is bounded where the library takes it
(a ValueError naming it), with the one bound the command line uses too."""

from __future__ import annotations

import math

import numpy as np
import pytest

import heli_mj
from agents.evaluate import evaluate
from heli_mj.batched import MAX_HELICOPTERS, BatchedHelicopter
from heli_mj.batched_env import BatchedEnvironment


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: BatchedEnvironment("hover", seeds=range(50_000)), "seeds must be at most 2160"),
        (lambda: BatchedEnvironment("hover", seeds=0, n=10**12), "n must be at most 2160"),
        (lambda: BatchedHelicopter(50_000), "n must be at most 2160"),
    ],
)
def test_more_helicopters_than_one_model_holds_are_refused_at_once(make, message):
    """BatchedEnvironment('hover', seeds=range(50000)) hung: the 2,160 bound was only the command line's."""
    assert MAX_HELICOPTERS == 2160
    with pytest.raises(ValueError, match=message):
        make()


@pytest.mark.parametrize("duration_s", [math.nan, -1.0, 0.0, math.inf, 1e9])
def test_evaluate_refuses_a_duration_outside_its_bound(duration_s):
    """duration_s=nan never returned; -1 scored 0/27 with 'max settle 0.0 s'."""
    with pytest.raises(ValueError, match=r"duration_s must be a finite number in \(0, 3600\]"):
        evaluate("trim", "hover", duration_s=duration_s, progress=False)


@pytest.mark.parametrize("time_limit", [math.nan, -1.0, 0.0, 1e9])
def test_environments_refuse_a_time_limit_that_never_or_at_once_ends(time_limit):
    """time_limit=nan never ended an episode (dm_control's own inf, no limit, stays allowed)."""
    with pytest.raises(ValueError, match="time_limit must be a number in"):
        BatchedEnvironment("hover", seeds=[0], time_limit=time_limit)
    with pytest.raises(ValueError, match="time_limit must be a number in"):
        heli_mj.load("hover", environment_kwargs={"time_limit": time_limit})
    assert BatchedEnvironment("hover", seeds=[0], time_limit=math.inf).step_limit == math.inf


@pytest.mark.parametrize("start", [(1e300, 0.0, 0.0), (0.0, 0.0, -2.5), (0.0, math.nan, 0.0)])
def test_a_start_beyond_the_crash_bound_is_refused(start):
    """A start of 1e300 m was accepted (only finiteness was checked)."""
    message = "start must be finite and within \\+-2 m"
    with pytest.raises(ValueError, match=message):
        heli_mj.load("hover", task_kwargs={"start": start})
    with pytest.raises(ValueError, match=message):
        BatchedEnvironment("hover", seeds=[0, 1], start=np.array([start, (0.0, 0.0, 0.0)]))
    with pytest.raises(ValueError, match=message):
        evaluate("trim", "hover", starts=[start], duration_s=0.1, progress=False)
    assert heli_mj.load("hover", task_kwargs={"start": (2.0, -2.0, 1.0)}) is not None
