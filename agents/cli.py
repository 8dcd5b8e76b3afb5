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


def _cmd_demo(args: argparse.Namespace) -> int:
    from agents.demo import main

    return main(out_dir=args.out)


def _cmd_eval(args: argparse.Namespace) -> int:
    import heli_mj
    from agents.evaluate import evaluate, format_table
    from agents.io import write_json
    from agents.policy import CheckpointError

    if args.task not in heli_mj.TASKS:
        raise UserError(f"unknown task {args.task!r}; choose one of {', '.join(heli_mj.TASKS)}")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration must be positive, got {args.duration}")
    task_kwargs = {"action_mode": args.action_mode} if args.action_mode else None
    try:
        doc, _ = evaluate(
            args.controller, args.task, seed=args.seed, duration_s=args.duration, task_kwargs=task_kwargs
        )
    except CheckpointError as e:
        raise UserError(str(e)) from None
    except ValueError as e:
        if "controller" in str(e) or "action_mode" in str(e):
            raise UserError(str(e)) from None
        raise
    print(format_table(doc))
    if args.json:
        write_json(args.json, doc)
        print(f"wrote {args.json}")
    return 0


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

    ev = sub.add_parser(
        "eval",
        help="score a controller from the 27 starts",
        description="Fly one episode from each of the thesis's 27 start points and score it: success (no crash, "
        "and over the last 2 s position error <= 0.1 m and |psi| <= 5 deg), settle time, final error, max yaw "
        "error, overshoot, control effort, chatter and return. Prints a table; --json writes the document.",
    )
    ev.add_argument(
        "--controller", default="lqr", help="trim, lqr, or sac:PATH to a policy file (default lqr)"
    )
    ev.add_argument("--task", default="hover", help="hover, hover_wind, recover or track (default hover)")
    ev.add_argument("--seed", type=int, default=0, help="base seed for wind and upsets (default 0)")
    ev.add_argument(
        "--duration", type=float, metavar="S", help="episode length in seconds (default: the task's)"
    )
    ev.add_argument("--action-mode", choices=["direct", "gains"], help="override the task's action mode")
    ev.add_argument("--json", metavar="FILE", help="write the results as JSON")
    ev.set_defaults(func=_cmd_eval)

    demo = sub.add_parser(
        "demo",
        help="the README's main job",
        description="Evaluate the best controller available (the shipped SAC policy if present, else LQR) on "
        "hover and hover_wind from the 27 starts; print the tables and write JSON under --out.",
    )
    demo.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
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
