"""`heli robust`: the robustness benchmark (agents.robust)."""

from __future__ import annotations

import argparse

from heli.args import (
    UserError,
    airframe_flags,
    announce,
    controller_flag,
    int_at_least,
    output_file,
    report,
    seed_flags,
    show_progress,
)


def add_parser(add) -> None:
    """Declare `heli robust` with add(name, **kwargs), the parent parser's subparser factory."""
    from heli_mj.tasks import ALL_FACTORS, BENCHMARK_FACTORS

    rob = add(
        "robust",
        help="the robustness benchmark: N airframes x 27 starts with servos, sensors and gusty wind",
        description="Fly COUNT airframes, each drawn within +-SPREAD of nominal (mass, inertia, lift slopes, rotor "
        "speed, flapping time constant, hub stiffness, drag areas, blade pitch offsets), from the 27 starts of "
        "hover, with servo actuators (lag, rate limit, one step of delay), typical sensors (GNSS/IMU noise, one "
        "step of delay) and gusty weather (steady 0-5 m/s plus light Dryden turbulence), all as one batched "
        "environment. The defaults are the published benchmark (docs/evaluation.md). --factors flies one factor "
        "alone.",
    )
    controller_flag(rob)
    rob.add_argument("--count", default=20,
                     type=int_at_least(1, f"an integer in 1..{MAX_BENCHMARK_AIRFRAMES}", MAX_BENCHMARK_AIRFRAMES),
                     help=f"airframes, at most {MAX_BENCHMARK_AIRFRAMES} (default 20)")  # fmt: skip
    seed_flags(rob, "seed of the airframes, wind and noise")
    rob.add_argument(
        "--spread", type=float, default=0.2, help="airframe spread, fraction of nominal (default 0.2)"
    )
    rob.add_argument(
        "--factors",
        default=ALL_FACTORS,
        choices=[ALL_FACTORS, *BENCHMARK_FACTORS],
        help="which models are on (default all)",
    )
    airframe_flags(rob)
    rob.add_argument("--json", metavar="FILE", type=output_file(), help="write the results as JSON")
    rob.set_defaults(func=run)


MAX_BENCHMARK_AIRFRAMES = 1000
"""heli robust --count's bound: 27,000 episodes a seed (the default 20 flies 540; docs/results.md times it)."""


def run(args: argparse.Namespace) -> int:
    from agents.robust import format_robust, robust

    seeds = args.seeds or [args.seed]
    announce(f"heli robust {args.controller}, {args.count} airframes", seeds, 27 * args.count * len(seeds))
    try:
        doc = robust(args.controller, count=args.count, seed=args.seeds or args.seed, spread=args.spread,
                     factors=args.factors, progress=show_progress(args), airframe=args.airframe,
                     any_airframe=args.any_airframe)  # fmt: skip
    except ValueError as e:
        raise UserError(str(e).splitlines()[0]) from None
    return report(format_robust(doc), doc, args.json)
