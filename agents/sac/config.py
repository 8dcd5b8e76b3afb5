"""The training configuration: `TrainConfig`, one declaration per setting (the presets are agents.sac.presets).

Each field carries its help text and its group (TorchRL's SAC config groups: env, collector, replay, optim,
network, logger, and run for what concerns the whole run) in `dataclasses.field(metadata=...)`; `heli train`
and `heli tune` build their flags from these fields (heli/cli.py holds no copy; in `heli tune` a flag
given fixes that setting instead of searching it). This module imports no torch, so the command line can build its parser
without loading it.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from collections.abc import Callable
from dataclasses import dataclass

from agents.checks import check_float, check_int, check_seed
from agents.sac.parse import (
    parse_auto_or_float,
    parse_bool,
    parse_int_list,
    parse_json_object,
    parse_task_list,
)
from agents.sac.presets import PRESETS
from heli_mj.batched import check_helicopters
from heli_mj.rules import ACTION_MODES, REWARDS
from heli_mj.tasks import known_task

GROUPS = {
    "run": "the run as a whole",
    "env": "the training environment",
    "collector": "frame collection",
    "replay": "the replay buffer",
    "optim": "the SAC loss and its optimisers",
    "network": "actor and critic networks",
    "logger": "logging and evaluation",
}
"""The settings' groups (TorchRL's SAC config groups, plus run) and what each holds: the argument groups of
`heli train --help`."""

CHOICES = {
    "alpha_schedule": ("auto", "thesis"),
    "logger": ("csv", "tensorboard"),
}
"""The allowed values of TrainConfig's own string fields (validate checks them)."""
TASK_CHOICES = {"action_mode": ACTION_MODES, "reward": REWARDS}
"""The allowed values of the fields that are the task's (heli_mj.rules owns them; the task constructor checks
them, see check_task): offered as the flags' choices, not checked by validate."""

MAX_THREADS = 256
"""Most torch threads a run may ask for (each is an OS thread; torch itself does not refuse 100,000)."""
MAX_WORKERS = 64
"""Most collector processes a run may ask for (each a Python process holding torch and an environment, some
300 MB: more would not fit this kind of machine, and 100,000 grew memory without end)."""

DEAD_FIELDS = ("extra",)
"""Fields that earlier versions wrote to config.json and that no longer exist (`extra`, an always-empty
dict): `TrainConfig.from_json` drops them, so that older run folders still load."""


def _about(group: str, help: str, **metadata) -> dict:
    """A TrainConfig field's metadata: its group (a key of GROUPS), its help text and, optionally, a metavar
    for the flag."""
    assert group in GROUPS, group
    return {"group": group, "help": help, **metadata}


def _setting(default, group: str, help: str, **metadata) -> dataclasses.Field:
    """A TrainConfig field with an immutable default, documented (see _about)."""
    return dataclasses.field(default=default, metadata=_about(group, help, **metadata))


