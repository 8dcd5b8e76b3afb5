"""Gymnasium environments of the `helicopter` tasks, for Stable-Baselines3, CleanRL and the like.

`import heli_mj.gym` registers one id per task: `heli_mj/Hover-v1`, `heli_mj/HoverWind-v1`,
`heli_mj/Recover-v1`, `heli_mj/Track-v1` (see ENV_IDS; docs/environment.md keeps the version history).
`gymnasium.make("heli_mj.gym:heli_mj/Hover-v1")` imports this module itself. Not imported by `import heli_mj`,
so that the domain needs no Gymnasium; without Gymnasium the import fails in one line naming the extra.

The environment is the dm_control task, translated:
- Observation: the task's observation dict (SI units, the task's order: see `observation_keys`, and the
  layout table in docs/environment.md) concatenated into one float32 Box vector, so that a plain MLP policy
  (SB3's "MlpPolicy") takes it.
- Action: the task's action spec as a float32 Box ([-1, 1]^4 for action_mode "direct", ^12 for "gains").
- Episode end: dm_env discount 0 (a crash) is `terminated`; the task's time limit (last step, discount 1)
  is `truncated`. The registered ids carry that limit as `max_episode_steps` (the task's control steps),
  so `gymnasium.make`'s TimeLimit truncates at the same step as the task itself.
- Seeding: `reset(seed=s)` re-seeds the task's RandomState (every draw of the task: start, upset, wind) with
  s, so that the same seed gives the same episode; `reset()` continues the task's stream.
- `render_mode="rgb_array"`: `render()` returns a (height, width, 3) uint8 frame of the camera (default
  "chase") from MuJoCo's renderer (without a display, set MUJOCO_GL=egl before starting Python).
- `info`: `discount` (the dm_env discount of the step).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ModuleNotFoundError as e:  # the one line a user needs, not a bare "No module named 'gymnasium'"
    if e.name != "gymnasium":
        raise
    raise ModuleNotFoundError(
        "heli_mj.gym needs gymnasium, from the extra 'gymnasium': pip install 'heli-mj[gymnasium]'",
        name=e.name,
    ) from None

import heli_mj
from heli_mj.tasks import TASKS, known_task

ENV_VERSION = 1
"""The ids' version: bumped whenever what an id gives changes (spaces, observation, episode, seeding); the
history is in docs/environment.md ("Gymnasium ids: versions")."""
ENV_IDS = {task: f"heli_mj/{task.title().replace('_', '')}-v{ENV_VERSION}" for task in heli_mj.TASKS}
"""Gymnasium id of each task: {"hover": "heli_mj/Hover-v1", "hover_wind": "heli_mj/HoverWind-v1", ...}."""


def flat_observation(observation: dict, keys: tuple[str, ...] | None = None) -> np.ndarray:
    """One observation dict (dm_control's, or one helicopter's of the batched environment) as the float32
    vector this module's environments emit: the entries of `keys` (default: the dict's own order, which is
    the task's) concatenated. What a policy trained on these ids (SB3's `predict`) takes when the harness
    flies it (agents.custom: `heli eval --controller python:MODULE:FACTORY`)."""
    keys = tuple(observation) if keys is None else keys
    return np.concatenate([np.asarray(observation[k], dtype=np.float32).ravel() for k in keys])


def _box(spec) -> spaces.Box:
    low = np.broadcast_to(getattr(spec, "minimum", -np.inf), spec.shape).astype(np.float32)
    high = np.broadcast_to(getattr(spec, "maximum", np.inf), spec.shape).astype(np.float32)
    return spaces.Box(low=low, high=high, shape=spec.shape, dtype=np.float32)


class HelicopterEnv(gymnasium.Env):
    """One `helicopter` task as a Gymnasium environment with a flat observation vector.

    Args:
        task: a `helicopter` task name (heli_mj.TASKS).
        task_kwargs: the task's keyword arguments (action_mode, wind, reward, start, random), as for
            `heli_mj.load`.
        environment_kwargs: dm_control Environment keyword arguments (e.g. time_limit [s]).
        render_mode: None or "rgb_array".
        width: rendered frame width [px].
        height: rendered frame height [px].
        camera: the MJCF camera to render ("chase" or "fixed").
    """

    metadata: ClassVar[dict] = {
        "render_modes": ["rgb_array"],
        "render_fps": 100 / 3,
    }  # one frame per 0.03 s control step

    def __init__(
        self,
        task: str = "hover",
        task_kwargs: dict | None = None,
        environment_kwargs: dict | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "chase",
    ) -> None:
        known_task(task)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.dm_env = heli_mj.load(task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
        self.task = task
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dm_env.control_timestep()}
        self.render_mode = render_mode
        self._render_size = (height, width)
        self._camera = camera
        obs_spec = self.dm_env.observation_spec()
        self.observation_keys: tuple[str, ...] = tuple(obs_spec)
        """The dm_control observation entries, in the order they are concatenated."""
        self._sizes = [int(np.prod(obs_spec[k].shape)) for k in self.observation_keys]
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(sum(self._sizes),), dtype=np.float32)
        self.action_space = _box(self.dm_env.action_spec())
        self._ended = True  # until the first reset()

    def _flat(self, observation: dict) -> np.ndarray:
        return flat_observation(observation, self.observation_keys)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; a seed re-seeds the task's RandomState first. Returns (observation, info).

        Any seed Gymnasium takes (an int >= 0) is accepted: one below 2**32 seeds the task's RandomState
        as itself (`heli_mj.load(task, task_kwargs={"random": seed})` draws the same episode), a larger one
        through numpy's SeedSequence.
        """
        super().reset(seed=seed)
        if seed is not None:
            state = seed if seed < 2**32 else int(np.random.SeedSequence(seed).generate_state(1)[0])
            self.dm_env.task.random.seed(state)
        time_step = self.dm_env.reset()
        self._ended = False
        return self._flat(time_step.observation), {"discount": 1.0}

    def step(self, action):
        """One 0.03 s control step. Returns (observation, reward, terminated, truncated, info).

        Raises:
            gymnasium.error.ResetNeeded: the episode has ended (terminated or truncated) and reset() was not
                called since (dm_env would silently start a new episode instead).
        """
        if self._ended:
            raise gymnasium.error.ResetNeeded(
                "call reset() before step(): the episode has ended or not begun"
            )
        time_step = self.dm_env.step(np.asarray(action, dtype=np.float64))
        self._ended = time_step.last()
        terminated = time_step.last() and time_step.discount == 0.0
        truncated = time_step.last() and not terminated
        info = {"discount": float(time_step.discount)}
        return self._flat(time_step.observation), float(time_step.reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame (height, width, 3) uint8 of the camera when render_mode is "rgb_array", else None."""
        if self.render_mode != "rgb_array":
            return None
        height, width = self._render_size
        return self.dm_env.physics.render(height=height, width=width, camera_id=self._camera)

    def close(self) -> None:
        self.dm_env.close()


def register() -> None:
    """Register ENV_IDS with Gymnasium (done on import; calling it again changes nothing)."""
    for task, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            steps = TASKS[task][1]
            gymnasium.register(
                id=env_id, entry_point=HelicopterEnv, kwargs={"task": task}, max_episode_steps=steps
            )


register()
