"""`heli eval`: score a controller from the 27 starts (agents.evaluate)."""

from __future__ import annotations

import argparse

from heli.args import (
    UserError,
    airframe_flags,
    airframe_options,
    announce,
    argparse_type,
    controller_flag,
    duration_s,
    opened_controller,
    output_file,
    output_folder,
    report,
    seed_flags,
    show_progress,
    task_argument,
    task_flag,
)


def add_parser(add) -> None:
    """Declare `heli eval` with add(name, **kwargs), the parent parser's subparser factory."""
    from agents.sac.parse import parse_json_object
    from heli_mj.rules import ACTION_MODES

    ev = add(
        "eval",
        help="score a controller from the 27 starts",
        description="Fly one episode from each of the thesis's 27 start points and score it: success (no crash, "
        "and over the last 2 s position error <= 0.1 m and |psi| <= 5 deg), settle time, final error, max yaw "
        "error, overshoot, control effort, chatter and return. Prints a table; --json writes the document.",
    )
    controller_flag(ev)
    task_flag(ev)
    seed_flags(ev, "base seed for wind, upsets, the track's phase and start jitter")
    ev.add_argument(
        "--duration", type=duration_s, metavar="S", help="episode length in seconds (default: the task's)"
    )
    ev.add_argument(
        "--action-mode",
        choices=ACTION_MODES,
        help="the action mode to fly (default: the one a sac:/onnx: policy file names, else the task's)",
    )
    ev.add_argument(
        "--task-options", type=argparse_type(parse_json_object), metavar="JSON",
        help='more task arguments as a JSON object, e.g. \'{"start_jitter": 0.1}\' or \'{"wind": "gusty"}\' '
        "(docs/environment.md describes every task option)",
    )  # fmt: skip
    airframe_flags(ev)
    ev.add_argument("--json", metavar="FILE", type=output_file(), help="write the results as JSON")
    ev.add_argument(
        "--sequential",
        action="store_true",
        help="fly the starts one by one through dm_control instead of all at once in the batched "
        "environment (same flights and figures, several times slower: docs/results.md has the measured ratio)",
    )
    ev.add_argument("--log", metavar="DIR", type=output_folder,
                    help="also write one flight log per episode into DIR (CSV; docs/identification.md)")  # fmt: skip
    ev.add_argument("--excite", action="store_true",
                    help="add 3-2-1-1 multisteps on each control axis in turn to the controller's commands "
                    "(agents.excitation): the logs then carry what `heli identify` needs")  # fmt: skip
    ev.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from agents.evaluate import evaluate, format_table

    task_argument(args.task)
    task_kwargs = {**airframe_options(args), **(args.task_options or {})}
    if "start" in task_kwargs:
        raise UserError("--task-options: 'start' is not an option here (heli eval flies the 27 starts)")
    if args.action_mode:
        task_kwargs["action_mode"] = args.action_mode
    seeds = args.seeds or [args.seed]
    announce(f"heli eval {args.controller} on {args.task}", seeds, 27 * len(seeds))
    try:
        controller = opened_controller(args)  # a policy file read once; it flies in the mode it learnt
        task_kwargs = {**controller.task_options, **task_kwargs}
        if args.excite:
            from agents.excitation import excited

            controller = excited(controller)
        doc, flights = evaluate(
            controller, args.task, seed=args.seeds or args.seed, duration_s=args.duration,
            task_kwargs=task_kwargs or None, batched=not args.sequential, progress=show_progress(args),
            keep_flights=bool(args.log),
        )  # fmt: skip
    except ValueError as e:  # a task option
        raise UserError(str(e).splitlines()[0]) from None
    if args.log:
        from agents.flight_logs import write_episode_logs

        paths = write_episode_logs(args.log, doc, flights, task_kwargs, doc["controller"])
        print(f"wrote {len(paths)} flight logs into {args.log}")
    return report(format_table(doc), doc, args.json)
