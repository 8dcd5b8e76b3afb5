"""`heli train`: TorchRL SAC on the `helicopter` domain, in the straight-line style of TorchRL's SAC script.

A run folder holds: config.json, log/ (TorchRL CSV or TensorBoard logger), returns.csv (episode returns
per iteration), evals.jsonl (every 27-start evaluation), curve.png, policy_best.pt and policy_last.pt
(policy files for `heli eval --controller sac:PATH`), checkpoint.pt and replay/ (what --resume needs),
and summary.json.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import logging
import signal
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import tqdm
from torchrl.record.loggers import get_logger

from agents.errors import CheckpointError
from agents.sac.evaluator import Evaluations
from agents.sac.io import folder_lock, remove_temporaries
from agents.sac.logs import RETURNS_HEADER, cut_back, read_returns, returns_row
from agents.sac.policy import read_checkpoint, save_policy
from agents.sac.replay import check_replay, load_replay, prune_replay, replay_name, save_replay
from agents.sac.sac import (
    TrainConfig,
    make_agent,
    make_collector,
    make_environment,
    make_loss,
    make_optimizer,
    make_replay_buffer,
    make_update,
    observation_keys,
    observation_scale,
    sample_batches,
    set_threads,
    thesis_alpha,
)
from heli_mj.files import write_atomic, write_json

TRAIN_FORMAT = "heli-mj-train/2"
"""Checkpoint format; 2 records the replay file (name, size, SHA-256) it goes with."""


def _policy_config(cfg: TrainConfig, env, obs_keys: list[str]) -> dict:
    return {
        "obs_dim": env.observation_spec["observation"].shape[-1],
        "action_dim": env.action_spec_unbatched.shape[-1],
        "hidden": list(cfg.actor_hidden),
        "obs_keys": obs_keys,
        "obs_scale": observation_scale(env),
        "action_mode": cfg.action_mode,
        "task": cfg.task,
        "reward": cfg.reward,
        "seed": cfg.seed,
    }


def _score(summary: dict) -> tuple:
    """Order evaluations: more successes first, then shorter max settle time."""
    settle = summary["max_settle_time_s"]
    return (summary["success"], -(settle if settle is not None else 1e9))


def _save_checkpoint(out: Path, state: dict, replay_buffer, previous: dict | None) -> dict:
    """Write the replay file, then checkpoint.pt that records it (both atomic), then drop older replay files.

    A failure at any point (a full disk) leaves the previous checkpoint and its replay file as they were.
    Returns the replay record now in checkpoint.pt.
    """
    frames = state["counters"]["frames"]
    record = previous
    if previous is None or previous["file"] != replay_name(frames):
        record = save_replay(replay_buffer, out, frames)
    buf = io.BytesIO()
    torch.save({**state, "replay": record}, buf)
    try:
        write_atomic(out / "checkpoint.pt", buf.getvalue())
    except BaseException:
        if record is not previous:
            (out / record["file"]).unlink(missing_ok=True)
        raise
    prune_replay(out, keep=record["file"])
    return record


def _close_logger(logger) -> None:
    """Close the TorchRL CSV logger's files now: after a failed write (a full disk) closing flushes again and
    fails; here that is ignored (the error is already being reported), not printed at exit by __del__."""
    for f in getattr(getattr(logger, "experiment", None), "files", {}).values():
        with contextlib.suppress(OSError):
            f.close()


def load_run(run_dir: Path, with_replay: bool = True) -> tuple[TrainConfig, dict]:
    """The config and training checkpoint of a run folder (for --resume), its replay file checked unless
    not `with_replay` (a warm start takes the networks only).

    Raises:
        CheckpointError: not a run folder, a corrupt checkpoint, or a missing or damaged replay buffer.
    """
    try:
        cfg = TrainConfig.from_json(json.loads((run_dir / "config.json").read_text()))
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise CheckpointError(f"{run_dir} is not a heli train run folder (config.json: {e})") from None
    state = read_checkpoint(run_dir / "checkpoint.pt")
    if not isinstance(state, dict) or not str(state.get("format", "")).startswith("heli-mj-train/"):
        raise CheckpointError(f"{run_dir / 'checkpoint.pt'} is not a heli train checkpoint")
    if state["format"] != TRAIN_FORMAT:
        raise CheckpointError(
            f"{run_dir / 'checkpoint.pt'} was written by another heli-mj version ({state['format']}, this one "
            f"reads {TRAIN_FORMAT}); start a new run"
        )
    if with_replay:
        check_replay(run_dir, state["replay"])
    return cfg, state


def _warm_start(loss, run_dir: Path) -> None:
    """Load the networks and temperature of run_dir's checkpoint into loss (--init-from).

    Raises:
        CheckpointError: not a run folder, or networks of other sizes (observations, actions, layers).
    """
    _, state = load_run(run_dir, with_replay=False)
    ours, theirs = loss.state_dict(), state.get("loss", {})
    shape = {k: tuple(getattr(v, "shape", ())) for k, v in theirs.items()}
    differ = sorted(set(shape) ^ set(ours)) + [
        k for k in ours if k in shape and shape[k] != tuple(ours[k].shape)
    ]
    if differ:
        raise CheckpointError(
            f"--init-from {run_dir}: its networks do not fit this run's (observations, actions or layer sizes "
            f"differ, first at {differ[0]})"
        )
    loss.load_state_dict(theirs)


class _GracefulInterrupt:
    """Turns the first Ctrl-C into a request the loop honours at the end of an iteration (a second one
    interrupts at once), so that a checkpoint is never written from a half-done update."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        signal.signal(signal.SIGINT, self._previous)


