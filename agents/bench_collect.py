"""Collection speed of `heli train`'s collectors: one environment process versus several."""

from __future__ import annotations

import statistics
import time

import torch
from tqdm import tqdm

from agents.config import preset_config
from agents.sac import make_agent, make_collector, make_environment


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
        env = make_environment(cfg, seed=0)
        actor, _, _ = make_agent(cfg, env)
        rates = []
        for _ in range(repeats):
            collector = make_collector(cfg, env, actor, frames + cfg.frames_per_batch, random_frames=0)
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
