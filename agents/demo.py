"""`heli demo`: the README's main job: the best controller available, scored from the 27 starts."""

from __future__ import annotations

from pathlib import Path

from agents.evaluate import evaluate, format_table
from agents.policies import SHIPPED_DIR
from heli_mj.files import write_json

SHIPPED_POLICY = SHIPPED_DIR / "hover_sac.pt"
"""The trained policy that ships with the project (see policies/README.md)."""


def best_controller() -> str:
    """The shipped SAC policy if there is one, else LQR."""
    return f"sac:{SHIPPED_POLICY}" if SHIPPED_POLICY.is_file() else "lqr"


THESIS_START_NED = (0.0, 0.0, 1.0)
"""The start of the thesis's figures 4.6 and 4.7 (1 m below the set-point)."""


def main(out_dir: str = "runs/demo", progress: bool = False) -> int:
    """Evaluate, then leave a Rerun recording, a video and the thesis's figures of the flights.

    progress: progress bars (tqdm, stderr) over the evaluations, the recordings and the video.
    """
    from viz.figures import plot_controls, plot_states
    from viz.render import RenderError, render_flight
    from viz.rerun_log import open_command, record_flights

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
    title = f"{controller} on hover from {list(THESIS_START_NED)}"
    written.append(plot_states(thesis_flight.time_s, thesis_flight.state, out / "states_0_0_1.png", title))
    written.append(
        plot_controls(thesis_flight.time_s, thesis_flight.controls, out / "controls_0_0_1.png", title)
    )
    try:
        written.append(render_flight(thesis_flight, out / "hover_0_0_1.mp4", progress=progress)["path"])
    except RenderError as e:
        print(f"no video: {e}")
    print("wrote:\n  " + "\n  ".join(str(p) for p in written))
    print(f"open a recording with: {open_command(out / 'hover_27_starts.rrd')}")
    return 0
