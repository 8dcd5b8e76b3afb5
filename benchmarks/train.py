"""`python -m benchmarks train`: SAC updates per second of TorchRL beside plain PyTorch, and collection speed."""

from __future__ import annotations

import statistics
import time

import torch
from tqdm import tqdm

from agents.sac import sac
from agents.sac.config import preset_config
from benchmarks.floor import cpu_peaks, sac_update_flops
from benchmarks.sac_reference import plain_sac_update
from benchmarks.timing import rate, spread_report


def bench_train(
    repeats: int = 5,
    min_time_s: float = 2.0,
    compile_update: bool = False,
    threads: int = 1,
    progress: bool = False,
    preset: str = "fast",
) -> dict:
    """SAC updates per second: TorchRL's SACLoss update (as `heli train` runs it) beside plain PyTorch.

    Same networks (`preset`'s), batch and Adam, `threads` torch threads (the training default);
    medians of interleaved rounds, with each figure's range and a warning when the rounds disagree by more
    than BUSY_SPREAD. progress: a bar (tqdm, stderr) over the rounds.
    """
    sac.set_threads(threads)

    cfg = preset_config(preset, envs=1, nominal_envs=0, privileged_critic=False)
    env = sac.make_environment(cfg, seed=0)
    actor, qvalue, _ = sac.make_agent(cfg, env)
    loss, target_updater = sac.make_loss(cfg, actor, qvalue)
    optimizer = sac.make_optimizer(cfg, loss)
    rb = sac.make_replay_buffer(cfg)
    rb.extend(env.rollout(2000, break_when_any_done=False).reshape(-1))

    step = sac.make_update(loss, optimizer, target_updater, compiled=compile_update)

    num_updates = cfg.updates_per_collection
    batches: list = []

    def torchrl_update() -> int:  # one update phase's batches drawn at once, as heli train does
        if not batches:
            batches.extend(sac.sample_batches(rb, cfg, num_updates))  # (a list: popped from the end)
        step(batches.pop())
        return 1

    obs_dim = env.observation_spec["observation"].shape[-1]
    plain_update = plain_sac_update(obs_dim, env.action_spec_unbatched.shape[-1], cfg, cfg.batch_size)
    for _ in range(5):  # warm up (and compile)
        torchrl_update()
        plain_update()
    samples: dict[str, list[float]] = {"torchrl_updates_per_s": [], "plain_torch_updates_per_s": []}
    for _ in tqdm(range(repeats), desc="bench train", unit="round", disable=not progress, leave=False):
        samples["torchrl_updates_per_s"].append(rate(torchrl_update, min_time_s))
        samples["plain_torch_updates_per_s"].append(rate(plain_update, min_time_s))
    doc: dict = {k: statistics.median(v) for k, v in samples.items()}
    doc["ratio"] = doc["torchrl_updates_per_s"] / doc["plain_torch_updates_per_s"]
    flops = sac_update_flops(
        obs_dim, env.action_spec_unbatched.shape[-1], cfg.actor_hidden, cfg.critic_hidden, cfg.batch_size
    )
    peak = cpu_peaks()["fp32_gemm_flop_per_s"]
    doc.update(
        update_mflop=flops / 1e6,
        fp32_gemm_flop_per_s=peak,
        floor_updates_per_s=peak / flops,
        torchrl_over_floor=doc["torchrl_updates_per_s"] * flops / peak,
        plain_torch_over_floor=doc["plain_torch_updates_per_s"] * flops / peak,
    )
    doc.update(spread_report(samples))
    doc.update(
        preset=preset,
        batch_size=cfg.batch_size,
        actor_hidden=list(cfg.actor_hidden),
        critic_hidden=list(cfg.critic_hidden),
        torch_threads=torch.get_num_threads(),
        compiled=compile_update,
        repeats=repeats,
        samples=samples,
    )
    return doc


def bench_collection(
    workers: tuple[int, ...] = (1, 2), frames: int = 6_000, repeats: int = 3, progress: bool = False
) -> dict:
    """Frames per second gathered by TorchRL's Collector (1) or MultiSyncCollector (>1), policy acting.

    Each measurement collects `frames` frames after one warm-up batch; medians of `repeats`. progress shows
    a bar (tqdm, stderr) over the measurements.
    """
    out: dict[str, dict[int, float]] = {"collection_frames_per_s": {}}
    bar = tqdm(
        total=len(workers) * repeats, desc="bench collection", unit="run", disable=not progress, leave=False
    )
    for n in workers:
        cfg = preset_config("fast", workers=n, frames_per_batch=500)
        env = sac.make_environment(cfg, seed=0)
        actor, _, _ = sac.make_agent(cfg, env)
        rates = []
        for _ in range(repeats):
            collector = sac.make_collector(cfg, env, actor, frames + cfg.frames_per_batch, random_frames=0)
            it = iter(collector)
            next(it)  # start-up of the worker processes is not counted
            start, got = time.perf_counter(), 0
            with torch.no_grad():
                for batch in it:
                    got += batch.numel()
            rates.append(got / (time.perf_counter() - start))
            collector.shutdown()
            bar.update()
        out["collection_frames_per_s"][n] = statistics.median(rates)
    bar.close()
    return out
