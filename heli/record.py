"""`heli record`: flights to a Rerun recording (viz.rerun_log)."""

from __future__ import annotations

import argparse
import os
import sys

from heli.args import flight_args, flights_of, output_file, show_progress


def add_parser(add) -> None:
    """Declare `heli record` with add(name, **kwargs), the parent parser's subparser factory."""
    rec = add(
        "record",
        help="log flights to a Rerun recording",
        description="Fly a controller and log the flight(s) to a .rrd file with the Rerun SDK: the helicopter "
        "in 3-D (fuselage, spinning rotors, tail), its path, the set-point, the wind; all 16 states, the "
        "controls, each reward term and the rotor quantities over simulation time. Open with `rerun FILE.rrd`.",
    )
    flight_args(rec, "NED start offset in m (default: all 27 starts, one entity each)")
    rec.add_argument(
        "--out", required=True, metavar="FILE.rrd", type=output_file(".rrd"), help="recording to write"
    )
    rec.add_argument("--spawn", action="store_true",
                     help="also open the recording in the Rerun viewer (needs a display; without one, a note)")  # fmt: skip
    rec.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault(
        "RUST_LOG", "off"
    )  # the Rerun SDK's own log lines; its errors reach us as exceptions
    from viz.rerun_log import record_flights
    from viz.rerun_viewer import open_command, open_viewer, viewer_problem

    flights = flights_of(args)
    path = record_flights(
        flights, args.out, progress=show_progress(args)
    )  # a failed write: main's OSError line
    print(f"recorded {len(flights)} flight(s) to {path}; open it with: {open_command(path)}")
    if args.spawn:
        problem = viewer_problem()
        if problem is None:
            open_viewer(path)
            print("opened it in the Rerun viewer")
        else:
            print(f"heli record: --spawn: {problem}; the recording is written, not shown", file=sys.stderr)
    return 0
