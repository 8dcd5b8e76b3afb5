"""`python -m benchmarks solve`: how long a `heli train` preset takes to solve `hover`, seed after seed.

Each seed is one whole `heli train --preset P --seed S --stop-on-success --stop-settle G` process (start-up,
evaluations and checkpoints included), where G is GOOD_SETTLE_RATIO x LQR's max settle time: the run goes on
past its first 27/27 until an evaluation is a good hover. From the run's evals.jsonl: the frames, updates and
whole-process seconds to the first 27/27 and to the first good hover, with the median, interquartile range
and max over the seeds, and each time as a ratio to its floor: the seconds this CPU would need for the same
updates and the same helicopter steps at its peak rates (`training_floor`, benchmarks.floor). Run it with
nothing else on the machine: a second CPU-bound process slows a torch run many times over.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from agents.evaluate import cell, evaluate
from agents.metrics import GOOD_SETTLE_RATIO

MILESTONES = ("first_27", "good")
"""What each seed's row reports: its first 27/27 evaluation, its first good hover."""


def _milestones(evals_path: Path, launch_unix_s: float, good_settle_s: float) -> dict:
    """Frames and whole-process seconds at the first 27/27 row and the first good row of evals.jsonl (None
    where never reached)."""
    out = {f"{m}_{k}": None for m in MILESTONES for k in ("frames", "updates", "s", "max_settle_s")}
    rows = [json.loads(line) for line in evals_path.read_text().splitlines() if line.strip()]
    for row in rows:
        s = row["summary"]
        if s["success"] != s["total"]:
            continue
        reached = {"first_27": True, "good": s["max_settle_time_s"] <= good_settle_s + 1e-9}
        for m in MILESTONES:
            if reached[m] and out[f"{m}_frames"] is None:
                out[f"{m}_frames"] = int(row["frames"])
                out[f"{m}_updates"] = row.get("updates")  # (older rows lack it)
                out[f"{m}_s"] = float(row["unix_time_s"] - launch_unix_s)
                out[f"{m}_max_settle_s"] = float(s["max_settle_time_s"])
    return out


def _quantile(ordered: list[float], q: float) -> float | None:
    """The q-quantile (linear interpolation) of sorted values, where a seed that never got there counts as
    later than every other (inf); None where the quantile falls on such a seed."""
    position = q * (len(ordered) - 1)
    lo, hi = math.floor(position), math.ceil(position)
    if math.isinf(ordered[hi]):
        return None
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (position - lo)


def _stats(values: list[float | None]) -> dict:
    """Median, quartiles and max over every seed, a seed that never got there counted as later than any
    (so a figure is None where it falls on such seeds), and how many seeds got there."""
    ordered = sorted(math.inf if v is None else float(v) for v in values)
    quantiles = {
        k: _quantile(ordered, q) for k, q in (("q25", 0.25), ("median", 0.5), ("q75", 0.75), ("max", 1.0))
    }
    return {"reached": sum(v is not None for v in values), **quantiles}


def training_floor(preset: str, min_time_s: float = 1.0) -> dict:
    """The fastest this CPU could do what a run of `preset` does (benchmarks.floor), per unit: one SAC update
    (the FLOPs of its matrix products at the core's float32 GEMM peak) and one control step of the preset's
    cfg.envs helicopters (MuJoCo's own measured step of the cfg.envs-body model plus one fused aero pass, per
    physics step). Start-up, evaluations and the libraries' bookkeeping have no floor: they are what a run's
    ratio to it measures. The critics' privileged input, where a preset has one, is not counted (a lower
    floor)."""
    from agents.sac import sac
    from agents.sac.config import preset_config
    from benchmarks.floor import cpu_peaks, sac_update_flops
    from benchmarks.sim import bare_batched_stepper, batched_floor
    from benchmarks.timing import rate

    cfg = preset_config(preset)
    env = sac.make_environment(cfg, seed=0)
    obs_dim, act_dim = env.observation_spec["observation"].shape[-1], env.action_spec_unbatched.shape[-1]
    env.close()
    flops = sac_update_flops(obs_dim, act_dim, cfg.actor_hidden, cfg.critic_hidden, cfg.batch_size)
    peaks = cpu_peaks()
    sim = batched_floor(cfg.envs, rate(bare_batched_stepper(cfg.envs), min_time_s), peaks)
    return {
        "envs": cfg.envs,
        "update_mflop": flops / 1e6,
        "update_floor_s": flops / peaks["fp32_gemm_flop_per_s"],
        "control_step_floor_s": cfg.envs / sim["floor_control_steps_per_s"],
        "cpu_peaks": peaks,
    }


