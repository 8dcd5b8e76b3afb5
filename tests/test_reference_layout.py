"""One observation layout for every task's policy: a still task's reference is its set-point and zero
(heli_mj.rules.with_reference), so a policy that reads the reference flies every task, and `heli train
--tasks` mixes tasks in one batched environment."""

from __future__ import annotations

import numpy as np
import pytest

import heli_mj
from agents.controllers import make_controller
from agents.observation import flatten_observation
from heli_mj import rules
from heli_mj.batched_env import BatchedEnvironment


def test_a_still_task_emits_no_reference_and_reads_as_its_set_point():
    """dm_control's suite_test refuses constant observation elements, so hover does not emit the reference;
    what a policy reads of it is the still set-point: the origin, zero velocity."""
    hover = heli_mj.load("hover", task_kwargs={"random": 0}).reset().observation
    assert not set(rules.REFERENCE_OBSERVATION_SIZES) & set(hover)
    filled = rules.with_reference(hover)
    assert set(filled) == set(hover) | set(rules.REFERENCE_OBSERVATION_SIZES)
    assert all(
        np.all(filled[k] == 0.0) and filled[k].shape == (n,)
        for k, n in rules.REFERENCE_OBSERVATION_SIZES.items()
    )
    track = heli_mj.load("track", task_kwargs={"random": 0}).reset().observation
    assert rules.with_reference(track) is track  # a moving reference is left as it is
    batch = BatchedEnvironment("hover", n=3).reset()
    assert rules.with_reference(batch)["reference_velocity"].shape == (3, 3)


def test_a_policy_that_reads_the_reference_fits_and_flies_every_task():
    """heli_sac.pt reads the reference entries, which only track emits; the hover tasks used to refuse it."""
    for task in heli_mj.TASKS:
        env = heli_mj.load(task, task_kwargs={"random": 0})
        policy = make_controller("sac:heli_sac", env)
        assert set(rules.REFERENCE_OBSERVATION_SIZES) <= set(policy.keys)
        action = policy.act(env.reset().observation)
        assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    observation = heli_mj.load("hover").reset().observation
    flat = flatten_observation(observation, ["position_error", "reference_velocity"], 1.0)
    np.testing.assert_array_equal(flat, np.concatenate([observation["position_error"], np.zeros(3)]))
    # an entry no task has is still refused, naming it
    definition = heli_mj.load("hover").definition
    assert "lacks" in definition.policy_misfit(4, ["position_error", "wind_ned"], 6)


def test_train_tasks_are_checked_and_split_the_nominal_helicopters():
    from agents.sac.config import preset_config
    from agents.sac.sac import make_environment

    with pytest.raises(ValueError, match="unknown task 'hoover'"):
        preset_config("flight", tasks=("hover", "hoover"))
    with pytest.raises(ValueError, match="--tasks splits the --nominal-envs helicopters over its 4 tasks"):
        preset_config("flight", nominal_envs=2)
    cfg = preset_config("flight", envs=9, nominal_envs=5, frames_per_batch=90)
    env = make_environment(cfg, seed=0)
    groups = env.base_env.groups
    assert [(g.task, g.n) for g in groups] == [("hover", 4), ("hover", 2), ("hover_wind", 1), ("recover", 1),
                                               ("track", 1)]  # fmt: skip
    assert (
        groups[0].batched.definition.airframe_spread is not None
    )  # the benchmark's models on the first group
    assert groups[1].batched.definition.airframe_spread is None
    td = env.reset()
    assert td["observation"].shape == (9, env.observation_spec["observation"].shape[-1])


@pytest.mark.slow
def test_a_run_on_several_tasks_evaluates_each_and_counts_them_together(capsys, tmp_path):
    import json

    from helpers import TRAIN_TINY, heli

    out = tmp_path / "run"
    rc, lines, _ = heli(capsys, "train", "--preset", "flight", *TRAIN_TINY, "--envs", "5", "--nominal-envs", "4",
                        "--frames", "400", "--eval-every", "400", "--out", str(out), "--no-progress")  # fmt: skip
    assert rc == 0, lines
    (row,) = [json.loads(line) for line in (out / "evals.jsonl").read_text().splitlines()]
    assert list(row["per_task"]) == ["hover", "hover_wind", "recover", "track"]
    assert row["summary"]["total"] == 4 * 27 == sum(s["total"] for s in row["per_task"].values())
    assert row["summary"]["success"] == sum(s["success"] for s in row["per_task"].values())
    policy = json.loads((out / "config.json").read_text())
    assert policy["tasks"] == ["hover", "hover_wind", "recover", "track"]


def test_the_shipped_flight_controller_is_what_its_preset_and_seed_make():
    """policies/heli_sac.pt's recorded config is `--preset flight --seed 0` as the preset stands (a preset
    changed after the policy was made fails here), and the run's best recorded evaluation, the one its
    policy_best.pt keeps, is 108/108 over the four tasks."""
    import json
    from pathlib import Path

    from agents.sac.config import preset_config

    policies = Path(__file__).resolve().parents[1] / "policies"
    recorded = json.loads((policies / "heli_sac_config.json").read_text())
    made_by = json.loads(json.dumps(preset_config("flight", seed=0).to_json()))
    assert {k: v for k, v in recorded.items() if recorded[k] != made_by.get(k)} == {}
    evals = [json.loads(line) for line in (policies / "heli_sac_evals.jsonl").read_text().splitlines()]
    best = max(evals, key=lambda r: (r["summary"]["success"], -r["summary"]["max_settle_time_s"]))
    assert best["summary"]["success"] == best["summary"]["total"] == 108
    assert list(best["per_task"]) == list(recorded["tasks"])
