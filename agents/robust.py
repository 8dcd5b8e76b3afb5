"""`heli robust`: the robustness benchmark. N airframes x the 27 starts on `hover`, with servo actuators,
typical sensors, airframe variation and gusty weather all on, flown as one batched environment.

The defaults (count, seed, spread) define the published benchmark (docs/evaluation.md). Each factor can be
flown alone (`factors`), so a user sees which one a controller does not survive.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from agents.controllers import open_controller
from agents.evaluate import cell, fly_many, per_seed
from agents.metrics import episode_metrics, many_summary, margin_text
from heli_mj.airframe import DEFAULT_SPREAD, describe, draw_airframe, validated_spread
from heli_mj.starts import START_POINTS_NED
from heli_mj.tasks import ALL_FACTORS, BENCHMARK_FACTORS, base_airframe

DEFAULT_COUNT = 20
"""Airframes in the published benchmark (x 27 starts = 540 episodes)."""
DEFAULT_SEED = 0
SEED_STRIDE = 100_000
"""Env (a, s), airframe a and start s, of base seed b is seeded b * SEED_STRIDE + 27 a + s."""


def robust(
    controller: str,
    count: int = DEFAULT_COUNT,
    seed: int | Sequence[int] = DEFAULT_SEED,
    spread: float = DEFAULT_SPREAD,
    factors: str = ALL_FACTORS,
    progress: bool = True,
    airframe=None,
    any_airframe: bool = False,
) -> dict:
    """Fly `count` airframes drawn with `spread` from RandomState(seed), each from the 27 starts of `hover`.

    Args:
        controller: "trim", "lqr", "sac:PATH" or "onnx:PATH".
        count: airframes (>= 1).
        seed: seed of the airframe draws; env (a, s) of airframe a and start s is seeded
            seed * SEED_STRIDE + 27 a + s (wind, sensor noise). A sequence of seeds flies each seed's
            benchmark, all as one batched environment, and returns the many-seed document (`seeds`, each
            episode with its `seed`, `per_seed`).
        spread: airframe spread in [0, 0.9] (each scaled parameter within +-spread of nominal).
        factors: "all" or one of BENCHMARK_FACTORS (only that factor on; the others nominal).
        airframe: the base airframe the airframes are drawn around (the task option `airframe`: a name, a
            file, an Airframe; None: the default). any_airframe: let a policy fly another airframe than its own.

    Returns:
        The JSON document: controller, seed, count, spread, factors, episodes (heli eval's, plus the
        airframe flown), summary (`agents.metrics.many_summary`: heli eval's plus crashes, the Wilson
        interval, medians, p90s and the worst episode).
    """
    if factors != ALL_FACTORS and factors not in BENCHMARK_FACTORS:
        raise ValueError(
            f"unknown factor {factors!r}; choose {ALL_FACTORS} or one of {', '.join(BENCHMARK_FACTORS)}"
        )
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be a whole number >= 1, got {count!r}")
    spread = validated_spread(spread)
    n_starts = len(START_POINTS_NED)
    many = not isinstance(seed, (int, np.integer))
    seeds = _checked_seeds(list(seed) if many else [seed], count)
    on = list(BENCHMARK_FACTORS) if factors == ALL_FACTORS else [factors]
    options: dict = {}
    for factor in on:  # the airframes are drawn below, one per group of 27 starts, with `spread`
        options.update({k: v for k, v in BENCHMARK_FACTORS[factor].items() if k != "airframe_spread"})
    opened = open_controller(controller, any_airframe)  # a policy file read once; in the mode it learnt
    options.update(opened.task_options)
    base = base_airframe(airframe)
    options["airframe"] = base
    nominal = base.params
    airframes = []  # per seed, `count` airframes (None: nominal)
    for b in seeds:
        random = np.random.RandomState(b)
        airframes += [
            draw_airframe(random, spread, nominal) if "airframes" in on else None for _ in range(count)
        ]
    flights = fly_many(
        opened, "hover", [b * SEED_STRIDE + n_starts * a + s for b in seeds for a in range(count) for s in range(n_starts)],
        np.tile(START_POINTS_NED, (len(seeds) * count, 1)),
        airframes=[p for p in airframes for _ in range(n_starts)] if "airframes" in on else None,
        task_kwargs=options, progress=progress, label="robust",
    )  # fmt: skip
    episodes = []
    for i, flight in enumerate(flights):
        metrics = episode_metrics(flight)
        airframe = airframes[i // n_starts]
        metrics["airframe"] = describe(airframe) if airframe is not None else None
        if many:
            metrics["seed"] = seeds[i // (count * n_starts)]
        episodes.append(metrics)
    doc = {
        "controller": controller,
        **({"seeds": seeds} if many else {"seed": seed}),
        "count": count,
        "spread": spread,
        "factors": factors,
        "task_options": {k: getattr(v, "label", None) or str(v) for k, v in options.items()},
        "airframe": base.record(),
        "episodes": episodes,
        "summary": many_summary(episodes),
    }
    if many:
        doc["per_seed"] = per_seed(episodes, seeds)
    return doc


def _checked_seeds(seeds: list, count: int) -> list[int]:
    """Benchmark seeds whose env seeds (seed * SEED_STRIDE + 27 a + s) fit numpy's RandomState."""
    max_seed = (2**32 - 1 - count * len(START_POINTS_NED)) // SEED_STRIDE
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s <= max_seed:
            raise ValueError(f"seed must be an integer in 0..{max_seed} (for {count} airframes), got {s!r}")
    if not seeds:
        raise ValueError("give at least one seed")
    return [int(s) for s in seeds]


def format_robust(doc: dict) -> str:
    """One table row per airframe and a summary line (a many-seed run: one row per seed)."""
    if "seeds" in doc:
        from agents.evaluate import format_seeds

        return format_seeds(
            {**doc, "task": f"the benchmark ({doc['count']} airframes, factors {doc['factors']})"}
        )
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
    settle, p90 = cell(s["median_settle_time_s"], ".2f"), cell(s["p90_final_position_error_m"], ".3f")
    lines.append(
        f"success {s['success']}/{s['total']} ({100 * s['success_rate']:.1f} %), crashes {s['crashes']}, "
        f"median settle {settle} s, p90 final error {p90} m; {margin_text(s)}"
    )
    return "\n".join(lines)
