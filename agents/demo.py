"""`heli demo`: the README's main job."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

import aero
from heli_mj import Physics
from heli_mj.starts import START_POINTS_NED


def trim_drift(duration_s: float = 8.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Fly the hover trim controls from each of the 27 starts; return (start, final NED position) pairs."""
    x_trim, u_trim = aero.hover_trim()
    physics = Physics.from_scene()
    steps = round(duration_s / physics.model.opt.timestep)
    out = []
    for start in tqdm(START_POINTS_NED, desc="trim from 27 starts", unit="start", leave=False):
        x0 = x_trim.copy()
        x0[9:12] = start
        physics.set_state(x0)
        physics.set_controls(u_trim)
        physics.step(steps)
        out.append((start, physics.position_ned()))
    return out


def _fmt(v: np.ndarray, decimals: int) -> str:
    return " ".join(f"{x + 0.0:+.{decimals}f}" for x in v)


def main() -> int:
    print("Hover trim held open-loop from the 27 starts, 8 s in MuJoCo (NED metres):")
    print(f"{'start x y z':>14}   {'final x y z':>24}   {'drift':>8}")
    for start, final in trim_drift():
        drift = np.linalg.norm(final - start)
        print(f"{_fmt(start, 0):>14}   {_fmt(final, 3):>24}   {drift:8.5f}")
    return 0
