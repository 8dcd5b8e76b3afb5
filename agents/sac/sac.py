"""TorchRL SAC for the `helicopter` domain: the make_* builders of TorchRL's SAC script.

The builders follow sota-implementations/sac/utils.py: `make_environment`, `make_agent`, `make_loss`,
`make_collector`, `make_replay_buffer`, `make_optimizer`. Their configuration, `TrainConfig`, and its presets
are in agents/sac/config.py and presets.py (no torch there).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator

import torch
from tensordict import TensorDict
from tensordict.nn import InteractionType, TensorDictModule
from torch import nn
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import (
    CatTensors,
    Compose,
    DMControlEnv,
    DoubleToFloat,
    EnvCreator,
    ExcludeTransform,
    ObservationNorm,
    RewardScaling,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SoftUpdate, group_optimizers
from torchrl.objectives.sac import SACLoss

import heli_mj  # noqa: F401  (registers the domain with dm_control)
from agents.sac import preflight
from agents.sac.compiled import CompiledLoss
from agents.sac.config import TrainConfig, whole_collections
from agents.sac.policy import build_actor_net
from heli_mj.batched_env import PRIVILEGED_ENTRIES

# Scale each observation entry is divided by before it reaches the networks (its unit in brackets):
# position error [m], body velocity [m/s], rates [rad/s], Euler angles [rad], flapping [rad], controls [rad],
# the error integral [m s, rad s] and the command history [rad] (seen only if asked: OPTIONAL_OBSERVATIONS).
OBS_SCALE = {
    "position_error": 1.0,
    "velocity_body": 1.0,
    "angular_velocity": 1.0,
    "euler": 0.5,
    "flapping": 0.05,
    "controls": 0.2,
    "reference_position": 1.0,
    "reference_velocity": 1.0,
    "error_integral": 1.0,
    "command_history": 0.2,
}
PRIVILEGED_SCALE = [
    {**OBS_SCALE, "controls_applied": OBS_SCALE["controls"], "wind_ned": 5.0}[
        k
    ]  # gusty's steady wind: up to 5
    for k, size in PRIVILEGED_ENTRIES.items()
    for _ in range(size)
]
"""Per-element divisor of the critics' "privileged" input (`BatchedEnvironment.privileged()`)."""
OPTIONAL_OBSERVATIONS = {"error_integral": "observe_integral", "command_history": "observe_history"}
"""Observation entries the networks see only when the TrainConfig field named here is set."""


