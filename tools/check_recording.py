"""`python -m tools.check_recording FILE.rrd`: open a recording of `heli record` in the Rerun web viewer in
headless Chromium, screenshot it and check that its 3-D view displays (tools/browser_check.py), after
checking that the overview's 3-D eye frames every flight (viz.rerun_layout.flights_in_view: 27 of 27).

The fast check of the file alone is the Rerun CLI's own: `rerun rrd verify FILE.rrd`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.checks import check_float
from heli.args import Parser, UserError, argparse_type, output_file, seconds_up_to
from heli.cli import run_command
from heli_mj.rules import MAX_DURATION_S

PROG = "python -m tools.check_recording"


def recording_time_s(text: str) -> float:
    """A time in a recording [s]: 0 to MAX_DURATION_S (the longest episode heli flies)."""
    return check_float(text, "a time in the recording [s]", 0.0, MAX_DURATION_S, low_open=False)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Serve the Rerun web viewer on 127.0.0.1 (rerun --serve-web), open FILE.rrd in headless "
        "Chromium (Debian's chromium; Playwright drives it; WebGL under the software rasteriser), wait until the "
        "viewer holds all the data, and screenshot it. Passes (exit 0) when the 3-D view is not blank and differs "
        "from the viewer's empty state (the same blueprint without data), and every flight's marker is inside the "
        "overview's 3-D view (its eye set from the layout's bounding box). Prints the load time. The fast check "
        "of the file alone is `rerun rrd verify FILE.rrd`.",
    )
    parser.add_argument("rrd", metavar="FILE.rrd", help="a recording written by heli record")
    parser.add_argument("--out", metavar="FILE.png", type=output_file(".png"),
                        help="screenshot to write (default FILE.png beside the recording)")  # fmt: skip
    parser.add_argument("--time", type=argparse_type(recording_time_s), default=None, metavar="S",
                        help="move the time cursor to S seconds of sim_time before the screenshot (default: "
                        "where the viewer opens it, t = 0)")  # fmt: skip
    parser.add_argument("--timeout", type=seconds_up_to(MAX_DURATION_S), default=600.0, metavar="S",
                        help="seconds to wait for the viewer on each page (default 600)")  # fmt: skip
    parser.add_argument("--framing-only", action="store_true",
                        help="check only that every flight's marker is inside the 3-D view (no browser)")  # fmt: skip
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Open a recording in the Rerun web viewer in headless Chromium, screenshot it, check its 3-D view."""
    from agents.checks import check_output_file
    from tools.browser_check import BrowserCheckError, check_problem, check_recording

    rrd = Path(args.rrd)
    if not rrd.is_file():
        raise UserError(f"no recording {args.rrd!r}")
    out = Path(args.out) if args.out else rrd.with_suffix(".png")
    try:  # before the browser starts: a read-only folder beside the recording is one line
        check_output_file(out, "--out" if args.out else "the screenshot")
    except ValueError as e:
        raise UserError(str(e)) from None
    try:
        problem = None if args.framing_only else check_problem()
        if problem is not None:  # before reading the recording: what is missing here, in one line
            raise BrowserCheckError(problem)
        framed = check_framing(rrd)
        if not framed or args.framing_only:
            return 0 if framed else 1
        result = check_recording(rrd, out, timeout_s=args.timeout, at_time_s=args.time)
    except BrowserCheckError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    verdict = "ok" if result.ok else "FAILED: the 3-D view is blank or shows the empty state"
    print(
        f"{rrd}: {result.summary()}; screenshot {result.screenshot} (empty state {result.empty_screenshot}): {verdict}"
    )
    return 0 if result.ok else 1


def check_framing(rrd: Path) -> bool:
    """Print how many of the recording's flights' markers are inside the overview's 3-D view; True when all."""
    from tools.browser_check import rrd_flight_count
    from viz.rerun_layout import flights_in_view

    n = rrd_flight_count(rrd)
    seen = n if n == 1 else flights_in_view(n)
    print(f"{rrd}: {seen} of {n} flights' markers inside the 3-D view" + ("" if seen == n else ": FAILED"))
    return seen == n


if __name__ == "__main__":
    sys.exit(run_command(build_parser))