@dataclass
class _Run:
    """What a training run carries from phase to phase: its config and folder, counters, the agent, its loss
    and optimiser, the replay buffer, the best evaluation so far and the replay file the checkpoint records."""

    cfg: TrainConfig
    out: Path
    counters: dict
    env: object
    policy_cfg: dict
    actor: object
    actor_net: torch.nn.Module
    loss: object
    optimizer: torch.optim.Optimizer
    update: object
    replay_buffer: object
    best: dict = field(default_factory=lambda: {"score": None, "summary": None})
    first_success: dict | None = None
    replay_record: dict | None = None
    best_actor: dict | None = None
    """The best evaluation's actor weights: in the checkpoint, from which policy_best.pt is written."""
    start_wall: float = 0.0
    """time.perf_counter() when the run's clock (counters["wall_s"]) read 0."""

    @property
    def returns_csv(self) -> Path:
        return self.out / "returns.csv"


def _build(cfg: TrainConfig, out: Path, resume: dict | None) -> _Run:
    """Environment (its task constructor checks action mode and reward), agent, loss, optimiser, replay
    buffer: all built, and a resumed run's state loaded, before anything is written."""
    counters = {"frames": 0, "iteration": 0, "updates": 0, "wall_s": 0.0}
    if resume is not None:
        counters.update(resume["counters"])
    if cfg.frames - counters["frames"] <= 0:
        raise ValueError(f"the run already has {counters['frames']} frames; ask for more with --frames")
    set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)  # networks and exploration; the environments are seeded by set_seed
    env = make_environment(cfg, seed=cfg.seed + counters["iteration"])
    policy_cfg = _policy_config(cfg, env, observation_keys(env.base_env, cfg))
    actor, qvalue, actor_net = make_agent(cfg, env)
    loss, target_updater = make_loss(cfg, actor, qvalue)
    optimizer = make_optimizer(cfg, loss)
    update = make_update(loss, optimizer, target_updater, compiled=cfg.compile)
    run = _Run(cfg, out, counters, env, policy_cfg, actor, actor_net, loss, optimizer, update,
               make_replay_buffer(cfg))  # fmt: skip
    if resume is None and cfg.init_from is not None:
        _warm_start(loss, Path(cfg.init_from))
    if resume is not None:
        loss.load_state_dict(resume["loss"])
        optimizer.load_state_dict(resume["optimizer"])
        torch.set_rng_state(resume["torch_rng"])
        run.best = resume["best"]
        run.first_success = resume.get("first_success")
        run.best_actor = resume.get("best_actor")  # None in checkpoints that predate best_actor
        run.replay_record = resume["replay"]
        load_replay(run.replay_buffer, out, run.replay_record)
    return run


