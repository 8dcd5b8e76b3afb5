"""`heli_mj.batched_env.BatchedEnvironment` as a TorchRL environment of batch size [N].

`BatchedHelicopterEnv(task, seeds, ...)` behaves like N copies of `DMControlEnv("helicopter", task, ...)`
made with `task_kwargs={"random": seeds[i], ...}`: the same observation entries in the same order
(float64), action in [-1, 1] (4 for action_mode "direct", 12 for "gains"), reward (1,),
done/terminated/truncated (1,). Partial resets go through the "_reset" mask.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from heli_mj import rules
from heli_mj.batched_env import PRIVILEGED_SIZE, BatchedEnvironment


def _set_specs(env: EnvBase, sizes: dict[str, int], action_size: int) -> None:
    """The specs of a batch of `helicopter` envs: observation entries `sizes` (float64), action in [-1, 1],
    reward (1,), done/terminated/truncated (1,)."""
    shape = env.batch_size
    env.observation_spec = Composite(
        {key: Unbounded(shape=(*shape, size), dtype=torch.float64) for key, size in sizes.items()},
        shape=shape,
    )
    env.action_spec = Bounded(low=-1.0, high=1.0, shape=(*shape, action_size), dtype=torch.float64)
    env.reward_spec = Unbounded(shape=(*shape, 1), dtype=torch.float64)
    flag = Categorical(n=2, shape=(*shape, 1), dtype=torch.bool)
    env.done_spec = Composite(done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=shape)


class BatchedHelicopterEnv(EnvBase):
    """N `helicopter` envs of one task as one TorchRL environment (every task, action mode, reward, wind).

    Args:
        task: "hover", "hover_wind", "recover" or "track".
        seeds: N seeds, one per env, or a base seed (then n is required and the seeds are base..base+n-1).
        n: number of envs (default len(seeds)).
        privileged: also output "privileged" (N, PRIVILEGED_SIZE), `BatchedEnvironment.privileged()`: the
            state the sensors hide, for a critic in training (TrainConfig.privileged_critic).
        reference: output the reference entries on a task whose set-point is still too (its set-point and
            zero velocity: heli_mj.rules.with_reference), so that groups of different tasks mix
            (MixedHelicopterEnv, TrainConfig.tasks).
        **options: time_limit, start, params, aero_kernel, action_mode, wind, reward (see
            `BatchedEnvironment`).

    Unlike a dm_control env, stepping an env that is done without resetting it does not reset it: it flies
    on (TorchRL's collectors and `rollout` reset done envs before stepping them).
    """

    def __init__(
        self,
        task: str = "hover",
        seeds: int | Sequence[int] = 0,
        n: int | None = None,
        privileged: bool = False,
        reference: bool = False,
        **options,
    ):
        self.batched = BatchedEnvironment(task, seeds, n, **options)
        self.privileged, self.reference = privileged, reference
        super().__init__(device="cpu", batch_size=torch.Size([self.batched.n]))
        self.task, self.n = task, self.batched.n
        self.u_trim = self.batched.u_trim
        self._make_specs()

    def _make_specs(self) -> None:
        sizes = dict(self.batched.observation_sizes)
        if self.reference:
            sizes.update((k, n) for k, n in rules.REFERENCE_OBSERVATION_SIZES.items() if k not in sizes)
        if self.privileged:
            sizes["privileged"] = PRIVILEGED_SIZE
        _set_specs(self, sizes, self.batched.action_size)

    @property
    def seeds(self) -> list[int]:
        """The seed of each env's RandomState (as last set)."""
        return self.batched.seeds

    def _set_seed(self, seed: int | None) -> None:
        """Reseed env i with seed + i (like a base seed at construction); takes effect from the next reset."""
        if seed is not None:
            self.batched.seed([seed + i for i in range(self.n)])

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        idx = None if mask is None else np.flatnonzero(mask.reshape(self.n).cpu().numpy())
        obs = self.batched.reset(idx)
        return self._output(obs, None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        step = self.batched.step(
            action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else action
        )
        return self._output(step.observation, step.reward)

    def _output(self, observation: dict, reward: np.ndarray | None) -> TensorDictBase:
        b = self.batched
        if self.reference:
            observation = rules.with_reference(observation)
        out = {key: torch.from_numpy(np.ascontiguousarray(v)) for key, v in observation.items()}
        if self.privileged:
            out["privileged"] = torch.from_numpy(b.privileged())
        if reward is not None:
            out["reward"] = torch.from_numpy(np.asarray(reward, dtype=float).reshape(self.n, 1))
        out["done"] = torch.from_numpy((b.terminated | b.truncated).reshape(self.n, 1))
        out["terminated"] = torch.from_numpy(b.terminated.reshape(self.n, 1).copy())
        out["truncated"] = torch.from_numpy(b.truncated.reshape(self.n, 1).copy())
        return TensorDict(out, batch_size=self.batch_size, device=self.device)


class MixedHelicopterEnv(EnvBase):
    """Groups of `BatchedHelicopterEnv` with the same observation entries (other models: e.g. some
    helicopters with servos, sensors, wind and airframe variation and some nominal; other tasks, each with
    `reference=True`) as one environment of batch size [sum of the groups' n], the groups' envs in order.

    Args:
        groups: the BatchedHelicopterEnvs; they must have the same observation entries and action size.
    """

    def __init__(self, groups: Sequence[BatchedHelicopterEnv]):
        self.groups = list(groups)
        first = self.groups[0]
        for g in self.groups[1:]:
            if (
                list(g.observation_spec.keys()) != list(first.observation_spec.keys())
                or g.action_spec.shape[-1:] != first.action_spec.shape[-1:]
            ):
                raise ValueError(
                    "the groups of a MixedHelicopterEnv must have the same observations and actions"
                )
        self._bounds = np.cumsum([0] + [g.n for g in self.groups])
        super().__init__(device="cpu", batch_size=torch.Size([int(self._bounds[-1])]))
        self.task, self.n, self.u_trim = first.task, int(self._bounds[-1]), first.u_trim
        sizes = {k: first.observation_spec[k].shape[-1] for k in first.observation_spec.keys()}
        _set_specs(self, sizes, first.action_spec.shape[-1])

    @property
    def seeds(self) -> list[int]:
        """The seed of each env's RandomState (as last set)."""
        return [s for g in self.groups for s in g.seeds]

    def _set_seed(self, seed: int | None) -> None:
        """Reseed env i (over all groups) with seed + i."""
        if seed is not None:
            for g, lo in zip(self.groups, self._bounds, strict=False):
                g._set_seed(seed + int(lo))

    def _split(self, tensordict: TensorDictBase | None, key: str):
        """tensordict[key] cut into one TensorDict per group (None where absent)."""
        value = None if tensordict is None else tensordict.get(key, None)
        for g, lo, hi in zip(self.groups, self._bounds[:-1], self._bounds[1:], strict=True):
            yield g, None if value is None else TensorDict({key: value[lo:hi]}, batch_size=g.batch_size)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        return torch.cat([g._reset(part) for g, part in self._split(tensordict, "_reset")], 0)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return torch.cat([g._step(part) for g, part in self._split(tensordict, "action")], 0)


__all__ = ["BatchedHelicopterEnv", "MixedHelicopterEnv"]
