"""What every benchmark shares (benchmarks/__init__.py lists them): the rate of a repeated call, the spread
of interleaved rounds, and the figures as a table.

The timing loop is written out rather than taken from pyperf: pyperf is not among this project's dependencies,
and it times one function per run in worker processes it spawns and calibrates itself, where these benchmarks
interleave rounds of several configurations (the batched and the single env, torch and onnxruntime) in one
process, so that a load that comes and goes hits every configuration alike, and flag a busy machine from the
rounds' spread (spread_report)."""

from __future__ import annotations

import time
from collections.abc import Callable


def rate(fn: Callable[[], int], min_time_s: float) -> float:
    """Calls per second of fn (which returns how many units it did), over at least min_time_s."""
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < min_time_s:
        done += fn()
    return done / elapsed


BUSY_SPREAD = 1.5
"""A figure whose rounds range (max / min) wider than this was measured on a busy machine."""


def spread_report(samples: dict[str, list[float]]) -> dict:
    """Per figure the (min, max) of its rounds and max / min, and a warning where that exceeds BUSY_SPREAD."""
    doc: dict = {}
    busy = []
    for key, values in samples.items():
        lo, hi = min(values), max(values)
        ratio = hi / lo if lo > 0 else float("inf")
        doc[f"{key}_range"] = [lo, hi]
        doc[f"{key}_spread"] = ratio
        if ratio > BUSY_SPREAD:
            busy.append(f"{key} rounds range {lo:,.0f}-{hi:,.0f} ({ratio:.1f}x)")
    if busy:
        doc["warning"] = (
            "the machine was too busy to trust these figures: "
            + "; ".join(busy)
            + " (rerun with nothing else running)"
        )
    return doc


def figure_text(value) -> str:
    """A measured figure as a table shows it: rounded to what a noisy machine resolves (three significant
    digits, thousands separated), a {N: figure} mapping as "N: figure" pairs, a (low, high) range as
    "low-high". The JSON keeps the exact values."""
    if isinstance(value, bool) or not isinstance(value, (int, float, dict, list, tuple)):
        return str(value)
    if isinstance(value, dict):
        return ", ".join(f"{k}: {figure_text(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return "-".join(figure_text(v) for v in value)
    if isinstance(value, int) or abs(value) >= 1000:
        return f"{value:,.0f}"
    return f"{value:.3g}"


def format_figures(doc: dict) -> str:
    """A benchmark's figures as an aligned two-column table (the per-round samples and warning left out)."""
    keys = [k for k in doc if k not in ("samples", "warning")]
    width = max(map(len, keys), default=0)
    return "\n".join(f"{key:<{width}}  {figure_text(doc[key])}" for key in keys)