def _prepare_folder(run: _Run, resumed: bool) -> None:
    """Write config.json and the header of returns.csv, and drop what was logged after the checkpoint (a
    killed run's rows and torn lines, or a failed fresh start's) and the temporary files of writes a kill
    cut short, so that the logs continue from it."""
    run.out.mkdir(parents=True, exist_ok=True)
    remove_temporaries(run.out)  # a killed run's half-written files (train() holds the folder's lock)
    if resumed and run.best_actor is not None:  # a kill after the checkpoint, before policy_best.pt
        _write_best(run)
    write_json(run.out / "config.json", run.cfg.to_json())
    if not resumed or not run.returns_csv.exists():
        write_atomic(run.returns_csv, RETURNS_HEADER.encode())
    cut_back(run.out, run.counters["frames"])


def _save(run: _Run) -> None:
    """policy_last.pt, then the checkpoint with its replay file (agents.sac.replay)."""
    save_policy(run.out / "policy_last.pt", run.actor_net, run.policy_cfg)
    state = {
        "format": TRAIN_FORMAT,
        "config": run.cfg.to_json(),
        "loss": run.loss.state_dict(),
        "optimizer": run.optimizer.state_dict(),
        "counters": dict(run.counters),
        "torch_rng": torch.get_rng_state(),
        "best": run.best,
        "first_success": run.first_success,
        "best_actor": run.best_actor,
    }
    run.replay_record = _save_checkpoint(run.out, state, run.replay_buffer, run.replay_record)


def _learn(run: _Run, num_updates: int) -> dict:
    """The update phase of one iteration: the thesis's temperature, then num_updates SAC steps once the
    buffer holds init_random_frames; the last step's losses as train/ metrics."""
    if run.cfg.alpha_schedule == "thesis":
        with torch.no_grad():
            run.loss.log_alpha.fill_(np.log(thesis_alpha(run.counters["iteration"])))
    if len(run.replay_buffer) < run.cfg.init_random_frames:
        return {}
    for batch in sample_batches(run.replay_buffer, run.cfg, num_updates):
        loss_td = run.update(batch)
        run.counters["updates"] += 1
    return {f"train/{k}": loss_td[k].item() for k in ("loss_actor", "loss_qvalue", "alpha", "entropy")}


def _log_episodes(run: _Run, batch) -> dict:
    """The returns of the episodes that ended in the batch (unscaled) into returns.csv; their mean return
    and length as train/ metrics."""
    done = batch["next", "done"].squeeze(-1)
    if not done.any():
        return {}
    ep_returns = batch["next", "episode_reward"][done].squeeze(-1) / run.cfg.reward_scale
    with run.returns_csv.open("a") as f:
        f.write(returns_row(run.counters["iteration"], run.counters["frames"], ep_returns))
    return {
        "train/episode_return": float(ep_returns.mean()),
        "train/episode_length": float(batch["next", "step_count"][done].float().mean()),
    }


@dataclass
class _Pending:
    """An evaluation started and not yet recorded: the frames, updates and actor weights it evaluates, its
    document to come."""

    frames: int
    updates: int
    weights: dict
    doc: Future


def _start_evaluation(run: _Run, evaluations: Evaluations) -> _Pending:
    """Start the 27-start evaluation of the current policy (agents.sac.evaluator)."""
    weights = {k: v.detach().clone() for k, v in run.actor_net.state_dict().items()}
    doc = evaluations.start(weights, run.policy_cfg, run.cfg)
    return _Pending(run.counters["frames"], run.counters["updates"], weights, doc)


