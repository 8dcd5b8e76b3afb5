"""The `heli` command line: one entry point for every job of the project.

Each subcommand is a module of this package with `add_parser(add)` and `run(args) -> int`; this module
assembles them and turns the typed errors every job may raise into one line and an exit status, once.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable

from agents.errors import CheckpointError, ControllerError, UnsafePath
from heli import airframe, demo, export, identify, plot, record, render, robust, train, tune, view
from heli import eval as evaluate_command
from heli.args import Parser, UserError, version

COMMANDS = (
    evaluate_command,
    robust,
    identify,
    export,
    train,
    record,
    view,
    render,
    plot,
    tune,
    demo,
    airframe,
)
"""The subcommand modules, in the order `heli --help` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The `heli` parser: a subcommand per job, `heli train`'s flags generated from TrainConfig."""
    parser = Parser(
        prog="heli",
        description="heli-mj: a MuJoCo small-scale helicopter, its dm_control domain and controllers.",
    )
    parser.add_argument("--version", action="version", version=f"heli-mj {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--no-progress", action="store_true",
                        help="no progress bars (they are shown on stderr when it is a terminal)")  # fmt: skip

    def add(name: str, **kwargs) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], **kwargs)

    for command in COMMANDS:
        command.add_parser(add)
    return parser


def choose_gl_backend() -> None:
    """MuJoCo's GL backend for this process, before anything imports mujoco, unless the environment chose
    one: EGL (off-screen; Mesa provides it in software) where there is no display, otherwise MuJoCo's
    default, GLFW, which also opens `heli view`'s window. The project's one place that sets MUJOCO_GL:
    importing heli_mj sets nothing (heli_mj/__init__.py)."""
    from viz.viewer import display_available

    if "MUJOCO_GL" not in os.environ and not display_available():
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def main(argv: list[str] | None = None) -> int:
    """`heli ARGS`: the exit status (0 done, 1 a failure of the machine such as a full disk, 2 the user's
    mistake, 130 interrupted); every error is one line on stderr. Run as the `heli` command (argv None), a
    Ctrl-C once the command is done ends the process at once (quiet_exit)."""
    try:
        return run_command(build_parser, argv)
    finally:
        if argv is None:
            quiet_exit()


def quiet_exit() -> None:
    """From here on a Ctrl-C ends the process at once with status 130, as an interrupt does, instead of
    interrupting the interpreter's exit (joining worker threads, atexit handlers) with an "Exception
    ignored" traceback."""
    signal.signal(signal.SIGINT, lambda signum, frame: os._exit(130))


def run_command(build: Callable[[], argparse.ArgumentParser], argv: list[str] | None = None) -> int:
    """Build the parser (after choosing MuJoCo's GL backend: building it imports heli_mj), parse argv
    (subcommands set `func` and `command`) and run it, each typed error one line: the one error translation
    of `heli`, `python -m benchmarks`, `python -m tools.report` and `python -m tools.check_recording`."""
    choose_gl_backend()
    parser = build()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # a bad argument (one line printed, status 2), or --help (0)
        return e.code
    prog = " ".join(filter(None, (parser.prog, getattr(args, "command", None))))
    try:
        return args.func(args)
    except UserError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except (CheckpointError, ControllerError, UnsafePath) as e:  # a user's file, name or link: one line
        print(f"{prog}: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as e:  # an optional dependency of this subcommand (pyproject.toml's extras)
        from heli.extras import missing_extra_message

        message = missing_extra_message(e)
        if message is None:
            raise
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk or an unwritable file (heli_mj.files' WriteError), or a failed read
        from heli_mj.files import os_failure

        print(f"{prog}: error: {os_failure(e)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
