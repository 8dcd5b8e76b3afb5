"""What each shipped policy is claimed to fly, in one place, and the check that it still does.

A claim names a controller, a task, the seeds it is checked on and its bounds. The bounds were set from the
many-seed table of docs/results.md (seeds 0-9) with room below what the flights showed; the checks fly other
seeds (10-13), so a claim holds on seeds that did not choose it. tests/test_claims.py checks every claim in
the test process and again in a subprocess with numpy's SIMD dispatch lowered
(`NPY_DISABLE_CPU_FEATURES=X86_V3`, the float path of another CPU).

Run the checks as `python -m agents.claims` (exit status 1 and one line per claim that fails), or with
`--claims FILE.json` for other claims in the same form (a JSON list of `Claim` fields).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from agents.metrics import GOOD_SETTLE_RATIO, margin_ratio
from agents.names import spec_of

CHECK_SEEDS = (10, 11, 12, 13)
"""The base seeds the claims are checked on (the results table, which chose the bounds, flies 0-9)."""
BENCHMARK = "benchmark"
"""The task name of a claim on the robustness benchmark (`heli robust`'s defaults, per seed)."""
JITTER = {"start_jitter": 0.1}
"""The perturbed starts of `hover` on which seed-dependent hover claims are checked [m]."""


@dataclass(frozen=True)
class Claim:
    """A shipped controller's claim on one task.

    Attributes:
        name: what is claimed, as the docs say it.
        controller: a built-in ("lqr", "lqi") or a shipped policy's file name (agents.names.spec_of).
        task: the task flown, or BENCHMARK (`heli robust`'s default benchmark of each seed).
        seeds: the base seeds flown (one seed for `hover`'s fixed starts: every seed flies the same).
        task_options: more task options (e.g. JITTER).
        min_success_rate: the least success rate over the episodes.
        max_settle_vs_lqr: the largest max settle time as a multiple of LQR's on the same task and seeds
            (None: not claimed).
        max_margin_ratio: the largest `agents.metrics.margin_ratio` of a successful episode (how much of the
            0.1 m / 5 deg tolerances the closest success used; None: not claimed).
        max_chatter_vs_lqr: the largest mean chatter [rad/step] as a multiple of LQR's on the same task and
            seeds (None: not claimed).
        max_yaw_vs_lqr: the largest heading excursion over the episodes as a multiple of LQR's (None: not
            claimed).
    """

    name: str
    controller: str
    task: str
    seeds: tuple[int, ...] = CHECK_SEEDS
    task_options: dict = field(default_factory=dict)
    min_success_rate: float = 1.0
    max_settle_vs_lqr: float | None = None
    max_margin_ratio: float | None = None
    max_chatter_vs_lqr: float | None = None
    max_yaw_vs_lqr: float | None = None

    @property
    def spec(self) -> str:
        return spec_of(self.controller)


CLAIMS = (
    Claim("heli_sac.pt hovers from all 27 starts within 1.5x LQR's settle time, as smoothly as LQR within 3x",
          "heli_sac.pt", "hover", seeds=(0,), max_settle_vs_lqr=GOOD_SETTLE_RATIO, max_margin_ratio=0.8,
          max_chatter_vs_lqr=3.0),
    Claim("heli_sac.pt hovers from perturbed starts", "heli_sac.pt", "hover", task_options=JITTER,
          min_success_rate=0.97, max_settle_vs_lqr=GOOD_SETTLE_RATIO),
    Claim("heli_sac.pt holds the thesis wind", "heli_sac.pt", "hover_wind", min_success_rate=0.95),
    Claim("heli_sac.pt recovers from upsets", "heli_sac.pt", "recover", min_success_rate=0.95),
    Claim("heli_sac.pt flies the randomised figure-eight, its heading within half of LQR's swing", "heli_sac.pt",
          "track", min_success_rate=0.9, max_yaw_vs_lqr=0.5),
    Claim("heli_sac.pt flies most of the robustness benchmark", "heli_sac.pt", BENCHMARK, seeds=(10,),
          min_success_rate=0.55),
    Claim("hover_sac.pt hovers from all 27 starts within 1.5x LQR's settle time", "hover_sac.pt", "hover",
          seeds=(0,), max_settle_vs_lqr=GOOD_SETTLE_RATIO, max_margin_ratio=0.9),
    Claim("hover_sac.pt hovers from perturbed starts", "hover_sac.pt", "hover", task_options=JITTER,
          min_success_rate=0.97, max_settle_vs_lqr=GOOD_SETTLE_RATIO),
    Claim("hover_sac.pt holds the thesis wind", "hover_sac.pt", "hover_wind", min_success_rate=0.9),
    Claim("hover_sac.pt recovers from upsets", "hover_sac.pt", "recover", min_success_rate=0.95),
    Claim("hover_sac_gains.pt (the thesis's recipe) hovers from most perturbed starts", "hover_sac_gains.pt",
          "hover", task_options=JITTER, min_success_rate=0.9),
    Claim("hover_sac_robust.pt hovers from all 27 starts within 1.5x LQR's settle time", "hover_sac_robust.pt",
          "hover", seeds=(0,), max_settle_vs_lqr=GOOD_SETTLE_RATIO),
    Claim("hover_sac_robust.pt hovers from perturbed starts", "hover_sac_robust.pt", "hover",
          task_options=JITTER, min_success_rate=0.95),
    Claim("hover_sac_robust.pt flies much of the robustness benchmark", "hover_sac_robust.pt", BENCHMARK,
          seeds=(1,), min_success_rate=0.35),
    Claim("lqi hovers from all 27 starts as fast as LQR", "lqi", "hover", seeds=(0,), max_settle_vs_lqr=1.25),
    Claim("lqi holds the thesis wind", "lqi", "hover_wind", min_success_rate=0.97),
    Claim("lqi flies a fifth of the robustness benchmark, LQR almost none", "lqi", BENCHMARK, seeds=(10,),
          min_success_rate=0.15),
)  # fmt: skip
"""Every shipped policy's claims, and lqi's (docs/results.md shows the figures they were set from: lqi's
benchmark 18.7-33.9 % per seed over 0-9, the thesis wind 100 %)."""


@functools.cache
def _lqr_summary(task: str, seeds: tuple[int, ...], options_json: str) -> dict:
    """LQR's summary on a task, seeds and task options (JSON): what the bounds against LQR are multiples of,
    flown once for every claim that asks (LQR's flights depend on nothing else)."""
    from agents.evaluate import evaluate

    options = json.loads(options_json) or None
    return evaluate("lqr", task, seed=list(seeds), task_kwargs=options, progress=False)[0]["summary"]


def check(claim: Claim, progress: bool = False) -> tuple[bool, str]:
    """Fly a claim; (whether it holds, one line of what was flown against what is claimed)."""
    from agents.evaluate import evaluate
    from agents.robust import robust

    seeds = list(claim.seeds)
    options = dict(claim.task_options) or None
    if claim.task == BENCHMARK:
        doc = robust(claim.spec, seed=seeds, progress=progress)
    else:
        doc = evaluate(claim.spec, claim.task, seed=seeds, task_kwargs=options, progress=progress)[0]
    summary, episodes = doc["summary"], doc["episodes"]
    rate = summary["success_rate"]
    failures = []
    if rate < claim.min_success_rate:
        failures.append(f"success rate {rate:.3f} < {claim.min_success_rate:g}")
    measured = [f"success {summary['success']}/{summary['total']}"]
    against_lqr = {  # summary key, bound as a multiple of LQR's, what it is called, its format
        "max_settle_time_s": (claim.max_settle_vs_lqr, "max settle", "{:.2f} s"),
        "mean_chatter": (claim.max_chatter_vs_lqr, "mean chatter", "{:.4f} rad/step"),
        "max_yaw_error_deg": (claim.max_yaw_vs_lqr, "max yaw", "{:.1f} deg"),
    }
    against_lqr = {k: v for k, v in against_lqr.items() if v[0] is not None}
    if against_lqr:
        if claim.task == BENCHMARK:
            raise ValueError(f"{claim.name}: a benchmark claim has no bound against LQR")
        lqr = _lqr_summary(claim.task, claim.seeds, json.dumps(claim.task_options, sort_keys=True))
        for key, (ratio, what, form) in against_lqr.items():
            value, bound = summary[key], ratio * lqr[key]
            shown = "-" if value is None else form.format(value)
            measured.append(f"{what} {shown} (bound {form.format(bound)})")
            if value is None or value > bound:
                failures.append(f"{what} {shown} > {form.format(bound)}")
    if claim.max_margin_ratio is not None:
        worst = max((margin_ratio(e) for e in episodes if e["success"]), default=math.inf)
        measured.append(f"worst margin ratio {worst:.2f} (bound {claim.max_margin_ratio:g})")
        if worst > claim.max_margin_ratio:
            failures.append(f"worst margin ratio {worst:.2f} > {claim.max_margin_ratio:g}")
    verdict = "holds" if not failures else "FAILS: " + "; ".join(failures)
    return not failures, f"{claim.name} ({claim.task}, seeds {seeds}): {', '.join(measured)}: {verdict}"


def _load_claims(path: str) -> tuple[Claim, ...]:
    """Claims from a JSON list of Claim fields."""
    rows = json.loads(Path(path).read_text())
    names = {f.name for f in dataclasses.fields(Claim)}
    claims = []
    for row in rows:
        unknown = sorted(set(row) - names)
        if unknown:
            raise ValueError(f"{path}: unknown claim field(s) {unknown}")
        claims.append(Claim(**{**row, "seeds": tuple(row.get("seeds", CHECK_SEEDS))}))
    return tuple(claims)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.claims", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--claims", metavar="FILE.json", help="check these claims instead of the shipped ones"
    )
    args = parser.parse_args(argv)
    try:
        claims = _load_claims(args.claims) if args.claims else CLAIMS
    except (OSError, ValueError, TypeError) as e:
        print(f"python -m agents.claims: error: {e}", file=sys.stderr)
        return 2
    held = True
    for claim in claims:
        ok, line = check(claim)
        held &= ok
        print(line, flush=True)
    return 0 if held else 1


if __name__ == "__main__":
    sys.exit(main())
