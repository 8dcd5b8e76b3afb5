"""What the `heli` subcommands share: argparse types that check a value in one line, the common flags
(seeds, flights, TrainConfig's flags) and the flights a flight command flies."""

from __future__ import annotations

import argparse
import importlib.metadata
import sys


def task_argument(name: str) -> str:
    """--task's value, if it is a task (heli_mj.tasks.known_task); a UserError naming it otherwise."""
    from heli_mj.tasks import known_task

    try:
        return known_task(name)
    except ValueError as e:
        raise UserError(str(e)) from None


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line, exit status 2."""


def report(text: str, doc: dict, json_path: str | None) -> int:
    """Print a command's table, and write its document to --json where one is asked for; exit status 0."""
    from heli_mj.files import write_json

    print(text)
    if json_path:
        write_json(json_path, doc)
        print(f"wrote {json_path}")
    return 0


def show_progress(args: argparse.Namespace) -> bool:
    """Progress bars (tqdm, on stderr) unless --no-progress, or stderr is not a terminal (tqdm's convention)."""
    return not args.no_progress and sys.stderr.isatty()


def version() -> str:
    """The installed heli-mj version (package metadata)."""
    try:
        return importlib.metadata.version("heli-mj")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


class Parser(argparse.ArgumentParser):
    """argparse with its errors in one line (the usage is one --help away), exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def seed_value(text: str) -> int:
    from agents.checks import MAX_SEED, check_seed

    try:
        return check_seed(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in 0..{MAX_SEED}, got {text!r}") from None


def seed_list(text: str) -> list[int]:
    from agents.checks import parse_seeds

    try:
        return parse_seeds(text, "")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).strip()) from None


def seed_count(text: str) -> list[int]:
    from agents.checks import count_seeds

    try:
        return count_seeds(text, "")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).strip()) from None


SEEDS_METAVAR = "A-B|A,B,C"


def seeds_flags(p: argparse.ArgumentParser, seeds_help: str, default: list[int] | None = None):
    """--seeds A-B|A,B,C (a range or a list; a bare N is seed N) and --num-seeds N (seeds 0..N-1), both into
    args.seeds, in a mutually exclusive group (returned, for a --seed beside them)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--seeds", type=seed_list, metavar=SEEDS_METAVAR, default=default, help=seeds_help)
    group.add_argument(
        "--num-seeds", dest="seeds", type=seed_count, metavar="N", help="a count of seeds: seeds 0..N-1"
    )
    return group


def seed_flags(p: argparse.ArgumentParser, seed_help: str) -> None:
    """--seed N (one evaluation, the default 0), or --seeds A-B|A,B,C / --num-seeds N (many, flown as one
    batch)."""
    group = seeds_flags(
        p,
        "fly many base seeds together in batched environments (a range A-B or a list A,B,C; a bare N is the "
        "one seed N) and report the success rate with its 95 %% Wilson interval, medians and p90s of settle time "
        "and final error, the worst margin and the worst episode; the JSON keeps every episode with its seed",
    )
    group.add_argument("--seed", type=seed_value, default=0, help=f"{seed_help} (default 0)")


def announce(what: str, seeds: list[int], episodes: int) -> None:
    """One line on stdout, before a long job, of what it is about to fly (which seeds, how many episodes)."""
    from agents.checks import seeds_text

    label = "seed" if len(seeds) == 1 else f"{len(seeds)} seeds"
    print(f"{what}: {label} {seeds_text(seeds)}, {episodes} episodes", flush=True)


def duration_s(text: str) -> float:
    from agents.checks import check_duration
    from heli_mj.rules import MAX_DURATION_S

    try:
        return check_duration(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a finite number of seconds in (0, {MAX_DURATION_S:g}], got {text!r}"
        ) from None


def int_at_least(minimum: int, what: str, maximum: int | None = None):
    """An argparse type: an integer >= minimum (and <= maximum), else one line naming the value."""

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return convert


def seconds_up_to(maximum: float):
    """An argparse type: a finite number of seconds in (0, maximum]."""

    def convert(text: str) -> float:
        from agents.checks import check_float

        try:
            return check_float(text, "value", 0.0, maximum)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seconds in (0, {maximum:g}], got {text!r}") from None

    return convert


positive_int = int_at_least(1, "a positive integer")


nonnegative_int = int_at_least(0, "an integer >= 0")


def positive_float(text: str) -> float:
    from agents.checks import check_float

    try:
        return check_float(text, "value", 0.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}") from None


def non_negative_float(text: str) -> float:
    from agents.checks import check_float

    try:
        return check_float(text, "value", 0.0, low_open=False)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}") from None


def output_file(suffix: str | None = None):
    """An argparse type for an output file: the right suffix, not a folder, in a folder that can be written."""

    def convert(text: str) -> str:
        from agents.checks import check_output_file

        if suffix and not text.endswith(suffix):
            raise argparse.ArgumentTypeError(f"must be a {suffix} file, got {text!r}")
        try:
            check_output_file(text, "")
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e).strip()) from None
        return text

    return convert


def output_folder(text: str) -> str:
    from agents.checks import check_output_dir

    try:
        check_output_dir(text, "")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).strip()) from None
    return text


