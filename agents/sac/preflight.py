"""What is checked before a run builds or writes anything: that its replay buffer and networks fit in this
machine's memory, and that its task options make a task."""

from __future__ import annotations

import itertools

from agents.sac.config import TrainConfig, flag
from heli_mj.rules import ACTION_SIZES, OBSERVATION_SIZES

SAMPLE_FRAMES = 65_536
"""The most frames one replay `sample` call draws (`agents.sac.sac.sample_batches`): an update phase of `minute`
or `flight` in one call, `paper`'s 1,000 batches of 2,048 in 32 calls, so that no phase holds more than about
40 MB of samples at once."""


def memory_needed_bytes(cfg: TrainConfig) -> int:
    """An upper bound of what a run of cfg holds in memory [bytes]: the replay buffer at full capacity
    (TorchRL's LazyTensorStorage allocates it at its first write; each frame keeps the observation and the
    next one, every entry a task has, the privileged input, the action and a few scalars, as float32) and
    the networks (actor, two critics and their targets, gradients and Adam's two moments: 8 copies), and one
    replay sample call's frames (SAMPLE_FRAMES at most)."""
    from heli_mj.batched_env import PRIVILEGED_SIZE

    observation = sum(OBSERVATION_SIZES.values()) + PRIVILEGED_SIZE
    action = ACTION_SIZES[cfg.action_mode] if cfg.action_mode in ACTION_SIZES else max(ACTION_SIZES.values())
    frame = 4 * (2 * observation + action + 8)

    def mlp(sizes: list[int]) -> int:
        return sum((a + 1) * b for a, b in itertools.pairwise(sizes))

    networks = mlp([observation, *cfg.actor_hidden, 2 * action])
    networks += 2 * mlp([observation + action, *cfg.critic_hidden, 1])
    return (cfg.buffer_size + SAMPLE_FRAMES) * frame + 8 * 4 * networks


def available_memory_bytes() -> int | None:
    """The memory this machine has available now [bytes] (Linux's MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(cfg: TrainConfig) -> None:
    """Refuse a config whose replay buffer and networks would not fit in this machine's available memory,
    before anything is built or written (an allocation of terabytes otherwise fails deep inside torch)."""
    needed, available = memory_needed_bytes(cfg), available_memory_bytes()
    if available is not None and needed > available:
        raise ValueError(
            f"--buffer-size {cfg.buffer_size:,} with layers {cfg.actor_hidden} / {cfg.critic_hidden} needs about "
            f"{needed / 2**30:,.1f} GiB of memory; this machine has {available / 2**30:,.1f} GiB available"
        )


def check_task(cfg: TrainConfig) -> None:
    """Build cfg's task once, so the task constructor rejects a bad action_mode, reward or task option
    (ValueError) before anything is written or trained."""
    import heli_mj

    try:
        heli_mj.load(
            cfg.task,
            task_kwargs={
                "action_mode": cfg.action_mode,
                "reward": cfg.reward,
                "airframe": cfg.airframe,
                **cfg.task_options,
            },
        )
    except TypeError as e:  # a task option the task constructor does not take
        raise ValueError(f"{flag('task_options')}: {e}") from None
