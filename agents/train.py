"""`heli train`: TorchRL SAC on the `helicopter` domain, in the straight-line style of TorchRL's SAC script.

A run folder holds: config.json, log/ (TorchRL CSV or TensorBoard logger), returns.csv (episode returns
per iteration), evals.jsonl (every 27-start evaluation), curve.png, policy_best.pt and policy_last.pt
(policy files for `heli eval --controller sac:PATH`), checkpoint.pt and replay/ (what --resume needs),
and summary.json.
"""

from __future__ import annotations

import copy
import io
import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import torch
import tqdm
from torchrl.record.loggers import get_logger

from agents.evaluate import evaluate
from agents.io import write_atomic, write_json
from agents.policy import CheckpointError, SACPolicy, read_checkpoint, save_policy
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

TRAIN_FORMAT = "heli-mj-train/1"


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


def _save_checkpoint(out: Path, state: dict, replay_buffer) -> None:
    """checkpoint.pt (atomic) and replay/ (written beside, then swapped in)."""
    tmp = out / "replay.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    replay_buffer.dumps(tmp)
    (tmp / "frames.txt").write_text(str(state["counters"]["frames"]))
    old = out / "replay.old"
    shutil.rmtree(old, ignore_errors=True)
    if (out / "replay").exists():
        (out / "replay").rename(old)
    tmp.rename(out / "replay")
    shutil.rmtree(old, ignore_errors=True)
    buf = io.BytesIO()
    torch.save(state, buf)
    write_atomic(out / "checkpoint.pt", buf.getvalue())


def _truncate_logs(out: Path, frames: int) -> None:
    """Keep the rows of returns.csv and evals.jsonl up to `frames` (the checkpoint's frame count)."""
    returns_csv = out / "returns.csv"
    head, *rows = returns_csv.read_text().splitlines()
    kept = [r for r in rows if int(r.split(",")[1]) <= frames]
    write_atomic(returns_csv, ("\n".join([head, *kept]) + "\n").encode())
    evals = out / "evals.jsonl"
    if evals.exists():
        lines = [ln for ln in evals.read_text().splitlines() if json.loads(ln)["frames"] <= frames]
        write_atomic(evals, "".join(f"{ln}\n" for ln in lines).encode())


def load_run(run_dir: Path) -> tuple[TrainConfig, dict]:
    """The config and training checkpoint of a run folder (for --resume)."""
    try:
        cfg = TrainConfig.from_json(json.loads((run_dir / "config.json").read_text()))
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise CheckpointError(f"{run_dir} is not a heli train run folder (config.json: {e})") from None
    state = read_checkpoint(run_dir / "checkpoint.pt")
    if not isinstance(state, dict) or state.get("format") != TRAIN_FORMAT:
        raise CheckpointError(f"{run_dir / 'checkpoint.pt'} is not a heli train checkpoint")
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
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "config.json", cfg.to_json())
    set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)  # networks and exploration; the environments are seeded by set_seed

    # Environment, agent, loss, optimiser, replay buffer.
    counters = {"frames": 0, "iteration": 0, "updates": 0, "wall_s": 0.0}
    if resume is not None:
        counters.update(resume["counters"])
    env = make_environment(cfg, seed=cfg.seed + counters["iteration"])
    obs_keys = observation_keys(env.base_env)
    policy_cfg = _policy_config(cfg, env, obs_keys)
    actor, qvalue, actor_net = make_agent(cfg, env)
    loss, target_updater = make_loss(cfg, actor, qvalue)
    optimizer = make_optimizer(cfg, loss)
    replay_buffer = make_replay_buffer(cfg)
    best = {"score": None, "summary": None}
    first_success = None
    if resume is not None:
        loss.load_state_dict(resume["loss"])
        optimizer.load_state_dict(resume["optimizer"])
        torch.set_rng_state(resume["torch_rng"])
        best = resume["best"]
        first_success = resume.get("first_success")
        replay_dir = out / "replay"
        if replay_dir.exists() and (replay_dir / "frames.txt").read_text() == str(counters["frames"]):
            replay_buffer.loads(replay_dir)

    # Collector: whatever is left of the run, random actions until init_random_frames.
    remaining = cfg.frames - counters["frames"]
    if remaining <= 0:
        raise ValueError(f"the run already has {counters['frames']} frames; ask for more with --frames")
    random_frames = max(0, cfg.init_random_frames - len(replay_buffer))
    collector = make_collector(
        cfg, env, actor, remaining, random_frames, seed=cfg.seed + counters["iteration"]
    )
    logger = get_logger(cfg.logger, logger_name=str(out / "log"), experiment_name="sac")

    update = make_update(loss, optimizer, target_updater)
    if cfg.compile:
        update = torch.compile(update)

    def save(final: bool = False) -> None:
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
        _save_checkpoint(out, state, replay_buffer)

    returns_csv = out / "returns.csv"
    if resume is None or not returns_csv.exists():
        returns_csv.write_text("iteration,frames,episodes,mean_return,std_return,min_return,max_return\n")
    else:  # drop what a run killed after its last checkpoint logged, so the logs continue from the checkpoint
        _truncate_logs(out, counters["frames"])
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
                    f.write(
                        f"{counters['iteration']},{counters['frames']},{len(ep_returns)},{ep_returns.mean():.4f},"
                        f"{ep_returns.std(unbiased=False):.4f},{ep_returns.min():.4f},{ep_returns.max():.4f}\n"
                    )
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
    save(final=True)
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
