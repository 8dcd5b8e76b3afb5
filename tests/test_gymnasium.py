"""The Gymnasium adapter (heli_mj.gym): Gymnasium's and SB3's checkers, episode ends, seeding, SAC."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import heli_mj
import heli_mj.gym as heli_gym
import heli_mj.tasks
from heli_mj import rules

# Gymnasium's checker warns about any unbounded Box; the dm_control observations are unbounded by design.
UNBOUNDED = "Box observation space m"


@pytest.mark.parametrize("task", heli_mj.TASKS)
def test_every_task_passes_gymnasiums_checker(task):
    env = gymnasium.make(heli_gym.ENV_IDS[task])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    others = [str(w.message) for w in caught if UNBOUNDED not in str(w.message)]
    assert others == []
    env.close()


def test_ids_cover_every_task_and_the_observation_is_the_dict_in_order():
    assert sorted(heli_gym.ENV_IDS) == sorted(heli_mj.TASKS)
    assert heli_gym.ENV_IDS["hover_wind"] == "heli_mj/HoverWind-v1"
    env = gymnasium.make("heli_mj/Track-v1", task_kwargs={"random": 3}).unwrapped
    obs, _ = env.reset(seed=5)
    dm = heli_mj.load("track", task_kwargs={"random": 5}).reset().observation
    np.testing.assert_array_equal(obs, np.concatenate(list(dm.values())).astype(np.float32))
    assert env.observation_keys == tuple(dm) and env.observation_space.shape == obs.shape
    assert env.action_space.shape == (4,)
    assert gymnasium.make("heli_mj/Hover-v1", task_kwargs={"action_mode": "gains"}).action_space.shape == (
        12,
    )


@pytest.mark.parametrize("task", heli_mj.TASKS)
def test_spaces_are_float32_and_the_time_limit_is_the_tasks(task):
    env = gymnasium.make(heli_gym.ENV_IDS[task])
    assert env.observation_space.dtype == env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    steps = heli_mj.load(task)._step_limit  # dm_control's own count of the task's control steps
    assert env.spec.max_episode_steps == steps == heli_mj.tasks.TASKS[task][1]


def test_seed_reaches_the_task_and_a_crash_terminates():
    env = gymnasium.make("heli_mj/Recover-v1").unwrapped
    first = [env.reset(seed=s)[0] for s in (1, 2, 1)]
    np.testing.assert_array_equal(first[0], first[2])  # the upset is drawn from the seeded task
    assert not np.array_equal(first[0], first[1])
    env.reset(seed=0)
    full_collective_down = np.array([-1.0, 0.0, 0.0, 0.0])
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(full_collective_down)
        steps += 1
    assert terminated and not truncated and info["discount"] == 0.0 and steps < 266


def test_time_limit_truncates():
    env = gymnasium.make("heli_mj/Hover-v1", task_kwargs={"start": (0, 0, 0)},
                         environment_kwargs={"time_limit": 0.3}).unwrapped  # fmt: skip
    env.reset(seed=0)
    ends = [env.step(np.zeros(4))[2:4] for _ in range(10)]
    assert ends[:-1] == [(False, False)] * 9 and ends[-1] == (False, True)


def test_import_heli_mj_does_not_import_gymnasium():
    code = "import sys, heli_mj; print('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.mark.slow
def test_stable_baselines3_sac_trains_through_the_adapter():
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make("heli_mj/HoverWind-v1")
    sb3_check_env(env.unwrapped, warn=False)
    model = SAC("MlpPolicy", env, learning_starts=50, batch_size=32, buffer_size=1000, seed=0,
                policy_kwargs={"net_arch": [16, 16]}, device="cpu")  # fmt: skip
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300
    assert model.replay_buffer.size() == 300 and model.replay_buffer.observations.shape[-1] == sum(
        rules.OBSERVATION_SIZES.values()
    )  # rules.OBSERVATION_SIZES
    assert len(model.ep_info_buffer) >= 1  # at least one episode ended (crash or time limit) and was logged
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert env.action_space.contains(action.astype(env.action_space.dtype))


def test_rgb_array_render_and_the_module_prefix_id():
    env = gymnasium.make("heli_mj.gym:heli_mj/Hover-v1", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 5
    assert gymnasium.make("heli_mj/Hover-v1").unwrapped.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        heli_gym.HelicopterEnv(render_mode="human")


def test_any_gymnasium_seed_is_taken_and_a_step_after_the_end_asks_for_reset():
    env = gymnasium.make("heli_mj/Recover-v1").unwrapped
    big = [env.reset(seed=2**40)[0], env.reset(seed=2**40)[0], env.reset(seed=2**40 + 1)[0]]
    np.testing.assert_array_equal(big[0], big[1])
    assert not np.array_equal(big[0], big[2])
    dm = heli_mj.load("recover", task_kwargs={"random": 7}).reset().observation
    np.testing.assert_array_equal(env.reset(seed=7)[0], np.concatenate(list(dm.values())).astype(np.float32))
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.array([-1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(gymnasium.error.ResetNeeded, match="call reset"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    env.step(np.zeros(4))  # a reset starts the next episode
    with pytest.raises(gymnasium.error.ResetNeeded):
        gymnasium.make("heli_mj/Hover-v1").unwrapped.step(np.zeros(4))  # never reset


@pytest.mark.parametrize(
    "env_id", ["heli_mj/Hover-v1", "heli_mj/HoverWind-v1", "heli_mj/Recover-v1", "heli_mj/Track-v1"]
)
def test_the_v1_ids_pass_check_env(env_id):
    """The ids are versioned -v1 (docs/environment.md: the version history); -v0 is no longer registered."""
    env = gymnasium.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=UNBOUNDED)
        check_env(env.unwrapped)
    assert env_id.replace("-v1", "-v0") not in gymnasium.registry


def test_import_without_gymnasium_names_the_extra_in_one_line():
    code = "import sys; sys.modules['gymnasium'] = None; import heli_mj.gym"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 1 and last == (
        "ModuleNotFoundError: heli_mj.gym needs gymnasium, from the extra 'gymnasium': "
        "pip install 'heli-mj[gymnasium]'"
    ), r.stderr


def test_the_documented_observation_layout_is_the_spaces():
    """docs/environment.md's layout table: every entry, in order, at its indices."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "environment.md").read_text()
    rows = re.findall(r"^\| (\d+)-(\d+) \| `(\w+)` \|", text, re.M)
    env = gymnasium.make("heli_mj/Track-v1").unwrapped
    index = 0
    for (low, high, name), key in zip(rows, env.observation_keys, strict=True):
        size = int(np.prod(env.dm_env.observation_spec()[key].shape))
        assert (name, int(low), int(high)) == (key, index, index + size - 1)
        index += size
    assert index == env.observation_space.shape[0] == 38
    assert gymnasium.make("heli_mj/Hover-v1").observation_space.shape == (32,)