def _record_evaluation(run: _Run, pending: _Pending) -> dict:
    """An evaluation's result (waited for): appended to evals.jsonl, its weights kept as the best when it
    beats the best so far, the first 27/27 noted, then a checkpoint, then policy_best.pt (so that
    policy_best.pt, the checkpoint's best and summary.json agree after a kill at any point). The row's
    frames and updates are those of the weights it flew; its wall_s and unix_time_s are when its result
    was in.
    Returns its summary."""
    doc = pending.doc.result()
    run.counters["wall_s"] = time.perf_counter() - run.start_wall
    frames, wall_s, s = pending.frames, run.counters["wall_s"], doc["summary"]
    row = {"frames": frames, "updates": pending.updates, "wall_s": wall_s, "unix_time_s": time.time(),
           "summary": s}  # fmt: skip
    if "per_task" in doc:  # --tasks: each task's summary too
        row["per_task"] = doc["per_task"]
    with (run.out / "evals.jsonl").open("a") as f:
        f.write(json.dumps(row) + "\n")
    improved = run.best["score"] is None or _score(s) > tuple(run.best["score"])
    if improved:
        run.best = {"score": list(_score(s)), "summary": s, "frames": frames}
        run.best_actor = pending.weights
    if run.first_success is None and s["success"] == s["total"]:
        run.first_success = {"frames": frames, "wall_s": wall_s, "summary": s}
    _save(run)
    if improved:  # after the checkpoint that records it: a kill in between is mended by --resume
        _write_best(run)
    return s


def _write_best(run: _Run) -> None:
    """policy_best.pt from the best evaluation's weights (run.best_actor, which the checkpoint holds)."""
    net = copy.deepcopy(run.actor_net)
    net.load_state_dict(run.best_actor)
    save_policy(run.out / "policy_best.pt", net, run.policy_cfg)


def _stops(cfg: TrainConfig, run: _Run) -> bool:
    """--stop-on-success: a 27/27 evaluation was reached (with --stop-settle, the best one settles in time)."""
    if run.first_success is None:
        return False
    if cfg.stop_settle is None:
        return True
    settle = run.best["summary"]["max_settle_time_s"]
    return run.best["summary"]["success"] == run.best["summary"]["total"] and settle <= cfg.stop_settle


def _finish(run: _Run) -> dict:
    """The final checkpoint, summary.json and curve.png; returns the summary."""
    _save(run)
    summary = {
        "frames": run.counters["frames"],
        "updates": run.counters["updates"],
        "wall_s": run.counters["wall_s"],
        "best": run.best,
        "first_27_of_27": run.first_success,
    }
    write_json(run.out / "summary.json", summary)
    try:
        from viz.figures import plot_training_curve
    except ImportError:  # no `viz` extra: no curve
        return summary
    rows = read_returns(run.returns_csv)
    if rows:  # a run in which no episode ended has no curve to draw
        plot_training_curve(rows, run.out / "curve.png")
    return summary


def train(cfg: TrainConfig, out_dir: str | Path, resume: dict | None = None, progress: bool = True) -> dict:
    """Train SAC; return the run summary.

    Each iteration collects frames_per_batch frames, runs its update phase, logs the episodes that ended
    and, every eval_every frames, evaluates from the 27 starts and checkpoints.
    Ctrl-C (SIGINT) finishes the current iteration, saves a checkpoint and raises KeyboardInterrupt.
    TorchRL's INFO log lines (its storage's initialisation) are held back while it runs; its warnings pass.
    The run folder is locked while it runs (`agents.sac.io.folder_lock`): a second process on it is refused.

    Raises:
        FolderInUse: another process is training in out_dir.
        ValueError: a new run (no resume) in a folder that already holds one.
    """
    torchrl_log = logging.getLogger("torchrl")
    level = torchrl_log.level
    torchrl_log.setLevel(max(level, logging.WARNING))
    try:
        with folder_lock(out_dir):
            if resume is None and (Path(out_dir) / "checkpoint.pt").exists():  # checked under the lock
                raise ValueError(
                    f"{out_dir} already holds a run; continue it with --resume {out_dir} or pick another --out"
                )
            return _train(cfg, out_dir, resume, progress)
    finally:
        torchrl_log.setLevel(level)


