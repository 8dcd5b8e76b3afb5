"""`heli robust`: the robustness benchmark. N airframes x the 27 starts on `hover`, with servo actuators,
typical sensors, airframe variation and gusty weather all on, flown as one batched environment.

The defaults (count, seed, spread) define the published benchmark (README "Robustness"). Each factor can be
flown alone (`factors`), so a user sees which one a controller does not survive.
"""

from __future__ import annotations

import math

import numpy as np
from tqdm import tqdm

import aero
from agents.controllers import make_controller, trained_action_mode
from agents.metrics import episode_metrics, summarize
from heli_mj.airframe import DEFAULT_SPREAD, describe, draw_airframe, validated_spread
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import fly_batched
from heli_mj.starts import START_POINTS_NED

DEFAULT_COUNT = 20
"""Airframes in the published benchmark (x 27 starts = 540 episodes)."""
DEFAULT_SEED = 0
SEED_STRIDE = 100_000
"""Env (a, s), airframe a and start s, of base seed b is seeded b * SEED_STRIDE + 27 a + s."""
FACTORS = {
    "actuators": {"actuators": "servo"},
    "sensors": {"sensors": "typical"},
    "airframes": {},
    "weather": {"wind": "gusty"},
}
"""Each factor's task options (the airframes are drawn here, one per group of 27 starts)."""
ALL = "all"


def robust(
    controller: str,
    count: int = DEFAULT_COUNT,
    seed: int = DEFAULT_SEED,
    spread: float = DEFAULT_SPREAD,
    factors: str = ALL,
    progress: bool = True,
) -> dict:
    """Fly `count` airframes drawn with `spread` from RandomState(seed), each from the 27 starts of `hover`.

    Args:
        controller: "trim", "lqr", "sac:PATH" or "onnx:PATH".
        count: airframes (>= 1).
        seed: seed of the airframe draws; env (a, s) of airframe a and start s is seeded
            seed * SEED_STRIDE + 27 a + s (wind, sensor noise).
        spread: airframe spread in [0, 0.9] (each scaled parameter within +-spread of nominal).
        factors: "all" or one of FACTORS (only that factor on; the others nominal).

    Returns:
        The JSON document: controller, seed, count, spread, factors, episodes (heli eval's, plus the
        airframe flown), summary (heli eval's plus crashes, median_settle_time_s,
        p90_final_position_error_m).
    """
    if factors != ALL and factors not in FACTORS:
        raise ValueError(f"unknown factor {factors!r}; choose {ALL} or one of {', '.join(FACTORS)}")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be a whole number >= 1, got {count!r}")
    spread = validated_spread(spread)
    n_starts = len(START_POINTS_NED)
    max_seed = (2**32 - 1 - count * n_starts) // SEED_STRIDE
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= max_seed:
        raise ValueError(f"seed must be an integer in 0..{max_seed} (for {count} airframes), got {seed!r}")
    on = list(FACTORS) if factors == ALL else [factors]
    options: dict = {}
    for factor in on:
        options.update(FACTORS[factor])
    mode = trained_action_mode(controller)
    if mode is not None:  # a policy flies in the mode it learnt
        options["action_mode"] = mode
    random = np.random.RandomState(seed)
    nominal = aero.HeliParams()
    airframes = [draw_airframe(random, spread, nominal) if "airframes" in on else None for _ in range(count)]
    benv = BatchedEnvironment(
        "hover",
        seeds=[seed * SEED_STRIDE + n_starts * a + s for a in range(count) for s in range(n_starts)],
        start=np.tile(START_POINTS_NED, (count, 1)),
        airframes=[p for p in airframes for _ in range(n_starts)] if "airframes" in on else None,
        **options,
    )
    policy = make_controller(controller, benv)
    steps = math.ceil(benv.step_limit)
    with tqdm(total=steps, desc=f"robust {controller} ({count} x {n_starts})", unit="step", disable=not progress,
              leave=False) as bar:  # fmt: skip

        def act(observation: dict) -> np.ndarray:
            bar.update()
            return policy.act(observation)

        flights = fly_batched(benv, act)
    episodes = []
    for i, flight in enumerate(flights):
        metrics = episode_metrics(flight)
        airframe = airframes[i // n_starts]
        metrics["airframe"] = describe(airframe) if airframe is not None else None
        episodes.append(metrics)
    return {
        "controller": controller,
        "seed": seed,
        "count": count,
        "spread": spread,
        "factors": factors,
        "task_options": {k: str(v) for k, v in options.items()},
        "episodes": episodes,
        "summary": robust_summary(episodes),
    }


def robust_summary(episodes: list[dict]) -> dict:
    """`heli eval`'s summary plus crashes, the median settle time [s] and the 90th percentile of the
    final position error [m]."""
    summary = summarize(episodes)
    settle = [e["settle_time_s"] for e in episodes if e["settle_time_s"] is not None]
    final = [e["final_position_error_m"] for e in episodes if e["final_position_error_m"] is not None]
    summary["crashes"] = sum(1 for e in episodes if e["crashed"])
    summary["median_settle_time_s"] = float(np.median(settle)) if settle else None
    summary["p90_final_position_error_m"] = float(np.percentile(final, 90)) if final else None
    return summary


def format_robust(doc: dict) -> str:
    """One table row per airframe and a summary line."""
    lines = [
        f"{doc['controller']}: {doc['count']} airframes (spread {doc['spread']:g}, seed {doc['seed']}) x 27 starts "
        f"on hover, factors: {doc['factors']}",
        f"{'airframe':>8} {'mass kg':>8} {'success':>8} {'crashes':>7} {'p90 final m':>11}",
    ]
    n = 27
    for a in range(doc["count"]):
        group = doc["episodes"][a * n : (a + 1) * n]
        frame = group[0]["airframe"]
        mass = f"{frame['mass_kg']:.2f}" if frame else "nominal"
        final = [e["final_position_error_m"] for e in group if e["final_position_error_m"] is not None]
        p90 = f"{np.percentile(final, 90):.3f}" if final else "-"
        lines.append(
            f"{a:>8} {mass:>8} {sum(e['success'] for e in group):>5}/27 {sum(e['crashed'] for e in group):>7} {p90:>11}"
        )
    s = doc["summary"]
    settle = "-" if s["median_settle_time_s"] is None else f"{s['median_settle_time_s']:.2f}"
    p90 = "-" if s["p90_final_position_error_m"] is None else f"{s['p90_final_position_error_m']:.3f}"
    lines.append(
        f"success {s['success']}/{s['total']} ({100 * s['success_rate']:.1f} %), crashes {s['crashes']}, "
        f"median settle {settle} s, p90 final error {p90} m"
    )
    return "\n".join(lines)
