"""`heli airframe check FILE`: validate an airframe file and show what the model makes of it
(agents.airframe_check; docs/airframes.md)."""

from __future__ import annotations

import argparse

from heli.args import UserError


def add_parser(add) -> None:
    """Declare `heli airframe` with add(name, **kwargs), the parent parser's subparser factory."""
    air = add(
        "airframe",
        help="check an airframe file (your own helicopter)",
        description="Work with airframe files (TOML, airframes/*.toml; docs/airframes.md).",
    )
    sub = air.add_subparsers(dest="airframe_command", required=True, metavar="ACTION")
    check = sub.add_parser(
        "check",
        help="validate a file and print its hover trim, rotor numbers, modes and LQR poles",
        description="Validate an airframe file (units, signs, the inertia's triangle inequality, a hover trim "
        "within the actuator ranges) and print the hover trim, the Lock number, the flapping time constant, "
        "the open-loop modes of the hover linearisation with their meaning, and the closed-loop poles of the "
        "LQR designed for it. A mistake in the file is one line naming the field, exit status 2.",
    )
    check.add_argument("file", metavar="NAME|FILE", help="a shipped airframe's name or an airframe file")
    check.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from aero.airframe_file import AirframeError, read_airframe
    from agents.airframe_check import TrimError, check_airframe, format_check

    try:
        airframe = read_airframe(args.file)
        doc = check_airframe(airframe)
    except (AirframeError, TrimError) as e:
        raise UserError(str(e)) from None
    print(format_check(doc))
    return 0
