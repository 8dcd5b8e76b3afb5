"""The floors the speed benchmarks quote their figures against: the fastest this CPU could do the work, from
its operation count and memory traffic and the CPU's own measured peak rates (one core).

- A batched physics step: MuJoCo's own step of the N-body model (measured, `bare_mujoco_...`: we do not
  rewrite MuJoCo) plus the aero of N helicopters as one fused pass, whose time is the larger of its
  arithmetic (the elementwise operations `aero_operations` counts, one per helicopter each) at the core's
  float64 peak and its memory traffic (each helicopter's inputs and outputs once, FUSED_BYTES_PER_HELICOPTER)
  at the core's bandwidth.
- A SAC update: the FLOPs of its matrix products (`sac_update_flops`) at the core's float32 GEMM peak.
"""

from __future__ import annotations

import collections
import itertools
import time

import numpy as np

FUSED_BYTES_PER_HELICOPTER = 8 * (9 + 6 + 4 + 3 + 4 + 6 + 4)
"""What a fused aero pass must read and write per helicopter and physics step [bytes]: xmat 9, qvel 6,
flapping 4, wind 3, controls 4 in; the joint force 6 and the new flapping 4 out (float64)."""


def _best_rate(fn, work: float, min_time_s: float) -> float:
    """The best of repeated calls of fn, as work per second (a peak: the best round, not the median)."""
    fn()
    best, start = float("inf"), time.perf_counter()
    while time.perf_counter() - start < min_time_s:
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return work / best


def cpu_peaks(min_time_s: float = 0.5) -> dict:
    """This core's measured peaks: float64 and float32 GEMM FLOP/s (torch on one thread, 1024 x 1024; numpy's
    float64 512 x 512 where torch is not installed, whose BLAS may use more than one core) and copy bandwidth
    [bytes/s] within the caches (2 x 512 KiB) and from memory (2 x 128 MiB)."""
    peaks = {}
    for name, size in (("cache_bandwidth_bytes_per_s", 1 << 16), ("memory_bandwidth_bytes_per_s", 1 << 24)):
        src, dst = np.ones(size), np.empty(size)
        peaks[name] = _best_rate(lambda src=src, dst=dst: np.copyto(dst, src), 2 * 8 * size, min_time_s)
    try:
        import torch
    except ImportError:
        a = np.random.default_rng(0).standard_normal((512, 512))
        return {"fp64_gemm_flop_per_s": _best_rate(lambda: a @ a, 2 * 512**3, min_time_s), **peaks}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    for name, dtype in (("fp64_gemm_flop_per_s", torch.float64), ("fp32_gemm_flop_per_s", torch.float32)):
        x = torch.randn(1024, 1024, dtype=dtype)
        peaks[name] = _best_rate(lambda x=x: x @ x, 2 * 1024**3, min_time_s)
    torch.set_num_threads(threads)
    return peaks


def aero_operations(n: int = 64) -> int:
    """Elementwise numpy operations one batched physics step's aero makes (`heli_mj.physics.joint_force` on
    (n,) arrays, counted by a recording array type): each is one arithmetic operation per helicopter."""
    import aero
    from heli_mj.physics import joint_force

    counts: collections.Counter = collections.Counter()

    class Counted(np.ndarray):
        def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
            counts[ufunc.__name__] += 1
            plain = [i.view(np.ndarray) if isinstance(i, Counted) else i for i in inputs]
            out = getattr(ufunc, method)(*plain, **kwargs)
            return out.view(Counted) if isinstance(out, np.ndarray) else out

        def __array_function__(self, func, types, args, kwargs):
            counts[func.__name__] += 1
            plain = [a.view(np.ndarray) if isinstance(a, Counted) else a for a in args]
            out = func(*plain, **kwargs)
            return out.view(Counted) if isinstance(out, np.ndarray) else out

    # Level at rest with the hover collective (every branch is computed for arrays, so the values do not
    # change the count): xmat, qvel, flapping, wind, controls as the batched host hands them over.
    rows = [np.tile(np.eye(3).ravel()[:, None], n), np.zeros((6, n)), np.zeros((4, n)), np.zeros((3, n))]
    rows.append(np.tile(aero.hover_trim()[1][:, None], n))
    joint_force(*(r.view(Counted) for r in rows), aero.HeliParams())
    return sum(counts.values())


def batched_step_floor_s(n: int, bare_mujoco_step_s: float, peaks: dict, operations: int) -> dict:
    """The floor of one physics step of n helicopters [s]: MuJoCo's measured step plus a fused aero pass."""
    compute_s = operations * n / peaks["fp64_gemm_flop_per_s"]
    traffic_s = FUSED_BYTES_PER_HELICOPTER * n / peaks["cache_bandwidth_bytes_per_s"]
    aero_s = max(compute_s, traffic_s)
    return {"aero_floor_s": aero_s, "mujoco_s": bare_mujoco_step_s, "floor_s": aero_s + bare_mujoco_step_s}


def sac_update_flops(obs_dim: int, act_dim: int, actor_hidden, critic_hidden, batch: int) -> float:
    """FLOPs of the matrix products of one SAC update (two critics, their targets, a Gaussian actor).

    A linear layer costs 2 B i o forward, 4 B i o backward (input and weight gradients). One update runs:
    the actor and both target critics forward on the next observations; both critics forward and backward
    (their loss); the actor forward, both critics forward and backward to the action (their weights held),
    the actor backward (its loss): 4 actor and 12 critic forward-equivalents.
    """

    def forward(sizes) -> float:
        return sum(2.0 * batch * i * o for i, o in itertools.pairwise(sizes))

    actor = forward([obs_dim, *actor_hidden, 2 * act_dim])
    critic = forward([obs_dim + act_dim, *critic_hidden, 1])
    return 4 * actor + 12 * critic


__all__ = [
    "FUSED_BYTES_PER_HELICOPTER",
    "aero_operations",
    "batched_step_floor_s",
    "cpu_peaks",
    "sac_update_flops",
]
