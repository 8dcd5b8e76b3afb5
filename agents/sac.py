"""TorchRL SAC for the `helicopter` domain: config, presets and the make_* builders of TorchRL's SAC script.

The builders follow sota-implementations/sac/utils.py: `make_environment`, `make_agent`, `make_loss`,
`make_collector`, `make_replay_buffer`, `make_optimizer`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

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
    ObservationNorm,
    RewardScaling,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SoftUpdate, group_optimizers
from torchrl.objectives.sac import SACLoss

import heli_mj  # registers the domain with dm_control
from agents.checks import check_float, check_int, check_seed
from agents.policy import build_actor_net

# Scale each observation entry is divided by before it reaches the networks (its unit in brackets):
# position error [m], body velocity [m/s], rates [rad/s], Euler angles [rad], flapping [rad], controls [rad].
OBS_SCALE = {
    "position_error": 1.0,
    "velocity_body": 1.0,
    "angular_velocity": 1.0,
    "euler": 0.5,
    "flapping": 0.05,
    "controls": 0.2,
    "reference_position": 1.0,
    "reference_velocity": 1.0,
}


@dataclass
class TrainConfig:
    """Every option of `heli train` (each is also a flag). Units in the comments."""

    preset: str = "fast"
    task: str = "hover"
    action_mode: str = "direct"
    reward: str = "thesis"
    seed: int = 0
    frames: int = 150_000  # environment frames (control steps) in total
    init_random_frames: int = 5_000  # uniform-random actions before learning starts
    frames_per_batch: int = 250  # frames collected between update phases
    utd_ratio: float = 0.5  # gradient updates per collected frame
    batch_size: int = 256
    buffer_size: int = 1_000_000
    actor_hidden: tuple[int, ...] = (128, 128)
    critic_hidden: tuple[int, ...] = (256, 256)
    lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 5e-3  # target-network soft-update rate
    alpha_init: float = 1.0
    alpha_schedule: str = "auto"  # "auto" (learned temperature) or "thesis" (3 e^(-0.009 i) per iteration)
    target_entropy: str | float = "auto"
    log_std_min: float = -20.0
    log_std_max: float = 1.0
    init_log_std: float | None = None  # start the policy at this log-std, mean near 0 (trim); None: as built
    reward_scale: float = 0.05  # the thesis reward (~19 per step at best) times this
    eval_every: int = 10_000  # frames between 27-start evaluations
    stop_on_success: bool = False  # stop once an evaluation reaches 27/27
    logger: str = "csv"  # "csv" or "tensorboard"
    compile: bool = False  # torch.compile the update
    threads: int = 1  # torch intra-op threads (0: torch's default, one per core); inter-op threads are 1
    workers: int = 1  # environment processes collecting frames (TorchRL MultiSyncCollector when > 1)
    envs: int = 1  # helicopters per environment: > 1 flies them as one batched env (agents.torchrl_env)
    task_options: dict = field(default_factory=dict)  # training env task kwargs (actuators, sensors, ...)
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field (ValueError naming the flag and the bad value); called on construction."""
        flag = {f.name: "--" + f.name.replace("_", "-") for f in dataclasses.fields(self)}
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if self.task not in heli_mj.TASKS:
            raise ValueError(f"unknown task {self.task!r}; choose one of {', '.join(heli_mj.TASKS)}")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"{flag[name]} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}"
                )
        check_seed(self.seed, flag["seed"])
        for name in (
            "frames",
            "frames_per_batch",
            "batch_size",
            "buffer_size",
            "eval_every",
            "workers",
            "envs",
        ):
            check_int(getattr(self, name), flag[name], 1)
        for name in ("init_random_frames", "threads"):
            check_int(getattr(self, name), flag[name], 0)
        if self.buffer_size < self.frames_per_batch:
            raise ValueError(
                f"--buffer-size ({self.buffer_size}) must hold at least one collection "
                f"(--frames-per-batch {self.frames_per_batch})"
            )
        for name in ("actor_hidden", "critic_hidden"):
            sizes = getattr(self, name)
            if not sizes or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in sizes):
                raise ValueError(f"{flag[name]} must be positive layer sizes, got {sizes!r}")
        for name in ("utd_ratio", "lr", "alpha_init", "reward_scale"):
            check_float(getattr(self, name), flag[name], 0.0)
        check_float(self.gamma, flag["gamma"], 0.0, 1.0)
        check_float(self.tau, flag["tau"], 0.0, 1.0)
        check_float(self.log_std_min, flag["log_std_min"], -math.inf)
        check_float(self.log_std_max, flag["log_std_max"], self.log_std_min)
        if self.init_log_std is not None:
            check_float(self.init_log_std, flag["init_log_std"], -math.inf)
        if self.target_entropy != "auto":
            check_float(self.target_entropy, flag["target_entropy"], -math.inf)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["actor_hidden"] = list(self.actor_hidden)
        d["critic_hidden"] = list(self.critic_hidden)
        return d

    @classmethod
    def from_json(cls, d: dict) -> TrainConfig:
        d = dict(d)
        d["actor_hidden"] = tuple(d["actor_hidden"])
        d["critic_hidden"] = tuple(d["critic_hidden"])
        return cls(**d)


