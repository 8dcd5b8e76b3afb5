"""`heli demo`: the README's main job: the best controller available, scored from the 27 starts."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.policies import SHIPPED_DIR

from heli.args import output_folder, show_progress

SHIPPED_POLICY = SHIPPED_DIR / "heli_sac.pt"
"""The one flight controller that ships with the project: one SAC policy for every task (policies/README.md)."""


def best_controller() -> str:
    """The shipped SAC policy if there is one, else LQR."""
    return f"sac:{SHIPPED_POLICY}" if SHIPPED_POLICY.is_file() else "lqr"


THESIS_START_NED = (0.0, 0.0, 1.0)
"""The start of the thesis's figures 4.6 and 4.7 (1 m below the set-point)."""


def demo(out_dir: str = "runs/demo", progress: bool = False) -> int:
    """Evaluate, then leave a Rerun recording, a video and the thesis's figures of the flights.

    progress: progress bars (tqdm, stderr) over the evaluations, the recordings and the video.
    """
    from agents.evaluate import evaluate, format_table
    from agents.names import display_name
    from heli_mj.files import write_json
    from viz.figures import figure_path, plot_controls, plot_states
    from viz.render import RenderError, render_flight
    from viz.rerun_log import record_flights
    from viz.rerun_viewer import open_command

    controller = best_controller()
    out = Path(out_dir)
    written = []
    for task in ("hover", "hover_wind"):
        doc, flights = evaluate(controller, task, keep_flights=True, progress=progress)
        print(format_table(doc))
        print()
        write_json(out / f"eval_{task}.json", doc)
        written += [
            out / f"eval_{task}.json",
            record_flights(flights, out / f"{task}_27_starts.rrd", progress=progress),
        ]
    thesis_flight = evaluate(
        controller, "hover", keep_flights=True, starts=[THESIS_START_NED], progress=False
    )[1][0]
    name = display_name(controller)
    title = f"{name} on hover from {list(THESIS_START_NED)}"
    for kind, plot, values in (("states", plot_states, thesis_flight.state),
                               ("controls", plot_controls, thesis_flight.controls)):  # fmt: skip
        written.append(
            plot(thesis_flight.time_s, values, figure_path(out, kind, name, "hover", THESIS_START_NED), title)
        )
    try:
        written.append(
            render_flight(thesis_flight, out / "hover_0_0_1.mp4", camera="fixed", progress=progress)["path"]
        )
    except RenderError as e:
        print(f"no video: {e}")
    print("wrote:\n  " + "\n  ".join(str(p) for p in written))
    print(f"open a recording with: {open_command(out / 'hover_27_starts.rrd')}")
    return 0


def add_parser(add) -> None:
    """Declare `heli demo` with add(name, **kwargs), the parent parser's subparser factory."""
    p = add(
        "demo",
        help="the README's main job",
        description="Evaluate the best controller available (the shipped SAC policy if present, else LQR) on "
        "hover and hover_wind from the 27 starts; print the tables and write JSON under --out.",
    )
    p.add_argument("--out", default="runs/demo", metavar="DIR", type=output_folder,
                      help="output folder (default runs/demo)")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return demo(out_dir=args.out, progress=show_progress(args))