def set_threads(threads: int) -> None:
    """The threading policy of training (docs/training.md, "Threads"): `threads` intra-op threads (0: torch's default)
    and one inter-op thread. One thread is the default because it never collapses: with two threads on a
    2-core machine, one other busy process makes torch's threads wait for each other (measured: a SAC update
    7-69/s with 2 threads against about 550/s with 1)."""
    if threads:
        torch.set_num_threads(threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set, or inter-op work has started in this process: keep it
        pass


def observation_keys(env: DMControlEnv, cfg: TrainConfig) -> list[str]:
    """The observation entries the networks see, in the env's order (OPTIONAL_OBSERVATIONS only if cfg asks)."""
    return [
        k
        for k in env.observation_spec.keys()
        if k in OBS_SCALE and (k not in OPTIONAL_OBSERVATIONS or getattr(cfg, OPTIONAL_OBSERVATIONS[k]))
    ]


def make_environment(cfg: TrainConfig, seed: int) -> TransformedEnv:
    """The `helicopter` task through TorchRL's DMControlEnv (or, with cfg.envs > 1, that many helicopters
    in one `BatchedHelicopterEnv` of batch size [envs], env i seeded seed + i): one scaled float
    "observation" vector."""
    if cfg.envs > 1:
        from agents.sac.torchrl_env import BatchedHelicopterEnv, MixedHelicopterEnv

        common = dict(privileged=cfg.privileged_critic, action_mode=cfg.action_mode, reward=cfg.reward,
                      reference=bool(cfg.tasks), airframe=cfg.airframe)  # fmt: skip
        n_models = cfg.envs - cfg.nominal_envs
        groups = [BatchedHelicopterEnv(cfg.task, seeds=seed, n=n_models, **common, **cfg.task_options)]
        tasks = cfg.tasks or (cfg.task,)
        counts = [
            cfg.nominal_envs // len(tasks) + (i < cfg.nominal_envs % len(tasks)) for i in range(len(tasks))
        ]
        first = seed + n_models
        for task, count in zip(tasks, counts, strict=True):
            if count:  # none without --nominal-envs
                groups.append(BatchedHelicopterEnv(task, seeds=first, n=count, **common))
                first += count
        base = groups[0] if len(groups) == 1 else MixedHelicopterEnv(groups)
    else:
        base = DMControlEnv(
            "helicopter",
            cfg.task,
            action_mode=cfg.action_mode,
            reward=cfg.reward,
            airframe=cfg.airframe,
            **cfg.task_options,
        )
    keys = observation_keys(base, cfg)
    sizes = [base.observation_spec[k].shape[-1] for k in keys]
    inv_scale = torch.cat([torch.full((n,), 1.0 / OBS_SCALE[k]) for k, n in zip(keys, sizes, strict=True)])
    unused = [k for k in base.observation_spec.keys() if k not in keys and k != "privileged"]
    norms = [ObservationNorm(loc=torch.zeros_like(inv_scale), scale=inv_scale, in_keys=["observation"])]
    if cfg.privileged_critic:
        inv = 1.0 / torch.tensor(PRIVILEGED_SCALE)
        norms.append(ObservationNorm(loc=torch.zeros_like(inv), scale=inv, in_keys=["privileged"]))
    env = TransformedEnv(
        base,
        Compose(
            CatTensors(in_keys=keys, out_key="observation", del_keys=True, sort=False),
            *([ExcludeTransform(*unused)] if unused else []),  # entries no network reads: not in the replay
            DoubleToFloat(),
            *norms,
            RewardScaling(loc=0.0, scale=cfg.reward_scale),
            StepCounter(),
            RewardSum(),
        ),
    )
    env.set_seed(seed)
    return env


def observation_scale(env: TransformedEnv) -> list[float]:
    """Per-element divisor of the flat observation (for the saved policy)."""
    norm = next(t for t in env.transform if isinstance(t, ObservationNorm))
    return (1.0 / norm.scale).tolist()


class ClampedLogStd(nn.Module):
    """Splits an MLP output into (loc, scale) with log(scale) clamped to [log_std_min, log_std_max]."""

    def __init__(self, log_std_min: float, log_std_max: float):
        super().__init__()
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc, log_std = out.chunk(2, -1)
        return loc, log_std.clamp(self.log_std_min, self.log_std_max).exp()


def make_agent(cfg: TrainConfig, env: TransformedEnv) -> tuple[ProbabilisticActor, ValueOperator, nn.Module]:
    """The TanhNormal actor, the Q-value network, and the bare actor MLP (what a policy file stores)."""
    action_spec = env.action_spec_unbatched
    obs_dim = env.observation_spec["observation"].shape[-1]
    actor_net = build_actor_net(obs_dim, action_spec.shape[-1], cfg.actor_hidden)
    if cfg.init_log_std is not None:  # a quiet first policy: mean about 0 (hover trim), small noise
        last = [m for m in actor_net.modules() if isinstance(m, nn.Linear)][-1]
        with torch.no_grad():
            last.weight.mul_(0.1)
            last.bias[: action_spec.shape[-1]] = 0.0
            last.bias[action_spec.shape[-1] :] = cfg.init_log_std
    module = TensorDictModule(
        nn.Sequential(actor_net, ClampedLogStd(cfg.log_std_min, cfg.log_std_max)),
        in_keys=["observation"],
        out_keys=["loc", "scale"],
    )
    actor = ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high, "tanh_loc": False},
        default_interaction_type=InteractionType.RANDOM,
        return_log_prob=False,
    )
    from torchrl.modules import MLP

    qvalue = ValueOperator(
        MLP(out_features=1, num_cells=list(cfg.critic_hidden), activation_class=nn.ReLU),
        in_keys=["action", "observation", *(["privileged"] if cfg.privileged_critic else [])],
    )
    with torch.no_grad():
        td = env.fake_tensordict()
        actor(td)
        qvalue(td)
    if cfg.device != "cpu":  # built and initialised on the CPU (the same draws), then moved
        device = torch_device(cfg.device)
        actor.to(device)
        qvalue.to(device)
    return actor, qvalue, actor_net


def torch_device(name: str) -> torch.device:
    """The torch device of --device (cpu, cuda, cuda:K), checked to be present.

    Raises:
        ValueError: one line naming the flag, the device and how many CUDA devices torch sees.
    """
    device = torch.device(name)
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if device.type == "cuda" and (device.index or 0) >= count:
        raise ValueError(f"--device {name}: no such device here (torch sees {count} CUDA device(s))")
    return device


def make_loss(
    cfg: TrainConfig, actor: ProbabilisticActor, qvalue: ValueOperator
) -> tuple[SACLoss, SoftUpdate]:
    """SACLoss with two Q-networks and a Polyak target updater."""
    loss = SACLoss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        loss_function="l2",
        delay_actor=False,
        delay_qvalue=True,
        alpha_init=cfg.alpha_init,
        fixed_alpha=cfg.alpha_schedule == "thesis",
        target_entropy=cfg.target_entropy,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    if cfg.device != "cpu":
        loss.to(torch_device(cfg.device))
    return loss, ForeachSoftUpdate(loss, tau=cfg.tau)


