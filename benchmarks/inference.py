"""`python -m benchmarks inference`: one policy step in onnxruntime beside torch (batch 1, one core)."""

from __future__ import annotations

import os
import statistics
from pathlib import Path

import numpy as np
import torch

from agents.onnx_policy import INPUT_NAME, OUTPUT_NAME, load_onnx_policy
from agents.sac.export import DeterministicActor, sample_observations
from agents.sac.policy import load_policy
from benchmarks.timing import rate


def bench_inference(policy_path: str | Path, onnx_path: str | Path, rounds: int = 7,
                    min_time_s: float = 0.3, pin_core: bool = True) -> dict:  # fmt: skip
    """Median time per step [us] of one observation (batch 1) in onnxruntime and in torch, on one thread.

    Each round times every candidate for at least min_time_s, candidates interleaved; the medians over
    rounds are reported. "network" is the bare model call on a ready (1, obs_dim) float32 array/tensor;
    "act" is the controller's whole step from an observation dict (flattening included). With pin_core the
    process runs on one core.
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy = load_policy(policy_path)
        exported = load_onnx_policy(onnx_path)
        actor = DeterministicActor(policy.net, policy.scale).eval()
        one = {k: v[0] for k, v in sample_observations(policy, 1).items()}
        flat = np.concatenate([one[k] for k in policy.keys])[None].astype(np.float32)
        flat_t = torch.as_tensor(flat)
        session = exported.session

        def torch_network() -> None:
            with torch.no_grad():
                actor(flat_t)

        candidates = {
            "onnxruntime_network_us": lambda: session.run([OUTPUT_NAME], {INPUT_NAME: flat}),
            "torch_network_us": torch_network,
            "onnxruntime_act_us": lambda: exported.act(one),
            "torch_act_us": lambda: policy.act(one),
        }
        samples: dict[str, list[float]] = {k: [] for k in candidates}
        for _ in range(rounds):
            for key, fn in candidates.items():
                samples[key].append(1e6 / rate(_counted(fn), min_time_s))
    finally:
        torch.set_num_threads(threads)
    doc = {k: statistics.median(v) for k, v in samples.items()}
    doc["torch_over_onnxruntime_network"] = doc["torch_network_us"] / doc["onnxruntime_network_us"]
    doc["rounds"] = rounds
    doc["samples"] = samples
    return doc


def _counted(fn):
    """fn as benchmarks.timing.rate wants it: one call, returning 1."""

    def call() -> int:
        fn()
        return 1

    return call