def floor_s(floor: dict, frames: int, updates: int) -> float:
    """The floor of a run's first `frames` frames and `updates` updates [s] (floor: `training_floor`'s)."""
    return updates * floor["update_floor_s"] + frames / floor["envs"] * floor["control_step_floor_s"]


def _over_floor(row: dict, floor: dict) -> dict:
    """Each milestone's floor seconds and the run's speed as a fraction of it (floor s / measured s; None
    where the milestone was not reached or its row has no update count)."""
    out = {}
    for m in MILESTONES:
        frames, updates, seconds = row.get(f"{m}_frames"), row.get(f"{m}_updates"), row.get(f"{m}_s")
        known = frames is not None and updates is not None and seconds
        out[f"{m}_floor_s"] = floor_s(floor, frames, updates) if known else None
        out[f"{m}_over_floor"] = out[f"{m}_floor_s"] / seconds if known else None
    return out


BUSY_LOOP = "while True: pass"
"""The CPU-bound process `--busy` runs beside each run: one Python busy loop, one core's worth of work."""


@contextlib.contextmanager
def busy_process(busy: bool = True):
    """With busy, one CPU-bound process (BUSY_LOOP) runs while the block does, and is killed after; yields
    it (None without busy)."""
    proc = subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) if busy else None
    try:
        yield proc
    finally:
        if proc is not None:
            proc.kill()
            proc.wait()


def bench_solve(
    preset: str,
    seeds: Sequence[int],
    out_dir: str | Path,
    frames: int | None = None,
    busy: bool = False,
    eval_workers: int | None = None,
    compile_loss: bool | None = None,
    progress: bool = True,
) -> dict:
    """Train `preset` once per seed, one run after another, and time each run to its milestones.

    Args:
        preset: a `heli train` preset.
        seeds: training seeds (quote seeds that did not choose the preset).
        out_dir: a folder for the runs (one sub-folder per seed, which must not exist yet).
        frames: the most frames per run (default: the preset's).
        busy: run one CPU-bound process beside each run (busy_process).
        eval_workers: heli train's --eval-workers (None: its default).
        compile_loss: heli train's --compile (True) or --no-compile (False); None: the preset's.
        progress: a progress bar over the seeds.

    Returns:
        {"preset", "seeds", "good_settle_s", "lqr_max_settle_s", "floor" (training_floor), "runs": [per seed:
        seed, whole-process seconds, frames, updates, seconds, floor seconds and ratio to the floor at each
        milestone, exit status], "summary": {key: median, q25, q75, max, reached}}.

    Raises:
        ValueError: a run folder that exists already.
    """
    out_dir = Path(out_dir)
    runs = [out_dir / f"{preset}_seed{seed}" for seed in seeds]
    taken = [str(r) for r in runs if r.exists()]
    if taken:
        raise ValueError(f"run folder {taken[0]} exists already; give another --out")
    floor = training_floor(preset)  # before the runs (and any busy process): the CPU's own rates
    lqr_settle = evaluate("lqr", "hover", progress=False)[0]["summary"]["max_settle_time_s"]
    good_settle_s = GOOD_SETTLE_RATIO * lqr_settle
    rows = []
    bar = tqdm(seeds, desc=f"solve {preset}", unit="seed", disable=not progress)
    for seed, run in zip(bar, runs, strict=True):
        cmd = [
            sys.executable,
            "-m",
            "heli.cli",
            "train",
            "--preset",
            preset,
            "--seed",
            str(seed),
            "--out",
            str(run),
            "--stop-on-success",
            "--stop-settle",
            f"{good_settle_s:.6g}",
            "--no-progress",
        ]
        if frames is not None:
            cmd += ["--frames", str(frames)]
        if eval_workers is not None:
            cmd += ["--eval-workers", str(eval_workers)]
        if compile_loss is not None:
            cmd += ["--compile" if compile_loss else "--no-compile"]
        run.parent.mkdir(parents=True, exist_ok=True)
        with busy_process(busy):
            launch = time.time()
            done = subprocess.run(cmd, capture_output=True, text=True)
            whole_s = time.time() - launch
        evals = run / "evals.jsonl"
        row = {"seed": seed, "exit_status": done.returncode, "whole_process_s": whole_s}
        row.update(_milestones(evals, launch, good_settle_s) if evals.is_file() else {})
        row.update(_over_floor(row, floor))
        if done.returncode != 0:
            row["error"] = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        rows.append(row)
    keys = [f"{m}_{k}" for m in MILESTONES for k in ("frames", "s", "over_floor")] + ["whole_process_s"]
    return {
        "preset": preset,
        "seeds": list(seeds),
        "busy": busy,
        "eval_workers": eval_workers,
        "compile": compile_loss,
        "lqr_max_settle_s": lqr_settle,
        "good_settle_s": good_settle_s,
        "floor": floor,
        "runs": rows,
        "summary": {k: _stats([r.get(k) for r in rows]) for k in keys},
    }