CHOICES = {
    "alpha_schedule": ("auto", "thesis"),
    "logger": ("csv", "tensorboard"),
}
"""The allowed values of TrainConfig's own string fields (action_mode and reward are the task's: the
task constructor checks them, see check_task)."""

PRESETS = {
    # The thesis's table 4.1 and section 4.1.1.
    "paper": dict(
        action_mode="gains",
        actor_hidden=(128, 128),
        critic_hidden=(256, 256),
        batch_size=2048,
        lr=3e-3,
        gamma=0.99,
        tau=5e-3,
        alpha_schedule="thesis",
        alpha_init=3.0,
        log_std_min=-20.0,
        log_std_max=1.0,
        frames=1_000_000,
        utd_ratio=1.0,
        frames_per_batch=1000,
    ),
    # Tuned for a 2-core CPU (README "Training"): the dm_control-style tolerance reward (1 inside 2 cm and
    # 2 deg, long tails outside), a quiet first policy (mean at trim, log-std -1.5), a small initial
    # temperature, lr 1e-3, half an update per frame.
    "fast": dict(
        reward="tolerance",
        reward_scale=1.0,
        lr=1e-3,
        alpha_init=0.05,
        init_random_frames=1000,
        init_log_std=-1.5,
        utd_ratio=0.5,
        frames=60_000,
        eval_every=5_000,
    ),
}
PRESETS["quick"] = dict(PRESETS["fast"], envs=4, frames_per_batch=256, eval_every=4_096, stop_on_success=True)
"""Toward a hover in a minute (README "Training"): `fast` collecting from 4 batched helicopters, a cheap batched
evaluation every 4,096 frames, stopping at the first 27/27."""
ROBUST_TASK_OPTIONS = {"actuators": "servo", "sensors": "typical", "airframe": 0.2, "wind": "gusty"}
"""The robustness benchmark's models (`heli robust`), randomised in training by the `robust` preset."""
PRESETS["robust"] = dict(
    PRESETS["fast"],
    envs=16,
    frames_per_batch=256,
    task_options=ROBUST_TASK_OPTIONS,
    frames=150_000,
    eval_every=8_192,
)


