"""`python -m benchmarks sim --host warp --device DEV`: the MuJoCo Warp host's helicopter control steps per second
at each N, and the aero's share of its step, beside the numpy host (MuJoCo's C library) at the same N.

On Warp's CPU device the figures say what the CPU does (each MuJoCo stage a kernel launch from Python: the
launches, not the arithmetic, set the time at small N); speed means something on a CUDA device.
"""

from __future__ import annotations

import statistics

from tqdm import tqdm

from benchmarks.sim import _batched_sim_stepper, _measure
from benchmarks.timing import spread_report
from heli_mj.batched import MAX_HELICOPTERS

SIZES = (1, 16, 256, 1024, 4096, 16384, 65536)
"""The default N: from one helicopter to 65,536 (the numpy host stops at MAX_HELICOPTERS)."""


def bench_warp(
    device: str = "cpu",
    ns: tuple[int, ...] = SIZES,
    repeats: int = 3,
    min_time_s: float = 0.5,
    control_steps: int = 8,
    progress: bool = False,
) -> dict:
    """Helicopter control steps per second (N x control steps per second) of `WarpHelicopter` on `device` and
    of `BatchedHelicopter` (numpy aero, MuJoCo's C library, one core) at each N, interleaved in the same rounds.

    Each call flies control_steps control steps (10 physics steps each) from a reset, controls set every control
    step. `warp_aero_share` / `numpy_host_aero_share`: the aero call's share of the simulator's time at each N
    (median over the rounds). Medians over `repeats` rounds of at least min_time_s each.

    Raises:
        ValueError: a device that is not present (heli_mj.warp_host.resolve_device).
    """
    from heli_mj.warp_host import WarpHelicopter, resolve_device

    device = resolve_device(device)
    steppers = {
        "warp_control_steps_per_s": {
            n: _batched_sim_stepper(n, heli=WarpHelicopter(n, device=device), control_steps=control_steps)
            for n in ns
        },
        "numpy_host_control_steps_per_s": {
            n: _batched_sim_stepper(n, control_steps=control_steps) for n in ns if n <= MAX_HELICOPTERS
        },
    }
    for per_n in steppers.values():  # warm up: Warp loads (or compiles) its kernels on the first step
        for fn in per_n.values():
            fn()
    samples = {key: {n: [] for n in per_n} for key, per_n in steppers.items()}
    shares = {key: {n: [] for n in per_n} for key, per_n in steppers.items()}
    for _ in tqdm(range(repeats), desc="bench warp", unit="round", disable=not progress, leave=False):
        for key, per_n in steppers.items():
            for n, fn in per_n.items():
                value, fraction = _measure(fn, min_time_s)
                samples[key][n].append(value)
                shares[key][n].append(fraction)
    doc: dict = {"device": device, "control_steps_per_call": control_steps}
    for key, per_n in samples.items():
        doc[key] = {n: statistics.median(v) for n, v in per_n.items()}
        doc[key.replace("control_steps_per_s", "aero_share")] = {
            n: statistics.median(v) for n, v in shares[key].items()
        }
    doc["warp_over_numpy_host"] = {
        n: doc["warp_control_steps_per_s"][n] / v for n, v in doc["numpy_host_control_steps_per_s"].items()
    }
    doc.update(spread_report({f"{key}_{n}": v for key, per_n in samples.items() for n, v in per_n.items()}))
    return doc


__all__ = ["SIZES", "bench_warp"]