def start_ned(text: str):
    """An argparse type: a NED start offset x,y,z [m], each component finite and inside the task's crash box
    (|x| < heli_mj.rules.CRASH_POSITION_M)."""
    import numpy as np

    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres like 0,0,1, got {text!r}") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected three finite numbers x,y,z, got {text!r}")
    from heli_mj.rules import CRASH_POSITION_M

    if np.any(np.abs(values) >= CRASH_POSITION_M):  # a start there is a crash at t = 0
        raise argparse.ArgumentTypeError(
            f"expected x,y,z each within +-{CRASH_POSITION_M:g} m of the set-point (beyond is the task's crash "
            f"box), got {text!r}"
        )
    return values


def airframe_value(text: str) -> str:
    """An argparse type: a shipped airframe's name or an airframe file, checked (the file's mistake in one
    line naming its field); the text itself is kept (the task option `airframe`)."""
    from aero.airframe_file import AirframeError, read_airframe

    try:
        read_airframe(text)
    except AirframeError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def airframe_flags(p: argparse.ArgumentParser, policies: bool = True) -> None:
    """--airframe NAME|FILE (the base airframe: body, trim, aero and the LQR's design) and, where a policy
    file may fly, --any-airframe (fly one on an airframe it was not trained for)."""
    from aero.airframe_file import DEFAULT_AIRFRAME, shipped_airframes

    p.add_argument(
        "--airframe", type=airframe_value, metavar="NAME|FILE",
        help=f"the helicopter: a shipped airframe ({', '.join(shipped_airframes())}) or an airframe file "
        f"(docs/airframes.md; default {DEFAULT_AIRFRAME})",
    )  # fmt: skip
    if policies:
        p.add_argument(
            "--any-airframe", action="store_true",
            help="let a policy file fly an airframe other than the one it was trained for",
        )  # fmt: skip


def airframe_options(args: argparse.Namespace) -> dict:
    """The task options of --airframe: {"airframe": ...} where it is given, else none."""
    return {"airframe": args.airframe} if getattr(args, "airframe", None) else {}


def opened_controller(args: argparse.Namespace):
    """--controller opened once (a policy file read), refusing another airframe unless --any-airframe."""
    from agents.controllers import open_controller

    return open_controller(args.controller, any_airframe=getattr(args, "any_airframe", False))


def flights_of(args: argparse.Namespace) -> list:
    """Fly the controller on the task from --start (or all 27 starts); one-line errors for bad input."""
    from agents.evaluate import evaluate

    task_argument(args.task)
    starts = None if args.start is None else [args.start]
    announce(f"{args.controller} on {args.task}", [args.seed], 27 if starts is None else 1)
    try:
        opened = opened_controller(args)
        task_kwargs = {**opened.task_options, **airframe_options(args)}
        _, flights = evaluate(opened, args.task, seed=args.seed, duration_s=args.duration, keep_flights=True,
                              starts=starts, progress=show_progress(args), task_kwargs=task_kwargs)  # fmt: skip
    except ValueError as e:
        raise UserError(str(e)) from None
    return flights


def controller_flag(p: argparse.ArgumentParser) -> None:
    """--controller, its choices in the help from agents.names (the one list)."""
    from agents.names import controller_choices

    p.add_argument("--controller", default="lqr", help=f"{controller_choices()} (default lqr)")


def task_flag(p: argparse.ArgumentParser, what: str = "the task to fly") -> None:
    """--task, its choices in the help from heli_mj.TASKS (the one list; a bad name is refused in one line
    where the command runs)."""
    from heli_mj import TASKS

    p.add_argument("--task", default="hover", help=f"{what}: {', '.join(TASKS)} (default hover)")


def flight_args(p: argparse.ArgumentParser, start_help: str) -> None:
    controller_flag(p)
    task_flag(p)
    p.add_argument("--start", type=start_ned, metavar="X,Y,Z", help=start_help)
    p.add_argument("--seed", type=seed_value, default=0, help="base seed (default 0)")
    p.add_argument(
        "--duration", type=duration_s, metavar="S", help="episode length in seconds (default: the task's)"
    )
    airframe_flags(p)


def argparse_type(parse):
    """An argparse type from one of agents.sac.config's value parsers (its ValueError as argparse's one line);
    int and float stay themselves, so argparse names them in its own message."""
    if parse in (int, float, str):
        return parse

    def convert(text: str):
        try:
            return parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    convert.__name__ = parse.__name__
    return convert


def add_config_flags(p: argparse.ArgumentParser, own: tuple[str, ...] = ()) -> None:
    """One flag per TrainConfig field (agents/sac/config.py declares each with its help and group), in an
    argument group per config group, but for the fields in `own` (the parser declares those itself). Every
    flag defaults to None: a flag left out takes the preset's value."""
    from agents.sac.config import GROUPS, choices, flag, setting_type, settings, value_parser

    groups = {
        name: p.add_argument_group(
            f"{name}: {about}", "unset flags take the preset's value" if i == 0 else None
        )
        for i, (name, about) in enumerate(GROUPS.items())
    }
    for f in settings():
        if f.name in own:
            continue
        kwargs = {"dest": f.name, "default": None, "help": f.metadata["help"]}
        if setting_type(f.name) is bool:
            kwargs.update(action=argparse.BooleanOptionalAction)  # --no-X turns off a preset's X
        else:
            kwargs.update(type=argparse_type(value_parser(f.name)), choices=choices(f.name))
            if "metavar" in f.metadata:
                kwargs["metavar"] = f.metadata["metavar"]
        groups[f.metadata["group"]].add_argument(flag(f.name), **kwargs)