@dataclass
class TrainConfig:
    """Every option of `heli train`; each field is also a flag (`--` and the name with dashes), documented
    by its help text below (units in brackets). The defaults are the `fast` preset; every other preset is
    its differences from them (PRESETS). A flag left out takes the preset's value."""

    preset: str = _setting("fast", "run", "base configuration (default fast); every other flag overrides it")
    seed: int = _setting(0, "run", "seed of networks, environment and evaluation (default 0)")
    threads: int = _setting(
        1,
        "run",
        "torch intra-op threads (default 1, which never collapses on a busy machine; 0: one per core); "
        "inter-op threads are 1",
    )
    compile: bool = _setting(
        False,
        "run",
        "the SAC loss compiled by torch.compile once per machine, then loaded by each run in a few seconds "
        "(kept in $HELI_MJ_CACHE, default ~/.cache/heli-mj; needs a C++ compiler, else the run trains eager)",
    )
    device: str = _setting(
        "cpu",
        "run",
        "torch device of the networks, the replay buffer and the loss: cpu (default) or cuda[:k] (the "
        "helicopters still step on the CPU)",
    )
    init_from: str | None = _setting(
        None,
        "run",
        "start from the networks (actor, critics, temperature) of this run folder's checkpoint, trained with "
        "the same observations and actions; a warm start for a curriculum: its replay buffer, optimiser and "
        "counters are not taken (unset: fresh networks)",
        metavar="DIR",
    )
    task: str = _setting("hover", "env", "helicopter task to train on (default hover)")
    tasks: tuple[str, ...] = _setting(
        (),
        "env",
        "also train on these tasks side by side, e.g. hover,track: the --nominal-envs helicopters are split "
        "evenly over them (the others fly --task with --task-options), every task observes the reference "
        "(a still set-point's where it is still), and each evaluation flies every task's 27 starts and counts "
        "them together (default: --task alone)",
        metavar="T,T",
    )
    airframe: str = _setting(
        "evolution_ex",
        "env",
        "the base airframe to train on: a shipped airframe's name or an airframe file (docs/airframes.md)",
        metavar="NAME|FILE",
    )
    action_mode: str = _setting("direct", "env", "action mode of the task")
    reward: str = _setting("tolerance", "env", "training reward (see docs/environment.md)")
    reward_scale: float = _setting(
        1.0, "env", "multiplier on the reward for learning (the thesis reward is ~19 per step at best)"
    )
    task_options: dict = dataclasses.field(
        default_factory=dict,
        metadata=_about(
            "env",
            'more task arguments of the training env as a JSON object, e.g. \'{"actuators": "servo"}\' '
            "(the robust preset sets actuators, sensors, airframe and wind)",
            metavar="JSON",
        ),
    )
    observe_integral: bool = _setting(
        False,
        "env",
        "the networks also see the observation's error_integral (the observed position error and heading "
        "integrated since the reset: what a memoryless policy needs against steady wind and another airframe)",
    )
    observe_history: bool = _setting(
        False,
        "env",
        "the networks also see the observation's command_history (the two commands before the last: where "
        "lagging servos are headed, which a policy needs with servos and delayed sensors)",
    )
    frames: int = _setting(60_000, "collector", "total environment frames (on --resume: the new total)")
    init_random_frames: int = _setting(
        1_000, "collector", "frames of uniform-random actions before learning starts"
    )
    frames_per_batch: int = _setting(250, "collector", "frames collected between update phases")
    workers: int = _setting(
        1,
        "collector",
        "environment processes collecting frames (TorchRL MultiSyncCollector when > 1; default 1)",
    )
    envs: int = _setting(
        1,
        "collector",
        "helicopters flown together in one batched environment per collection step (default 1: the "
        "dm_control env); frames_per_batch is split across them",
    )
    nominal_envs: int = _setting(
        0,
        "env",
        "of the --envs helicopters, this many fly the nominal task (without --task-options): a mix, so that a "
        "policy trained with servos, sensors, wind or other airframes still flies the nominal helicopter",
    )
    batch_size: int = _setting(256, "replay", "replay batch size [frames]")
    buffer_size: int = _setting(1_000_000, "replay", "replay buffer capacity [frames]")
    utd_ratio: float = _setting(0.5, "optim", "gradient updates per collected frame")
    lr: float = _setting(1e-3, "optim", "Adam learning rate of actor, critics and temperature")
    gamma: float = _setting(0.99, "optim", "discount factor")
    tau: float = _setting(5e-3, "optim", "target network soft-update rate")
    alpha_init: float = _setting(0.05, "optim", "initial temperature")
    alpha_schedule: str = _setting(
        "auto", "optim", "learned temperature (auto) or the thesis's 3 e^(-0.009 i) per iteration (thesis)"
    )
    target_entropy: str | float = _setting(
        "auto", "optim", "SAC target entropy: a number, or auto (minus the action dimension)"
    )
    actor_hidden: tuple[int, ...] = _setting(
        (128, 128), "network", "actor layer sizes, e.g. 128,128", metavar="N,N"
    )
    critic_hidden: tuple[int, ...] = _setting(
        (256, 256), "network", "critic layer sizes, e.g. 256,256", metavar="N,N"
    )
    privileged_critic: bool = _setting(
        False,
        "network",
        "the critics also see what the sensors hide (the true state, the servos' positions, the wind): an "
        "asymmetric actor-critic; the policy still sees only the observation (needs --envs > 1)",
    )
    log_std_min: float = _setting(-20.0, "network", "lower clamp of the policy log-std")
    log_std_max: float = _setting(1.0, "network", "upper clamp of the policy log-std")
    init_log_std: float | None = _setting(
        -1.5,
        "network",
        "start the policy with this log-std and its mean near trim (default -1.5; the paper preset leaves it as built)",
    )
    logger: str = _setting("csv", "logger", "TorchRL logger backend (default csv)")
    eval_every: int = _setting(5_000, "logger", "frames between 27-start evaluations")
    eval_workers: int = _setting(
        1,
        "logger",
        "processes that fly the 27-start evaluations beside training (default 1: on the core one torch thread "
        "leaves idle, while the next iteration collects and updates; each is recorded, checkpointed and "
        "checked for --stop-on-success one iteration after it started); 0: in the training process, which "
        "waits for each. The training itself is the same either way",
    )
    stop_on_success: bool = _setting(False, "logger", "stop at the first 27/27 evaluation")
    stop_settle: float | None = _setting(
        None, "logger", "with --stop-on-success, stop only at a 27/27 evaluation whose max settle time is at "
        "most this many seconds (a good hover; unset: the first 27/27)", metavar="S",
    )  # fmt: skip

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field (ValueError naming the flag and the bad value); called on construction."""
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        self._validate_tasks()
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"{flag(name)} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}"
                )
        check_seed(self.seed, flag("seed"))
        if not isinstance(self.device, str) or not re.fullmatch(r"cpu|cuda(:\d+)?", self.device):
            raise ValueError(f"{flag('device')} must be cpu, cuda or cuda:K, got {self.device!r}")
        self._validate_counts()
        for name in ("actor_hidden", "critic_hidden"):
            sizes = getattr(self, name)
            if not sizes or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in sizes):
                raise ValueError(f"{flag(name)} must be positive layer sizes, got {sizes!r}")
        self._validate_numbers()
        if not isinstance(self.task_options, dict):
            raise ValueError(f"{flag('task_options')} must be a JSON object, got {self.task_options!r}")
        own = [k for k in ("action_mode", "reward", "random") if k in self.task_options]
        if own:  # the run sets these itself (random: from --seed)
            raise ValueError(
                f"{flag('task_options')}: {', '.join(own)} is not a task option here; "
                + ", ".join(flag(k) if k != "random" else "--seed" for k in own)
                + " sets it"
            )
        if self.nominal_envs and not 0 < self.nominal_envs < self.envs:
            raise ValueError(
                f"{flag('nominal_envs')} must be 0 or between 1 and {flag('envs')} - 1 ({self.envs - 1})"
            )
        if self.privileged_critic and self.envs < 2:
            raise ValueError(
                f"{flag('privileged_critic')} needs the batched environment: set {flag('envs')} >= 2"
            )

    def _validate_tasks(self) -> None:
        """--task and --tasks: known tasks, and at least one nominal helicopter for each of --tasks."""
        for task in (self.task, *self.tasks):
            known_task(task)
        if self.tasks and self.nominal_envs < len(self.tasks):
            raise ValueError(
                f"{flag('tasks')} splits the {flag('nominal_envs')} helicopters over its {len(self.tasks)} tasks: "
                f"set {flag('nominal_envs')} to at least {len(self.tasks)}, got {self.nominal_envs}"
            )

    def _validate_counts(self) -> None:
        """The integer fields: counts of frames, samples, processes and threads."""
        for name in (
            "frames",
            "frames_per_batch",
            "batch_size",
            "buffer_size",
            "eval_every",
            "workers",
            "envs",
        ):
            check_int(getattr(self, name), flag(name), 1)
        for name in ("init_random_frames", "threads"):
            check_int(getattr(self, name), flag(name), 0)
        if self.eval_workers not in (0, 1) or isinstance(self.eval_workers, bool):
            raise ValueError(f"{flag('eval_workers')} must be 0 or 1, got {self.eval_workers!r}")
        check_helicopters(self.envs, flag("envs"))
        for name, most in (("threads", MAX_THREADS), ("workers", MAX_WORKERS)):
            if getattr(self, name) > most:
                raise ValueError(f"{flag(name)} must be at most {most}, got {getattr(self, name)}")
        if self.buffer_size < self.frames_per_batch:
            raise ValueError(
                f"--buffer-size ({self.buffer_size}) must hold at least one collection "
                f"(--frames-per-batch {self.frames_per_batch})"
            )

    def _validate_numbers(self) -> None:
        """The real-valued fields: rates, factors and log-std bounds."""
        for name in ("utd_ratio", "lr", "alpha_init", "reward_scale"):
            check_float(getattr(self, name), flag(name), 0.0)
        check_float(self.gamma, flag("gamma"), 0.0, 1.0)
        check_float(self.tau, flag("tau"), 0.0, 1.0)
        check_float(self.log_std_min, flag("log_std_min"), -math.inf)
        check_float(self.log_std_max, flag("log_std_max"), self.log_std_min)
        if self.init_log_std is not None:
            check_float(self.init_log_std, flag("init_log_std"), -math.inf)
        if self.stop_settle is not None:
            check_float(self.stop_settle, flag("stop_settle"), 0.0)
        if self.target_entropy != "auto":
            check_float(self.target_entropy, flag("target_entropy"), -math.inf)

    @property
    def updates_per_collection(self) -> int:
        """SAC updates after each collection of frames_per_batch frames (utd_ratio of them, at least one)."""
        return max(1, round(self.frames_per_batch * self.utd_ratio))

    def to_json(self) -> dict:
        """The config as plain JSON values (layer sizes as lists)."""
        d = dataclasses.asdict(self)
        d["actor_hidden"] = list(self.actor_hidden)
        d["critic_hidden"] = list(self.critic_hidden)
        return d

    @classmethod
    def from_json(cls, d: dict) -> TrainConfig:
        """A config from `to_json`'s document, or from an older version's (its DEAD_FIELDS dropped).

        Raises:
            TypeError: a field this version does not know (and never had).
            ValueError: a value `validate` rejects.
        """
        d = {k: v for k, v in d.items() if k not in DEAD_FIELDS}
        d["actor_hidden"] = tuple(d["actor_hidden"])
        d["critic_hidden"] = tuple(d["critic_hidden"])
        return cls(**d)


def flag(name: str) -> str:
    """The command-line flag of a TrainConfig field: `--` and its name with dashes."""
    return "--" + name.replace("_", "-")


_PARSERS: dict[object, Callable[[str], object]] = {
    int: int,
    float: float,
    str: str,
    bool: parse_bool,
    dict: parse_json_object,
    tuple[int, ...]: parse_int_list,
    tuple[str, ...]: parse_task_list,
    float | None: float,
    str | None: str,
    str | float: parse_auto_or_float,
}


def settings() -> list[dataclasses.Field]:
    """TrainConfig's fields, in declaration order."""
    return list(dataclasses.fields(TrainConfig))


def setting_type(name: str) -> type | object:
    """The type of a TrainConfig field (resolved from its annotation)."""
    return typing.get_type_hints(TrainConfig)[name]


def value_parser(name: str) -> Callable[[str], object]:
    """The function that reads a TrainConfig field's value from text (raising ValueError on bad text)."""
    return _PARSERS[setting_type(name)]


def choices(name: str) -> tuple[str, ...] | None:
    """The allowed values of a string field, or None where any value passes the parser (then validate
    or the task decides)."""
    if name == "preset":
        return tuple(PRESETS)
    return CHOICES.get(name, TASK_CHOICES.get(name))


def whole_collections(frames: int, frames_per_batch: int) -> int:
    """frames rounded up to whole collections of frames_per_batch: what a collector collects for it (TorchRL
    collects whole batches), for the run's frames and its random-action frames alike."""
    return -(-int(frames) // int(frames_per_batch)) * int(frames_per_batch)


def preset_config(preset: str, **overrides) -> TrainConfig:
    """The config of a preset with overrides applied (None values ignored)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    values = {**PRESETS[preset], **{k: v for k, v in overrides.items() if v is not None}}
    return TrainConfig(preset=preset, **values)