class ForeachSoftUpdate(SoftUpdate):
    """TorchRL's SoftUpdate (target <- lerp(target, source, tau)) as one `torch._foreach_lerp_` over the
    target parameters' tensors, not a lerp_ of each network's TensorDict (0.02 ms against 0.32 ms a step at
    `minute`'s size here); the same operation on the same pairs, so the same values."""

    _pairs: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError("ForeachSoftUpdate must be initialized (init_()) before step()")
        if self._pairs is None:  # the leaves of the TensorDicts SoftUpdate steps: the parameters themselves
            keys = list(self._sources.keys(True, True))
            targets = [self._targets.get(("target_" + k[0], *k[1:])) for k in keys]
            self._pairs = targets, [self._sources.get(k) for k in keys]
        targets, sources = self._pairs
        if any(t.requires_grad for t in targets):
            raise RuntimeError("the target parameter is part of a graph.")
        torch._foreach_lerp_([t.data for t in targets], [p.data for p in sources], 1 - self.eps)


def thesis_alpha(iteration: int) -> float:
    """The thesis's temperature schedule alpha = 3 e^(-0.009 i) (section 4.1.1), i the iteration."""
    return 3.0 * math.exp(-0.009 * iteration)


def adam(params, lr: float) -> torch.optim.Adam:
    """torch's Adam with its fused kernel (one pass over all parameters: 0.18 ms a step at `minute`'s size
    here, against 0.51 ms for the default foreach kernel); the plain-PyTorch reference update uses it too."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def make_optimizer(cfg: TrainConfig, loss: SACLoss) -> torch.optim.Optimizer:
    """Adam for actor, critics and (when learned) the temperature, grouped as in TorchRL's SAC script."""
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    optimizers = [adam(actor_params, cfg.lr), adam(critic_params, cfg.lr)]
    if cfg.alpha_schedule != "thesis":
        optimizers.append(adam([loss.log_alpha], cfg.lr))
    return group_optimizers(*optimizers)


def make_update(
    loss: SACLoss, optimizer: torch.optim.Optimizer, target_updater: SoftUpdate, compiled: bool = False
):
    """One SAC gradient step on a sampled batch (actor, critics, temperature, then the target networks).

    compiled: the loss's forward through `agents.sac.compiled.CompiledLoss` (compiled once per machine, then
    loaded), its backward, the optimiser and the target update eager.
    """
    objective = CompiledLoss(loss) if compiled else loss

    def update(batch: TensorDict) -> TensorDict:
        loss_td = objective(batch)
        (loss_td["loss_actor"] + loss_td["loss_qvalue"] + loss_td["loss_alpha"]).backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        target_updater.step()
        return loss_td.detach()

    return update


def make_replay_buffer(cfg: TrainConfig) -> TensorDictReplayBuffer:
    """A uniform replay buffer in memory; its batches come from `sample_batches`."""
    if cfg.device == "cpu":
        return TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size))
    return TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size, device=torch_device(cfg.device)))


def sample_batches(replay: TensorDictReplayBuffer, cfg: TrainConfig, count: int = 1) -> Iterator[TensorDict]:
    """count batches of cfg.batch_size frames for one update phase, drawn by as few `sample` calls as
    preflight.SAMPLE_FRAMES allows.

    The buffer's sampler draws uniformly with replacement, so the batches of one call are distributed as
    separate calls' would be; the call's fixed cost (about 1 ms at `minute`'s size, most of it TorchRL's
    indexing of the storage) is paid once per call, not per update.
    """
    per_call = max(1, preflight.SAMPLE_FRAMES // cfg.batch_size)
    for start in range(0, count, per_call):
        n = min(per_call, count - start)
        yield from replay.sample(n * cfg.batch_size).reshape(n, cfg.batch_size).unbind(0)


def make_collector(
    cfg: TrainConfig, env: TransformedEnv, policy, frames: int, random_frames: int, seed: int = 0
):
    """A synchronous collector of frames_per_batch frames, random actions for the first random_frames.

    With cfg.workers > 1, TorchRL's MultiSyncCollector steps that many environment processes (seeded
    seed, seed + 1, ...) and gathers their frames into each batch; the policy weights are sent to the
    workers after every update phase (`update_policy_weights_`). Both frame counts are rounded up to whole collections here, as TorchRL
    would round them (`agents.sac.config.whole_collections`; `heli train` says so before it starts).
    """
    frames = whole_collections(frames, cfg.frames_per_batch)
    random_frames = whole_collections(random_frames, cfg.frames_per_batch)
    # The policy needs no transform the env lacks (its observations are flat vectors): opting out of
    # torchrl 0.15's automatic registration keeps today's behaviour and silences its FutureWarning.
    options = dict(init_random_frames=random_frames, device="cpu", auto_register_policy_transforms=False)
    if cfg.device != "cpu":  # the policy on the device, the helicopters on the CPU, the frames to the device
        del options["device"]
        options.update(policy_device=cfg.device, env_device="cpu", storing_device=cfg.device)
    if cfg.workers <= 1:
        return Collector(env, policy, frames_per_batch=cfg.frames_per_batch, total_frames=frames, **options)
    makers = [EnvCreator(functools.partial(make_environment, cfg, seed + i)) for i in range(cfg.workers)]
    return MultiSyncCollector(
        makers, policy, frames_per_batch=cfg.frames_per_batch, total_frames=frames, **options
    )
