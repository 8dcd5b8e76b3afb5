"""`heli render`: flights to MP4 off-screen through EGL (viz.render)."""

from __future__ import annotations

import argparse

from heli.args import (
    UserError,
    flight_args,
    flights_of,
    output_file,
    positive_float,
    positive_int,
    show_progress,
)


def add_parser(add) -> None:
    """Declare `heli render` with add(name, **kwargs), the parent parser's subparser factory."""
    ren = add(
        "render",
        help="render flights to MP4 off-screen (EGL)",
        description="Fly a controller and render the flight with MuJoCo off-screen through EGL to MP4, with a "
        "time and state overlay. One --start gives one video; without it the 27 starts are tiled 9 x 3 "
        "(--width/--height are then the tile size).",
    )
    flight_args(ren, "NED start offset in m (default: all 27 starts, tiled)")
    ren.add_argument(
        "--out", required=True, metavar="FILE.mp4", type=output_file(".mp4"), help="video to write"
    )
    ren.add_argument(
        "--camera", choices=["chase", "fixed"],
        help="camera (default: fixed for one --start, which shows the motion against the scene; chase for the "
        "27 tiles, each following its helicopter)",
    )  # fmt: skip
    ren.add_argument(
        "--width", type=positive_int, help="frame width in pixels, even (default 640; tiles 320)"
    )
    ren.add_argument(
        "--height", type=positive_int, help="frame height in pixels, even (default 480; tiles 240)"
    )
    ren.add_argument(
        "--fps", type=positive_float, default=None, help="frame rate (default: one frame per 0.03 s step)"
    )
    ren.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from viz.render import RenderError, check_fps, check_size, render_flight, render_flights_tiled

    try:
        check_size(args.width or 640, args.height or 480)
        if args.fps is not None:  # before the flights are flown
            check_fps(args.fps, "--fps")
    except ValueError as e:
        raise UserError(str(e)) from None
    flights = flights_of(args)
    try:
        if len(flights) == 1:
            info = render_flight(flights[0], args.out, camera=args.camera or "fixed", width=args.width or 640,
                                 height=args.height or 480, fps=args.fps, progress=show_progress(args))  # fmt: skip
        else:
            info = render_flights_tiled(flights, args.out, tile_width=args.width or 320, tile_height=args.height or 240,
                                        camera=args.camera or "chase", fps=args.fps, progress=show_progress(args))  # fmt: skip
    except (RenderError, ValueError) as e:
        raise UserError(str(e)) from None
    print(f"wrote {info['path']}: {info['frames']} frames {info['width']}x{info['height']} at {info['fps']:.2f} fps; "
          f"rendered at {info['frames_per_s']:.1f} frames/s")  # fmt: skip
    return 0
