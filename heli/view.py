"""`heli view`: a controller flying in dm_control's interactive viewer (viz.viewer)."""

from __future__ import annotations

import argparse

from heli.args import UserError, airframe_options, flight_args, opened_controller, task_argument


def add_parser(add) -> None:
    """Declare `heli view` with add(name, **kwargs), the parent parser's subparser factory."""
    vw = add(
        "view",
        help="watch a controller fly in dm_control's interactive viewer (a window)",
        description="Open dm_control's viewer (a GLFW window) on the task, flown by the controller in real "
        "time. It opens paused: space starts and pauses, backspace restarts the episode, drag turns the camera, "
        "F1 lists the keys. "
        "Needs a display; on a machine without one, heli render writes a video and heli record a Rerun "
        "recording.",
    )
    flight_args(vw, "NED start offset in m (default: the task's own start)")
    vw.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import heli_mj
    from viz.viewer import view, viewer_problem

    problem = viewer_problem()
    if problem is not None:
        raise UserError(problem)
    task_argument(args.task)
    opened = opened_controller(args)  # a policy flies in the action mode it learnt
    task_kwargs = {**opened.task_options, "random": args.seed, **airframe_options(args)}
    if args.start is not None:
        task_kwargs["start"] = args.start
    env_kwargs = None if args.duration is None else {"time_limit": args.duration}
    env = heli_mj.load(args.task, task_kwargs=task_kwargs, environment_kwargs=env_kwargs)
    policy = opened.build(env)
    view(env, policy.act, title=f"heli-mj: {args.controller} on {args.task}")
    return 0
