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
import signal
import time
from pathlib import Path

import numpy as np
import torch
import tqdm
from torchrl.record.loggers import get_logger

from agents.evaluate import evaluate
from agents.io import write_atomic, write_json
from agents.logs import RETURNS_HEADER, cut_back, returns_row
from agents.policy import CheckpointError, SACPolicy, read_checkpoint, save_policy
from agents.replay import check_replay, load_replay, prune_replay, replay_name, save_replay
from agents.sac import (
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
    set_threads,
    thesis_alpha,
)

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


def _eval_policy(actor_net, policy_cfg: dict, cfg: TrainConfig, progress: bool = False) -> dict:
    net = copy.deepcopy(actor_net).eval()
    policy = SACPolicy(net, policy_cfg["obs_keys"], np.asarray(policy_cfg["obs_scale"]), name="sac")
    doc, _ = evaluate(
        policy, cfg.task, seed=cfg.seed, task_kwargs={"action_mode": cfg.action_mode, "reward": cfg.reward},
        progress=progress,
    )  # fmt: skip
    return doc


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


def load_run(run_dir: Path) -> tuple[TrainConfig, dict]:
    """The config and training checkpoint of a run folder (for --resume), its replay file checked.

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
    check_replay(run_dir, state["replay"])
    return cfg, state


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


def train(cfg: TrainConfig, out_dir: str | Path, resume: dict | None = None, progress: bool = True) -> dict:
    """Train SAC; return the run summary.

    Ctrl-C (SIGINT) finishes the current iteration, saves a checkpoint and raises KeyboardInterrupt.
    """
    out = Path(out_dir)
    counters = {"frames": 0, "iteration": 0, "updates": 0, "wall_s": 0.0}
    if resume is not None:
        counters.update(resume["counters"])
    remaining = cfg.frames - counters["frames"]
    if remaining <= 0:
        raise ValueError(f"the run already has {counters['frames']} frames; ask for more with --frames")
    set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)  # networks and exploration; the environments are seeded by set_seed

    # Environment (its task constructor checks action mode and reward), agent, loss, optimiser, replay
    # buffer: all built, and a resumed run's state loaded, before anything is written.
    env = make_environment(cfg, seed=cfg.seed + counters["iteration"])
    obs_keys = observation_keys(env.base_env)
    policy_cfg = _policy_config(cfg, env, obs_keys)
    actor, qvalue, actor_net = make_agent(cfg, env)
    loss, target_updater = make_loss(cfg, actor, qvalue)
    optimizer = make_optimizer(cfg, loss)
    replay_buffer = make_replay_buffer(cfg)
    best = {"score": None, "summary": None}
    first_success = None
    replay_record = None
    if resume is not None:
        loss.load_state_dict(resume["loss"])
        optimizer.load_state_dict(resume["optimizer"])
        torch.set_rng_state(resume["torch_rng"])
        best = resume["best"]
        first_success = resume.get("first_success")
        replay_record = resume["replay"]
        load_replay(replay_buffer, out, replay_record)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "config.json", cfg.to_json())
    returns_csv = out / "returns.csv"
    if resume is None or not returns_csv.exists():
        write_atomic(returns_csv, RETURNS_HEADER.encode())
    # Drop what was logged after the checkpoint (a killed run's rows and torn lines, or a failed fresh
    # start's), so that the logs continue from the checkpoint.
    cut_back(out, counters["frames"])

    # Collector: whatever is left of the run, random actions until init_random_frames.
    random_frames = max(0, cfg.init_random_frames - len(replay_buffer))
    collector = make_collector(
        cfg, env, actor, remaining, random_frames, seed=cfg.seed + counters["iteration"]
    )
    logger = get_logger(cfg.logger, logger_name=str(out / "log"), experiment_name="sac")

    update = make_update(loss, optimizer, target_updater)
    if cfg.compile:
        update = torch.compile(update)

    def save() -> None:
        nonlocal replay_record
        save_policy(out / "policy_last.pt", actor_net, policy_cfg)
        state = {
            "format": TRAIN_FORMAT,
            "config": cfg.to_json(),
            "loss": loss.state_dict(),
            "optimizer": optimizer.state_dict(),
            "counters": dict(counters),
            "torch_rng": torch.get_rng_state(),
            "best": best,
            "first_success": first_success,
        }
        replay_record = _save_checkpoint(out, state, replay_buffer, replay_record)

    pbar = tqdm.tqdm(
        total=cfg.frames, initial=counters["frames"], desc=out.name, unit="frame", disable=not progress
    )
    num_updates = max(1, round(cfg.frames_per_batch * cfg.utd_ratio))
    next_eval = (counters["frames"] // cfg.eval_every + 1) * cfg.eval_every
    start_wall = time.perf_counter() - counters["wall_s"]
    last_return, last_eval = float("nan"), "-"
    interrupt = _GracefulInterrupt()
    try:
        for batch in collector:
            collector.update_policy_weights_()
            counters["iteration"] += 1
            frames = batch.numel()
            counters["frames"] += frames
            replay_buffer.extend(batch.reshape(-1))
            metrics = {}
            if cfg.alpha_schedule == "thesis":
                with torch.no_grad():
                    loss.log_alpha.fill_(np.log(thesis_alpha(counters["iteration"])))
            if len(replay_buffer) >= cfg.init_random_frames:
                for _ in range(num_updates):
                    loss_td = update(replay_buffer.sample())
                    counters["updates"] += 1
                metrics.update(
                    {
                        f"train/{k}": loss_td[k].item()
                        for k in ("loss_actor", "loss_qvalue", "alpha", "entropy")
                    }
                )
            done = batch["next", "done"].squeeze(-1)
            if done.any():
                ep_returns = batch["next", "episode_reward"][done].squeeze(-1) / cfg.reward_scale
                last_return = float(ep_returns.mean())
                metrics["train/episode_return"] = last_return
                metrics["train/episode_length"] = float(batch["next", "step_count"][done].float().mean())
                with returns_csv.open("a") as f:
                    f.write(returns_row(counters["iteration"], counters["frames"], ep_returns))
            counters["wall_s"] = time.perf_counter() - start_wall
            metrics["time/frames_per_s"] = counters["frames"] / max(counters["wall_s"], 1e-9)
            metrics["time/wall_s"] = counters["wall_s"]
            if counters["frames"] >= next_eval or counters["frames"] >= cfg.frames:
                next_eval += cfg.eval_every
                doc = _eval_policy(actor_net, policy_cfg, cfg, progress)
                s = doc["summary"]
                record = {"frames": counters["frames"], "wall_s": counters["wall_s"], "summary": s}
                with (out / "evals.jsonl").open("a") as f:
                    f.write(json.dumps(record) + "\n")
                metrics.update({f"eval/{k}": v for k, v in s.items() if isinstance(v, int | float)})
                if best["score"] is None or _score(s) > tuple(best["score"]):
                    best = {"score": list(_score(s)), "summary": s, "frames": counters["frames"]}
                    save_policy(out / "policy_best.pt", actor_net, policy_cfg)
                if first_success is None and s["success"] == s["total"]:
                    first_success = {"frames": counters["frames"], "wall_s": counters["wall_s"], "summary": s}
                last_eval = f"{s['success']}/{s['total']}"
                save()
            for key, value in metrics.items():
                logger.log_scalar(key, value, step=counters["frames"])
            pbar.update(frames)
            pbar.set_postfix(ret=f"{last_return:.0f}", eval=last_eval, upd=counters["updates"])
            if cfg.stop_on_success and first_success is not None:
                break
            if interrupt.requested:
                save()
                raise KeyboardInterrupt
    finally:
        interrupt.restore()
        pbar.close()
        collector.shutdown()
        _close_logger(logger)
    save()
    summary = {
        "frames": counters["frames"],
        "updates": counters["updates"],
        "wall_s": counters["wall_s"],
        "best": best,
        "first_27_of_27": first_success,
    }
    write_json(out / "summary.json", summary)
    try:
        from viz.figures import plot_training_curve

        plot_training_curve(returns_csv, out / "curve.png")
    except ImportError:
        pass
    return summary