def format_solve(doc: dict) -> str:
    """One row per seed and the median, IQR and max of each figure."""
    lines = [
        f"heli train --preset {doc['preset']}: time to solve hover (good hover: 27/27 with max settle <= "
        f"{doc['good_settle_s']:.2f} s = {GOOD_SETTLE_RATIO:g} x LQR's {doc['lqr_max_settle_s']:.2f} s)"
        + (", one busy process beside each run" if doc.get("busy") else ""),
        f"{'seed':>6} {'27/27 frames':>12} {'27/27 s':>8} {'good frames':>11} {'good s':>7} {'process s':>9}",
    ]
    for r in doc["runs"]:
        lines.append(
            f"{r['seed']:>6} {cell(r.get('first_27_frames'), ',d'):>12} {cell(r.get('first_27_s'), '.1f'):>8} "
            f"{cell(r.get('good_frames'), ',d'):>11} {cell(r.get('good_s'), '.1f'):>7} "
            f"{r['whole_process_s']:>9.1f}"
            + (f"  exit {r['exit_status']}: {r['error']}" if r.get("error") else "")
        )
    for m, label in (("first_27", "to the first 27/27"), ("good", "to a good hover")):
        st, ratio = doc["summary"][f"{m}_s"], doc["summary"][f"{m}_over_floor"]
        lines.append(
            f"{label}: median {cell(st['median'], '.1f')} s (IQR {cell(st['q25'], '.1f')}-{cell(st['q75'], '.1f')}), "
            f"max {cell(st['max'], '.1f')} s, reached by {st['reached']}/{len(doc['runs'])} seeds ('-': a seed "
            f"that did not get there within its frames); at {cell(ratio['median'], '.3f')} of its floor (median, "
            f"IQR {cell(ratio['q25'], '.3f')}-{cell(ratio['q75'], '.3f')})"
        )
    f = doc["floor"]
    lines.append(
        f"floor: {1e3 * f['update_floor_s']:.3f} ms an update ({f['update_mflop']:.1f} MFLOP at "
        f"{f['cpu_peaks']['fp32_gemm_flop_per_s'] / 1e9:.0f} GFLOP/s), {1e3 * f['control_step_floor_s']:.3f} ms a "
        f"control step of {f['envs']} helicopters (benchmarks.floor)"
    )
    return "\n".join(lines)
