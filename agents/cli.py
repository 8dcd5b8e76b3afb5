"""The `heli` command line: one entry point for every job of the project."""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line, exit status 2."""


def _cmd_bench(args: argparse.Namespace) -> int:
    from agents.bench import bench_sim
    from agents.io import write_json

    if args.what != "sim":
        raise UserError(f"heli bench {args.what}: not available yet (only 'sim')")
    doc = bench_sim(repeats=args.repeats, min_time_s=args.min_time)
    for key, value in doc.items():
        if key != "samples":
            print(f"{key:>38}: {value:,.2f}" if isinstance(value, float) else f"{key:>38}: {value}")
    if args.json:
        write_json(args.json, doc)
        print(f"wrote {args.json}")
    return 0


def _cmd_demo(_args: argparse.Namespace) -> int:
    from agents.demo import main

    return main()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="heli",
        description="heli-mj: a MuJoCo small-scale helicopter, its dm_control domain and controllers.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = sub.add_parser(
        "bench",
        help="measure simulator speed",
        description="sim: control steps per second of the RK45 reference (the thesis's way), physics steps "
        "per second of the MuJoCo host with aero and of a bare MuJoCo loop, and their ratios; medians of "
        "interleaved repeats on one core.",
    )
    bench.add_argument("what", choices=["sim"], help="what to benchmark")
    bench.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    bench.add_argument("--repeats", type=int, default=5, help="interleaved rounds (default 5)")
    bench.add_argument("--min-time", type=float, default=0.5, help="seconds per measurement (default 0.5)")
    bench.set_defaults(func=_cmd_bench)

    demo = sub.add_parser("demo", help="the README's main job", description="Run the README's main job.")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except UserError as e:
        print(f"heli {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"heli {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