def _train(cfg: TrainConfig, out_dir: str | Path, resume: dict | None, progress: bool) -> dict:
    with Evaluations(cfg.eval_workers, progress) as evaluations:  # its worker starts while the run builds
        return _train_with(evaluations, cfg, out_dir, resume, progress)


def _train_with(evaluations: Evaluations, cfg: TrainConfig, out_dir: str | Path, resume: dict | None,
                progress: bool) -> dict:  # fmt: skip
    run = _build(cfg, Path(out_dir), resume)
    out, counters = run.out, run.counters
    _prepare_folder(run, resume is not None)
    # Collector: whatever is left of the run, random actions until init_random_frames.
    random_frames = max(0, cfg.init_random_frames - len(run.replay_buffer))
    collector = make_collector(cfg, run.env, run.actor, cfg.frames - counters["frames"], random_frames,
                               seed=cfg.seed + counters["iteration"])  # fmt: skip
    logger = get_logger(cfg.logger, logger_name=str(out / "log"), experiment_name="sac")
    pbar = tqdm.tqdm(
        total=cfg.frames, initial=counters["frames"], desc=out.name, unit="frame", disable=not progress
    )
    num_updates = cfg.updates_per_collection
    next_eval = (counters["frames"] // cfg.eval_every + 1) * cfg.eval_every
    run.start_wall = time.perf_counter() - counters["wall_s"]
    last_return, last_eval = float("nan"), "-"
    pending: _Pending | None = None  # an evaluation started in a worker, recorded an iteration later
    interrupt = _GracefulInterrupt()
    try:
        for batch in collector:
            collector.update_policy_weights_()
            counters["iteration"] += 1
            counters["frames"] += batch.numel()
            run.replay_buffer.extend(batch.reshape(-1))
            metrics = {**_learn(run, num_updates), **_log_episodes(run, batch)}
            last_return = metrics.get("train/episode_return", last_return)
            counters["wall_s"] = time.perf_counter() - run.start_wall
            metrics["time/frames_per_s"] = counters["frames"] / max(counters["wall_s"], 1e-9)
            metrics["time/wall_s"] = counters["wall_s"]
            due = counters["frames"] >= next_eval or counters["frames"] >= cfg.frames
            recorded = []  # (frames evaluated, summary)
            if pending is not None:  # started an iteration ago
                recorded.append((pending.frames, _record_evaluation(run, pending)))
                pending = None
            stopping = cfg.stop_on_success and _stops(cfg, run)
            if due and not stopping:
                next_eval += cfg.eval_every
                pending = _start_evaluation(run, evaluations)
                if not evaluations.in_background or counters["frames"] >= cfg.frames:
                    recorded.append((pending.frames, _record_evaluation(run, pending)))
                    pending = None
            for key, value in metrics.items():
                logger.log_scalar(key, value, step=counters["frames"])
            for frames, s in recorded:  # logged at the frames of the weights evaluated
                for key, value in s.items():
                    if isinstance(value, int | float):
                        logger.log_scalar(f"eval/{key}", value, step=frames)
                last_eval = f"{s['success']}/{s['total']}"
            pbar.update(batch.numel())
            pbar.set_postfix(ret=f"{last_return:.0f}", eval=last_eval, upd=counters["updates"])
            if stopping or (cfg.stop_on_success and _stops(cfg, run)):
                break
            if interrupt.requested:
                if pending is not None:  # a few seconds at most: the evaluation is not lost
                    _record_evaluation(run, pending)
                _save(run)
                raise KeyboardInterrupt
    finally:
        interrupt.restore()
        pbar.close()
        collector.shutdown()
        _close_logger(logger)
    return _finish(run)
