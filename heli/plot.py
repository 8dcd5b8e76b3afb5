"""`heli plot`: PNG figures of a flight or of a training run (viz.figures)."""

from __future__ import annotations

import argparse

from heli.args import UserError, flight_args, flights_of, output_folder, start_ned


def add_parser(add) -> None:
    """Declare `heli plot` with add(name, **kwargs), the parent parser's subparser factory."""
    plot = add(
        "plot",
        help="PNG figures of a flight or a training run",
        description="States and controls against time for one flight (the thesis's figures 4.6 and 4.7; "
        "default start 0,0,1), or with --run the return per training iteration (figure 4.5) with its rolling "
        "mean and each evaluation's 27-start success. Files are named KIND_NAME[_TASK_X_Y_Z].png "
        "(states_lqr_hover_0_0_1.png, curve_RUN.png): another controller, task or start never overwrites one.",
    )
    flight_args(plot, "NED start offset in m (default 0,0,1)")
    plot.add_argument("--run", metavar="DIR", help="plot the training curve of this heli train run instead")
    plot.add_argument(
        "--out",
        default="runs/figures",
        type=output_folder,
        metavar="DIR",
        help="output folder (default runs/figures)",
    )
    plot.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from agents.names import display_name
    from agents.sac.logs import read_evals, read_returns
    from viz.figures import figure_path, plot_controls, plot_states, plot_training_curve

    out = Path(args.out)
    if args.run:
        csv = Path(args.run) / "returns.csv"
        if not csv.is_file():
            raise UserError(f"{args.run!r} has no returns.csv: not a heli train run folder")
        try:
            rows = read_returns(csv)
        except ValueError as e:  # it names the malformed line
            raise UserError(str(e)) from None
        if not rows:
            raise UserError(f"{str(csv)!r} has no finished episodes to plot")
        name = Path(args.run).resolve().name
        png = plot_training_curve(
            rows, figure_path(out, "curve", name), evals=read_evals(Path(args.run)), title=name
        )
        print(f"wrote {png}")
        return 0
    if args.start is None:
        args.start = start_ned("0,0,1")  # the thesis's figures 4.6 and 4.7
    flight = flights_of(args)[0]
    name = display_name(args.controller)
    title = f"{name} on {args.task} from {args.start.tolist()}"
    for kind, plot, values in (
        ("states", plot_states, flight.state),
        ("controls", plot_controls, flight.controls),
    ):
        print(
            f"wrote {plot(flight.time_s, values, figure_path(out, kind, name, args.task, args.start), title)}"
        )
    return 0
