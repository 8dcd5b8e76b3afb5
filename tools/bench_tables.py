"""The speed tables of docs/results.md, rendered from the benchmarks' JSONs in `results/bench/`.

Each JSON is what its command wrote (`python -m benchmarks solve|train|sim --json ...`); the command, the
machine and the date stand beside the table in docs/results.md.
"""

from __future__ import annotations

import json
from pathlib import Path

SOLVE = "bench/solve_minute.json"
"""`python -m benchmarks solve --preset minute --seeds 100-109`, nothing else running."""
SOLVE_BUSY = "bench/solve_minute_busy.json"
"""The same with `--busy` (one CPU-bound process beside each run)."""
UPDATE = "bench/train_minute.json"
"""`python -m benchmarks train --preset minute --compile --repeats 5`."""
SIM = "bench/sim.json"
"""`python -m benchmarks sim`."""
SIM_N = "512"
"""The batch size the simulator table reads (the benchmark's largest)."""


def _json(results: Path, name: str) -> dict:
    return json.loads((results / name).read_text())


def _iqr(stat: dict, fmt: str) -> str:
    return f"{stat['median']:{fmt}} ({stat['q25']:{fmt}}-{stat['q75']:{fmt}})"


def solve(results: Path) -> str:
    """Each held-out seed's frames, updates and seconds to its first 27/27 and to a good hover, alone and
    busy, and the median (IQR) of each."""
    alone, busy = _json(results, SOLVE), _json(results, SOLVE_BUSY)
    lines = [
        "| seed | frames to the first 27/27 | updates | s to it, alone | busy | alone over floor "
        "| frames to a good hover | s to it, alone | busy | its max settle s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a, b in zip(alone["runs"], busy["runs"], strict=True):
        lines.append(
            f"| {a['seed']} | {a['first_27_frames']:,} | {a['first_27_updates']:,} | {a['first_27_s']:.1f} "
            f"| {b['first_27_s']:.1f} | {a['first_27_over_floor']:.3f} | {a['good_frames']:,} | {a['good_s']:.1f} "
            f"| {b['good_s']:.1f} | {a['good_max_settle_s']:.2f} |"
        )
    s, t = alone["summary"], busy["summary"]
    lines.append(
        f"| **median (IQR)** | {s['first_27_frames']['median']:,.0f} | | {_iqr(s['first_27_s'], '.1f')} "
        f"| {_iqr(t['first_27_s'], '.1f')} | {_iqr(s['first_27_over_floor'], '.3f')} "
        f"| {s['good_frames']['median']:,.0f} | {_iqr(s['good_s'], '.1f')} | {_iqr(t['good_s'], '.1f')} | |"
    )
    return "\n".join(lines)


def update(results: Path) -> str:
    """The SAC update at the preset's size: TorchRL's and the plain-PyTorch reference's rates, their ratio
    and TorchRL's share of the float32 floor."""
    u = _json(results, UPDATE)
    lo, hi = u["torchrl_updates_per_s_range"]
    plo, phi = u["plain_torch_updates_per_s_range"]
    return "\n".join([
        "| preset | TorchRL updates/s (range) | plain PyTorch updates/s (range) | ratio | TorchRL over the floor |",
        "|---|---|---|---|---|",
        f"| `{u['preset']}`{', compiled' if u['compiled'] else ''} | {u['torchrl_updates_per_s']:.0f} "
        f"({lo:.0f}-{hi:.0f}) | {u['plain_torch_updates_per_s']:.0f} ({plo:.0f}-{phi:.0f}) | **{u['ratio']:.2f}** "
        f"| {u['torchrl_over_floor']:.3f} (floor {u['floor_updates_per_s']:,.0f} updates/s at "
        f"{u['fp32_gemm_flop_per_s'] / 1e9:.0f} GFLOP/s) |",
    ])  # fmt: skip


def sim(results: Path) -> str:
    """The batched simulator at its largest N: the cost split per helicopter step, the aero's share (as
    the loop difference and timed inside the flown steps) and the batched env's speed-up."""
    s = _json(results, SIM)
    split = s["cost_split_us_per_helicopter_step"]
    rest, rest_c = s["aero_over_rest_of_flown_step_range"], s["compiled_aero_over_rest_of_flown_step_range"]
    rows = [
        ("MuJoCo alone, the floor loop from rest, us", f"{split['mujoco']:.2f}", "the same"),
        ("the aero (loop difference), us", f"{split['aero']:.2f}", f"{split['compiled_aero']:.2f}"),
        ("aero over MuJoCo (loop difference)", f"{s['aero_over_mujoco_per_helicopter_step']:.2f}",
         f"**{s['compiled_aero_over_mujoco_per_helicopter_step']:.2f}**"),
        ("aero over the rest of the same flown steps (range)",
         f"{s['aero_over_rest_of_flown_step']:.2f} ({rest[0]:.2f}-{rest[1]:.2f})",
         f"**{s['compiled_aero_over_rest_of_flown_step']:.2f}** ({rest_c[0]:.2f}-{rest_c[1]:.2f})"),
        ("batched env over the single env", f"{s['batched_env_over_single_env'][SIM_N]:.1f}x",
         f"{s['batched_env_compiled_aero_over_single_env'][SIM_N]:.1f}x"),
        ("batched simulator over its floor", f"{s['batched_sim_over_floor']:.2f}",
         f"{s['batched_sim_compiled_aero_over_floor']:.2f}"),
    ]  # fmt: skip
    lines = [
        f"| per helicopter control step, N = {split['n']} | numpy aero | compiled aero |",
        "|---|---|---|",
    ]
    lines += [f"| {name} | {a} | {b} |" for name, a, b in rows]
    return "\n".join(lines)


TABLES = {"solve": solve, "update": update, "sim": sim}
"""Marker name -> the function rendering its table from the results folder."""