def set_threads(threads: int) -> None:
    """The threading policy of training (README "Threads"): `threads` intra-op threads (0: torch's default)
    and one inter-op thread. One thread is the default because it never collapses: with two threads on a
    2-core machine, one other busy process makes torch's threads wait for each other (measured: a SAC update
    7-69/s with 2 threads against about 550/s with 1)."""
    if threads:
        torch.set_num_threads(threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set, or inter-op work has started in this process: keep it
        pass


def preset_config(preset: str, **overrides) -> TrainConfig:
    """The config of a preset with overrides applied (None values ignored)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    values = {**PRESETS[preset], **{k: v for k, v in overrides.items() if v is not None}}
    return TrainConfig(preset=preset, **values)


def check_task(cfg: TrainConfig) -> None:
    """Build cfg's task once, so the task constructor rejects a bad action_mode or reward (ValueError)
    before anything is written or trained."""
    heli_mj.load(cfg.task, task_kwargs={"action_mode": cfg.action_mode, "reward": cfg.reward})


def observation_keys(env: DMControlEnv) -> list[str]:
    """The observation entries the networks see, in the env's order."""
    return [k for k in env.observation_spec.keys() if k in OBS_SCALE]


def make_environment(cfg: TrainConfig, seed: int) -> TransformedEnv:
    """The `helicopter` task through TorchRL's DMControlEnv (or, with cfg.envs > 1, that many helicopters
    in one `BatchedHelicopterEnv` of batch size [envs], env i seeded seed + i): one scaled float
    "observation" vector."""
    if cfg.envs > 1:
        from agents.torchrl_env import BatchedHelicopterEnv

        base = BatchedHelicopterEnv(
            cfg.task,
            seeds=seed,
            n=cfg.envs,
            action_mode=cfg.action_mode,
            reward=cfg.reward,
            **cfg.task_options,
        )
    else:
        base = DMControlEnv(
            "helicopter", cfg.task, action_mode=cfg.action_mode, reward=cfg.reward, **cfg.task_options
        )
    keys = observation_keys(base)
    sizes = [base.observation_spec[k].shape[-1] for k in keys]
    inv_scale = torch.cat([torch.full((n,), 1.0 / OBS_SCALE[k]) for k, n in zip(keys, sizes, strict=True)])
    env = TransformedEnv(
        base,
        Compose(
            CatTensors(in_keys=keys, out_key="observation", del_keys=True, sort=False),
            DoubleToFloat(),
            ObservationNorm(loc=torch.zeros_like(inv_scale), scale=inv_scale, in_keys=["observation"]),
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
        in_keys=["action", "observation"],
    )
    with torch.no_grad():
        td = env.fake_tensordict()
        actor(td)
        qvalue(td)
    return actor, qvalue, actor_net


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
    return loss, SoftUpdate(loss, tau=cfg.tau)


def thesis_alpha(iteration: int) -> float:
    """The thesis's temperature schedule alpha = 3 e^(-0.009 i) (section 4.1.1), i the iteration."""
    return 3.0 * math.exp(-0.009 * iteration)


def make_optimizer(cfg: TrainConfig, loss: SACLoss) -> torch.optim.Optimizer:
    """Adam for actor, critics and (when learned) the temperature, grouped as in TorchRL's SAC script."""
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    optimizers = [torch.optim.Adam(actor_params, lr=cfg.lr), torch.optim.Adam(critic_params, lr=cfg.lr)]
    if cfg.alpha_schedule != "thesis":
        optimizers.append(torch.optim.Adam([loss.log_alpha], lr=cfg.lr))
    return group_optimizers(*optimizers)


def make_update(loss: SACLoss, optimizer: torch.optim.Optimizer, target_updater: SoftUpdate):
    """One SAC gradient step on a sampled batch (actor, critics, temperature, then the target networks)."""

    def update(batch: TensorDict) -> TensorDict:
        loss_td = loss(batch)
        (loss_td["loss_actor"] + loss_td["loss_qvalue"] + loss_td["loss_alpha"]).backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        target_updater.step()
        return loss_td.detach()

    return update


def make_replay_buffer(cfg: TrainConfig) -> TensorDictReplayBuffer:
    """A uniform replay buffer in memory."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.batch_size)


def make_collector(
    cfg: TrainConfig, env: TransformedEnv, policy, frames: int, random_frames: int, seed: int = 0
):
    """A synchronous collector of frames_per_batch frames, random actions for the first random_frames.

    With cfg.workers > 1, TorchRL's MultiSyncCollector steps that many environment processes (seeded
    seed, seed + 1, ...) and gathers their frames into each batch; the policy weights are sent to the
    workers after every update phase (`update_policy_weights_`).
    """
    if cfg.workers <= 1:
        return Collector(
            env, policy, frames_per_batch=cfg.frames_per_batch, total_frames=frames,
            init_random_frames=random_frames, device="cpu",
        )  # fmt: skip
    makers = [EnvCreator(functools.partial(make_environment, cfg, seed + i)) for i in range(cfg.workers)]
    return MultiSyncCollector(
        makers, policy, frames_per_batch=cfg.frames_per_batch, total_frames=frames,
        init_random_frames=random_frames, device="cpu",
    )  # fmt: skip
