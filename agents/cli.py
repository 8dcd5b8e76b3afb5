"""The `heli` command line: one entry point for every job of the project."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import importlib.util
import os
import sys

from agents.errors import CheckpointError, ControllerError, cause_of


class UserError(Exception):
    """A mistake in the command line or its inputs: reported in one line, exit status 2."""


def _progress(args: argparse.Namespace) -> bool:
    """Progress bars (tqdm, on stderr) unless --no-progress, or stderr is not a terminal (tqdm's convention)."""
    return not args.no_progress and sys.stderr.isatty()


def _version() -> str:
    """The installed heli-mj version (package metadata)."""
    try:
        return importlib.metadata.version("heli-mj")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


class _Parser(argparse.ArgumentParser):
    """argparse with its errors in one line (the usage is one --help away), exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _seed(text: str) -> int:
    from agents.checks import MAX_SEED, check_seed

    try:
        return check_seed(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in 0..{MAX_SEED}, got {text!r}") from None


def _seeds(text: str) -> list[int]:
    from agents.checks import parse_seeds

    try:
        return parse_seeds(text, "")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).strip()) from None


def _seed_flags(p: argparse.ArgumentParser, seed_help: str) -> None:
    """--seed N (one evaluation, the default 0) or --seeds A-B|N|A,B,C (many, flown as one batch)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--seed", type=_seed, default=0, help=f"{seed_help} (default 0)")
    group.add_argument(
        "--seeds", type=_seeds, metavar="A-B|N|A,B",
        help="fly many base seeds together in batched environments (a range A-B, a count N for 0..N-1, or a list) "
        "and report the success rate with its 95 %% Wilson interval, medians and p90s of settle time and "
        "final error, the worst margin and the worst episode; the JSON keeps every episode with its seed",
    )  # fmt: skip


def _duration(text: str) -> float:
    from agents.checks import MAX_DURATION_S, check_duration

    try:
        return check_duration(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a finite number of seconds in (0, {MAX_DURATION_S:g}], got {text!r}"
        ) from None


def _int_at_least(minimum: int, what: str, maximum: int | None = None):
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


def _seconds_up_to(maximum: float):
    """An argparse type: a finite number of seconds in (0, maximum]."""

    def convert(text: str) -> float:
        from agents.checks import check_float

        try:
            return check_float(text, "value", 0.0, maximum)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seconds in (0, {maximum:g}], got {text!r}") from None

    return convert


MAX_BENCHMARK_AIRFRAMES = 1000
"""heli robust --count's bound: 27,000 episodes a seed (the default 20 flies 540 in about a minute)."""


_positive_int = _int_at_least(1, "a positive integer")
_nonnegative_int = _int_at_least(0, "an integer >= 0")


def _positive_float(text: str) -> float:
    from agents.checks import check_float

    try:
        return check_float(text, "value", 0.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}") from None


def _non_negative_float(text: str) -> float:
    from agents.checks import check_float

    try:
        return check_float(text, "value", 0.0, low_open=False)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}") from None


def _out_file(suffix: str | None = None):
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


def _existing_dir(text: str):
    from pathlib import Path

    try:
        found = Path(text).is_dir()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        found = False
    if not found:
        raise argparse.ArgumentTypeError(f"no folder {text!r}")
    return Path(text)


def _study_name(text: str) -> str:
    """A study name, which also names a folder under runs/tune/: no path separators, no '..'."""
    import re

    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", text) or ".." in text:
        raise argparse.ArgumentTypeError(
            f"expected letters, digits, _ . - (it names a folder under runs/tune/), got {text!r}"
        )
    return text


def _out_dir(text: str) -> str:
    from agents.checks import check_output_dir

    try:
        check_output_dir(text, "")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).strip()) from None
    return text


def _cmd_bench(args: argparse.Namespace) -> int:
    from heli_mj.files import write_json

    if args.what == "solve":
        from agents.bench_solve import bench_solve, format_solve

        try:
            doc = bench_solve(args.preset, args.seeds, args.out, frames=args.frames, progress=_progress(args))
        except ValueError as e:
            raise UserError(str(e)) from None
        print(format_solve(doc))
        if args.json:
            write_json(args.json, doc)
            print(f"wrote {args.json}")
        return 0
    if args.what == "sim":
        from agents.bench_sim import bench_batched, bench_eval, bench_sim

        doc = bench_sim(repeats=args.repeats, min_time_s=args.min_time, progress=_progress(args))
        doc.update(
            bench_batched(repeats=min(args.repeats, 3), min_time_s=args.min_time, progress=_progress(args))
        )
        doc.update(bench_eval(repeats=min(args.repeats, 3), progress=_progress(args)))
    else:
        from agents.bench_train import bench_collection, bench_train

        doc = bench_train(
            repeats=args.repeats, min_time_s=max(args.min_time, 1.0), compile_update=args.compile,
            threads=args.threads, progress=_progress(args), preset=args.preset,
        )  # fmt: skip
        doc.update(bench_collection(repeats=min(args.repeats, 3), progress=_progress(args)))
    from agents.bench import format_figures

    print(format_figures(doc))
    if "warning" in doc:
        print(f"WARNING: {doc['warning']}", file=sys.stderr)
    if args.json:
        write_json(args.json, doc)
        print(f"wrote {args.json}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from agents import report

    if args.compare:
        print(report.format_comparison(report.compare(args.compare), args.compare))
        return 0
    if args.check:
        stale = report.stale()
        for name in stale:
            print(f"{name}: its tables differ from results/ (run heli report)")
        return 1 if stale else 0
    changed = report.write()
    print("\n".join(f"wrote {name}" for name in changed) or "every table is up to date")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from agents.demo import main

    return main(out_dir=args.out, progress=_progress(args))


def _cmd_eval(args: argparse.Namespace) -> int:
    import heli_mj
    from agents.evaluate import evaluate, format_table
    from heli_mj.files import write_json

    if args.task not in heli_mj.TASKS:
        raise UserError(f"unknown task {args.task!r}; choose one of {', '.join(heli_mj.TASKS)}")
    task_kwargs = dict(args.task_options or {})
    if "start" in task_kwargs:
        raise UserError("--task-options: 'start' is not an option here (heli eval flies the 27 starts)")
    if args.action_mode:
        task_kwargs["action_mode"] = args.action_mode
    try:
        doc, _ = evaluate(
            args.controller, args.task, seed=args.seeds or args.seed, duration_s=args.duration,
            task_kwargs=task_kwargs or None, batched=not args.sequential, progress=_progress(args),
        )  # fmt: skip
    except ValueError as e:  # a task option
        raise UserError(str(e).splitlines()[0]) from None
    print(format_table(doc))
    if args.json:
        write_json(args.json, doc)
        print(f"wrote {args.json}")
    return 0


def _cmd_robust(args: argparse.Namespace) -> int:
    from agents.robust import format_robust, robust
    from heli_mj.files import write_json

    try:
        doc = robust(args.controller, count=args.count, seed=args.seeds or args.seed, spread=args.spread,
                     factors=args.factors, progress=_progress(args))  # fmt: skip
    except ValueError as e:
        raise UserError(str(e).splitlines()[0]) from None
    print(format_robust(doc))
    if args.json:
        write_json(args.json, doc)
        print(f"wrote {args.json}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from agents.controllers import sac_policy_file
    from agents.export import bench_inference, export_onnx

    if not args.controller.startswith("sac:"):
        raise UserError(
            f"--controller must be sac:PATH (a policy file of heli train), got {args.controller!r}"
        )
    if not args.out.endswith(".onnx"):
        raise UserError(f"--out must be an .onnx file, got {args.out!r}")
    policy = sac_policy_file(args.controller)
    try:
        info = export_onnx(policy, args.out)  # an OSError (a full disk) is main's: one line, exit 1
    except RuntimeError as e:
        raise UserError(str(e).splitlines()[0]) from None
    print(
        f"wrote {info['path']}: {info['parameters']:,} parameters, {info['bytes']:,} bytes; onnxruntime "
        f"matches torch to {info['max_abs_error']:.1e} on {info['observations']:,} random observations"
    )
    print(f"fly it with: heli eval --controller onnx:{info['path']}")
    if args.bench:
        doc = bench_inference(policy, args.out)
        print(f"median time per step, batch 1, one core ({doc['rounds']} interleaved rounds; a shared "
              "machine is noisy):")  # fmt: skip
        for key, value in doc.items():
            if key not in ("samples", "rounds"):
                print(f"{key:>34}: {value:,.2f}")
    return 0


RESUME_MAY_CHANGE = ("frames", "threads")
"""The settings `heli train --resume` takes: the new total of frames, and torch's threads (how fast, not what
it computes); every other flag would be a different run, and is refused."""


def _resumed_run(args: argparse.Namespace):
    """(config, checkpoint state, run folder) of --resume DIR, --frames and --threads applied."""
    from pathlib import Path

    from agents.config import flag, settings
    from agents.train import load_run

    given = [
        flag(f.name)
        for f in settings()
        if f.name not in RESUME_MAY_CHANGE and getattr(args, f.name) is not None
    ]
    given += ["--out"] if args.out is not None else []  # the run continues in its own folder
    if given:
        raise UserError(
            f"--resume continues the run as it was set up: {', '.join(given)} cannot change (only --frames and "
            "--threads may); start a new run with --out, or --init-from it"
        )
    run = Path(args.resume)
    cfg, state = load_run(run)  # a CheckpointError is main's one line
    done = state["counters"]["frames"]
    if args.threads is not None:
        cfg = dataclasses.replace(cfg, threads=args.threads)
    if args.frames is None:
        if cfg.frames <= done:
            raise UserError(f"the run in {run} is complete ({done} frames); ask for more with --frames")
        return cfg, state, run
    if args.frames <= done:
        raise UserError(f"--frames {args.frames}: the run in {run} already has {done} frames; ask for more")
    try:
        return dataclasses.replace(cfg, frames=args.frames), state, run
    except ValueError as e:
        raise UserError(str(e)) from None


def _new_run(args: argparse.Namespace):
    """(config, None, run folder) of a new run: the preset with the flags given, its task checked."""
    from pathlib import Path

    from agents.checks import check_output_dir
    from agents.config import TrainConfig, check_memory, check_task, preset_config, settings

    overrides = {f.name: getattr(args, f.name) for f in settings() if f.name != "preset"}
    try:
        cfg = preset_config(args.preset or TrainConfig.preset, **overrides)
        check_task(cfg)
        check_memory(cfg)
        out = Path(args.out or f"runs/sac_{cfg.task}_{cfg.preset}_seed{cfg.seed}")
        check_output_dir(out)
    except ValueError as e:
        raise UserError(str(e)) from None
    return cfg, None, out  # a folder that already holds a run is refused by train(), under its lock


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.config import whole_collections
    from agents.io import write_failure
    from agents.train import train

    cfg, state, out = _resumed_run(args) if args.resume else _new_run(args)
    if cfg.logger == "tensorboard" and importlib.util.find_spec("tensorboard") is None:
        raise UserError(
            "--logger tensorboard needs the tensorboard package: .venv/bin/pip install tensorboard"
        )
    collected = whole_collections(cfg.frames, cfg.frames_per_batch)
    if collected != cfg.frames:  # said before it starts: the collector takes whole batches
        print(f"heli train: --frames {cfg.frames:,} rounds up to {collected:,}, whole collections of "
              f"{cfg.frames_per_batch:,} frames (--frames-per-batch)", file=sys.stderr)  # fmt: skip
    from agents.io import FolderInUse

    def interrupted() -> int:
        saved = (
            f"the last checkpoint is in {out} (continue with --resume {out})"
            if (out / "checkpoint.pt").is_file()
            else "before its first checkpoint: nothing to resume"
        )
        print(f"heli train: interrupted; {saved}", file=sys.stderr)
        return 130

    try:
        summary = train(cfg, out, resume=state, progress=_progress(args))
    except FolderInUse as e:
        raise UserError(f"{e}; wait for it to finish, or pick another --out") from None
    except KeyboardInterrupt:
        return interrupted()
    except RuntimeError as e:  # a second Ctrl-C inside TorchRL's update, which wraps it in its own error
        if cause_of(e, KeyboardInterrupt) is None:
            raise
        return interrupted()
    except ValueError as e:
        raise UserError(str(e)) from None
    except OSError as e:  # a full disk, a folder that became unwritable: every file is written atomically
        kept = f"the last checkpoint in {out} is intact: resume with --resume {out}" if (
            out / "checkpoint.pt").is_file() else "no checkpoint was written"  # fmt: skip
        print(f"heli train: error: {write_failure(e, out)}; {kept}", file=sys.stderr)
        return 1
    from agents.evaluate import cell

    best = summary["best"]["summary"] or {}
    first = summary["first_27_of_27"]
    print(
        f"trained {summary['frames']:,} frames, {summary['updates']:,} updates in {summary['wall_s']:.0f} s; "
        f"best eval {cell(best.get('success'), 'd')}/{cell(best.get('total'), 'd')} "
        f"(max settle {cell(best.get('max_settle_time_s'), '.2f')} s); "
        + (f"first 27/27 at {first['frames']:,} frames, {first['wall_s']:.0f} s" if first else "never 27/27")
    )
    print(f"run folder: {out} (policy: {out / 'policy_best.pt'})")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from agents.checks import check_output_dir
    from agents.config import check_memory, check_task, preset_config, settings
    from agents.errors import StorageError
    from agents.tune import make_storage, shown_url, tune

    fixed = {
        f.name: getattr(args, f.name)
        for f in settings()
        if f.name not in TUNE_OWN_FLAGS and getattr(args, f.name) is not None
    }
    try:
        base = preset_config(args.preset, task=args.task, frames=args.frames, eval_every=args.eval_every)
        if base.eval_every <= 0:
            raise ValueError(f"--eval-every must be positive, got {base.eval_every}")
        check_task(dataclasses.replace(base, **fixed))  # every trial's fixed part, checked once up front
        check_memory(dataclasses.replace(base, **fixed))
        out = check_output_dir(args.out or f"runs/tune/{args.study}")
        storage = make_storage(args.storage, heartbeat_s=args.heartbeat)
    except (ValueError, StorageError) as e:
        raise UserError(str(e)) from None
    try:
        study = tune(args.study, storage, args.trials, out, base, fixed, seed=args.sampler_seed,
                     progress=_progress(args))  # fmt: skip
    except KeyboardInterrupt:
        print("heli tune: interrupted; the trials that finished are in the study", file=sys.stderr)
        return 130
    except StorageError as e:  # the database went away or refused mid-study: not the user's mistake
        print(f"heli tune: error: the storage {shown_url(args.storage)} failed mid-study ({e}); the trials it "
              "recorded are kept: run the same command again once it is back", file=sys.stderr)  # fmt: skip
        return 1
    except Exception as e:  # a journal on a full disk: Optuna fails its own bookkeeping after the OSError
        written = cause_of(e, OSError)
        if written is None:
            raise
        raise written from None  # main's one line, exit 1
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    print(f"study {args.study!r} in {shown_url(args.storage)}: {len(done)} complete trials")
    for t in study.best_trials:
        print(f"  trial {t.number}: success {t.values[0]:.0f}/27, max settle {t.values[1]:.2f} s, {t.params}")
    return 0


def _start(text: str):
    import numpy as np

    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres like 0,0,1, got {text!r}") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected three finite numbers x,y,z, got {text!r}")
    return values


def _flights(args: argparse.Namespace) -> list:
    """Fly the controller on the task from --start (or all 27 starts); one-line errors for bad input."""
    import heli_mj
    from agents.evaluate import evaluate

    if args.task not in heli_mj.TASKS:
        raise UserError(f"unknown task {args.task!r}; choose one of {', '.join(heli_mj.TASKS)}")
    starts = None if args.start is None else [args.start]
    try:
        _, flights = evaluate(args.controller, args.task, seed=args.seed, duration_s=args.duration,
                              keep_flights=True, starts=starts, progress=_progress(args))  # fmt: skip
    except ValueError as e:
        raise UserError(str(e)) from None
    return flights


def _cmd_record(args: argparse.Namespace) -> int:
    os.environ.setdefault(
        "RUST_LOG", "off"
    )  # the Rerun SDK's own log lines; its errors reach us as exceptions
    from viz.rerun_log import open_command, open_viewer, record_flights, viewer_problem

    flights = _flights(args)
    path = record_flights(flights, args.out, progress=_progress(args))  # a failed write: main's OSError line
    print(f"recorded {len(flights)} flight(s) to {path}; open it with: {open_command(path)}")
    if args.spawn:
        problem = viewer_problem()
        if problem is None:
            open_viewer(path)
            print("opened it in the Rerun viewer")
        else:
            print(f"heli record: --spawn: {problem}; the recording is written, not shown", file=sys.stderr)
    return 0


def _cmd_check_recording(args: argparse.Namespace) -> int:
    """Open a recording in the Rerun web viewer in headless Chromium, screenshot it, check its 3-D view."""
    from pathlib import Path

    from agents.checks import check_output_file
    from viz.browser_check import BrowserCheckError, check_recording

    rrd = Path(args.rrd)
    if not rrd.is_file():
        raise UserError(f"no recording {args.rrd!r}")
    out = Path(args.out) if args.out else rrd.with_suffix(".png")
    try:  # before the browser starts: a read-only folder beside the recording is one line
        check_output_file(out, "--out" if args.out else "the screenshot")
    except ValueError as e:
        raise UserError(str(e)) from None
    try:
        result = check_recording(rrd, out, timeout_s=args.timeout, at_time_s=args.time)
    except BrowserCheckError as e:
        print(f"heli check-recording: error: {e}", file=sys.stderr)
        return 1
    verdict = "ok" if result.ok else "FAILED: the 3-D view is blank or shows the empty state"
    print(
        f"{rrd}: {result.summary()}; screenshot {result.screenshot} (empty state {result.empty_screenshot}): {verdict}"
    )
    return 0 if result.ok else 1


def _cmd_view(args: argparse.Namespace) -> int:
    import heli_mj
    from agents.controllers import open_controller
    from viz.viewer import view, viewer_problem

    problem = viewer_problem()
    if problem is not None:
        raise UserError(problem)
    if args.task not in heli_mj.TASKS:
        raise UserError(f"unknown task {args.task!r}; choose one of {', '.join(heli_mj.TASKS)}")
    opened = open_controller(args.controller)  # a policy flies in the action mode it learnt
    task_kwargs = {**opened.task_options, "random": args.seed}
    if args.start is not None:
        task_kwargs["start"] = args.start
    env_kwargs = None if args.duration is None else {"time_limit": args.duration}
    env = heli_mj.load(args.task, task_kwargs=task_kwargs, environment_kwargs=env_kwargs)
    policy = opened.build(env)
    view(env, policy.act, title=f"heli-mj: {args.controller} on {args.task}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from viz.render import RenderError, check_size, render_flight, render_flights_tiled

    try:
        check_size(args.width or 640, args.height or 480)
    except ValueError as e:
        raise UserError(str(e)) from None
    flights = _flights(args)
    try:
        if len(flights) == 1:
            info = render_flight(flights[0], args.out, camera=args.camera, width=args.width or 640,
                                 height=args.height or 480, fps=args.fps, progress=_progress(args))  # fmt: skip
        else:
            info = render_flights_tiled(flights, args.out, tile_width=args.width or 320, tile_height=args.height or 240,
                                        camera=args.camera, fps=args.fps, progress=_progress(args))  # fmt: skip
    except (RenderError, ValueError) as e:
        raise UserError(str(e)) from None
    print(f"wrote {info['path']}: {info['frames']} frames {info['width']}x{info['height']} at {info['fps']:.2f} fps; "
          f"rendered at {info['frames_per_s']:.1f} frames/s")  # fmt: skip
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from agents.logs import read_returns
    from viz.figures import plot_controls, plot_states, plot_training_curve

    out = Path(args.out)
    if args.run:
        csv = Path(args.run) / "returns.csv"
        if not csv.is_file():
            raise UserError(f"{args.run} has no returns.csv: not a heli train run folder")
        try:
            rows = read_returns(csv)
        except ValueError as e:  # it names the malformed line
            raise UserError(str(e)) from None
        if not rows:
            raise UserError(f"{csv} has no finished episodes to plot")
        print(f"wrote {plot_training_curve(rows, out / 'training_curve.png')}")
        return 0
    if args.start is None:
        args.start = _start("0,0,1")  # the thesis's figures 4.6 and 4.7
    flight = _flights(args)[0]
    title = f"{args.controller} on {args.task} from {args.start.tolist()}"
    print(f"wrote {plot_states(flight.time_s, flight.state, out / 'states.png', title)}")
    print(f"wrote {plot_controls(flight.time_s, flight.controls, out / 'controls.png', title)}")
    return 0


def _flight_args(p: argparse.ArgumentParser, start_help: str) -> None:
    p.add_argument("--controller", default="lqr", help="trim, lqr, sac:PATH or onnx:PATH (default lqr)")
    p.add_argument("--task", default="hover", help="hover, hover_wind, recover or track (default hover)")
    p.add_argument("--start", type=_start, metavar="X,Y,Z", help=start_help)
    p.add_argument("--seed", type=_seed, default=0, help="base seed (default 0)")
    p.add_argument(
        "--duration", type=_duration, metavar="S", help="episode length in seconds (default: the task's)"
    )


def _argparse_type(parse):
    """An argparse type from one of agents.config's value parsers (its ValueError as argparse's one line);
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


TUNE_OWN_FLAGS = ("preset", "frames", "eval_every", "task")
"""The TrainConfig fields `heli tune` declares itself (same flags as `heli train`'s, the study's defaults)."""


def _add_config_flags(p: argparse.ArgumentParser, own: tuple[str, ...] = ()) -> None:
    """One flag per TrainConfig field (agents/config.py declares each with its help and group), in an
    argument group per config group, but for the fields in `own` (the parser declares those itself). Every
    flag defaults to None: a flag left out takes the preset's value."""
    from agents.config import GROUPS, choices, flag, setting_type, settings, value_parser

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
            kwargs.update(type=_argparse_type(value_parser(f.name)), choices=choices(f.name))
            if "metavar" in f.metadata:
                kwargs["metavar"] = f.metadata["metavar"]
        groups[f.metadata["group"]].add_argument(flag(f.name), **kwargs)


def build_parser() -> argparse.ArgumentParser:
    """The `heli` parser: a subcommand per job, `heli train`'s flags generated from TrainConfig."""
    from agents.config import choices as config_choices
    from agents.config import parse_json_object
    from heli_mj.rules import ACTION_MODES
    from heli_mj.tasks import ALL_FACTORS, BENCHMARK_FACTORS

    parser = _Parser(
        prog="heli",
        description="heli-mj: a MuJoCo small-scale helicopter, its dm_control domain and controllers.",
    )
    parser.add_argument("--version", action="version", version=f"heli-mj {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--no-progress", action="store_true",
                        help="no progress bars (they are shown on stderr when it is a terminal)")  # fmt: skip

    def add(name: str, **kwargs) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], **kwargs)

    bench = add(
        "bench",
        help="measure simulator and training speed, and the time to solve a preset",
        description="Benchmarks, each a subcommand with its own flags: sim (the simulator), train (the SAC "
        "update and collection), solve (whole training runs over seeds). Run them with nothing else running.",
    )
    bench_sub = bench.add_subparsers(dest="what", metavar="{sim,train,solve}", required=True)

    def bench_add(name: str, **kwargs) -> argparse.ArgumentParser:
        p = bench_sub.add_parser(name, parents=[common], **kwargs)
        p.add_argument("--json", metavar="FILE", type=_out_file(), help="also write the figures as JSON")
        p.set_defaults(func=_cmd_bench, command=f"bench {name}")  # its errors read "heli bench NAME: ..."
        return p

    def repeats_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("--repeats", type=_int_at_least(1, "an integer in 1..100", 100), default=5,
                       help="interleaved rounds, at most 100 (default 5)")  # fmt: skip
        p.add_argument("--min-time", type=_seconds_up_to(60.0), default=0.5,
                       help="seconds per measurement, at most 60 (default 0.5)")  # fmt: skip

    bsim = bench_add(
        "sim",
        help="simulator speed",
        description="Control steps per second of the RK45 reference (the thesis's way), physics steps per "
        "second of the MuJoCo host with aero and of a bare MuJoCo loop, the dm_control environment's control "
        "steps per second, and their ratios; the batched simulator's helicopter control steps per second at "
        "N = 1, 64, 512; the batched and sequential 27-start evaluation times. Medians of interleaved repeats "
        "on one core.",
    )
    repeats_flags(bsim)
    btrain = bench_add(
        "train",
        help="SAC update and collection speed",
        description="SAC updates per second of the TorchRL update heli train uses beside a plain-PyTorch update "
        "with identical networks, batch and optimiser, and their ratio; frames per second of collection with "
        "one and two environment processes.",
    )
    repeats_flags(btrain)
    btrain.add_argument("--compile", action="store_true", help="torch.compile the TorchRL update")
    btrain.add_argument("--preset", choices=config_choices("preset"), default="fast",
                        help="the heli train preset whose networks, batch and learning rate are measured "
                        "(default fast)")  # fmt: skip
    btrain.add_argument(
        "--threads", type=_nonnegative_int, default=1, help="torch threads (default 1, as heli train)"
    )
    bsolve = bench_add(
        "solve",
        help="time to solve a preset over seeds",
        description="One whole heli train --preset P run per seed of --seeds, one after another, each until its "
        "first good hover (27/27 with max settle <= 1.5x LQR's); frames and whole-process seconds to the first "
        "27/27 and to the good hover, with median, interquartile range and max (run it alone).",
    )
    bsolve.add_argument("--preset", choices=config_choices("preset"), default="fast",
                        help="the preset to train (default fast)")  # fmt: skip
    bsolve.add_argument(
        "--seeds", type=_seeds, default=list(range(100, 110)), metavar="A-B|N|A,B",
        help="training seeds, a range, a count or a list (default 100-109: seeds no preset was chosen on)",
    )  # fmt: skip
    bsolve.add_argument("--out", type=_out_dir, default="runs/solve", metavar="DIR",
                        help="folder for the runs, one per seed (default runs/solve)")  # fmt: skip
    bsolve.add_argument("--frames", type=_positive_int, help="most frames per run (default the preset's)")

    ev = add(
        "eval",
        help="score a controller from the 27 starts",
        description="Fly one episode from each of the thesis's 27 start points and score it: success (no crash, "
        "and over the last 2 s position error <= 0.1 m and |psi| <= 5 deg), settle time, final error, max yaw "
        "error, overshoot, control effort, chatter and return. Prints a table; --json writes the document.",
    )
    ev.add_argument(
        "--controller",
        default="lqr",
        help="trim, lqr, sac:PATH to a policy file or onnx:PATH to an exported one (default lqr)",
    )
    ev.add_argument("--task", default="hover", help="hover, hover_wind, recover or track (default hover)")
    _seed_flags(ev, "base seed for wind, upsets, the track's phase and start jitter")
    ev.add_argument(
        "--duration", type=_duration, metavar="S", help="episode length in seconds (default: the task's)"
    )
    ev.add_argument(
        "--action-mode",
        choices=ACTION_MODES,
        help="the action mode to fly (default: the one a sac:/onnx: policy file names, else the task's)",
    )
    ev.add_argument(
        "--task-options", type=_argparse_type(parse_json_object), metavar="JSON",
        help='more task arguments as a JSON object, e.g. \'{"start_jitter": 0.1}\' or \'{"wind": "gusty"}\' '
        "(docs/environment.md describes every task option)",
    )  # fmt: skip
    ev.add_argument("--json", metavar="FILE", type=_out_file(), help="write the results as JSON")
    ev.add_argument(
        "--sequential",
        action="store_true",
        help="fly the starts one by one through dm_control instead of all at once in the batched "
        "environment (same flights and figures, about 10x slower)",
    )
    ev.set_defaults(func=_cmd_eval)

    rob = add(
        "robust",
        help="the robustness benchmark: N airframes x 27 starts with servos, sensors and gusty wind",
        description="Fly COUNT airframes, each drawn within +-SPREAD of nominal (mass, inertia, lift slopes, rotor "
        "speed, flapping time constant, hub stiffness, drag areas, blade pitch offsets), from the 27 starts of "
        "hover, with servo actuators (lag, rate limit, one step of delay), typical sensors (GNSS/IMU noise, one "
        "step of delay) and gusty weather (steady 0-5 m/s plus light Dryden turbulence), all as one batched "
        "environment. The defaults are the published benchmark (docs/evaluation.md). --factors flies one factor "
        "alone.",
    )
    rob.add_argument("--controller", default="lqr", help="trim, lqr, sac:PATH or onnx:PATH (default lqr)")
    rob.add_argument("--count", default=20,
                     type=_int_at_least(1, f"an integer in 1..{MAX_BENCHMARK_AIRFRAMES}", MAX_BENCHMARK_AIRFRAMES),
                     help=f"airframes, at most {MAX_BENCHMARK_AIRFRAMES} (default 20)")  # fmt: skip
    _seed_flags(rob, "seed of the airframes, wind and noise")
    rob.add_argument(
        "--spread", type=float, default=0.2, help="airframe spread, fraction of nominal (default 0.2)"
    )
    rob.add_argument(
        "--factors",
        default=ALL_FACTORS,
        choices=[ALL_FACTORS, *BENCHMARK_FACTORS],
        help="which models are on (default all)",
    )
    rob.add_argument("--json", metavar="FILE", type=_out_file(), help="write the results as JSON")
    rob.set_defaults(func=_cmd_robust)

    ex = add(
        "export",
        help="export a SAC policy to ONNX",
        description="Write the deterministic actor of a policy file as ONNX: input 'observation', the raw flat "
        "observation (N, obs_dim) float32 in SI units (the scaling is in the graph), output 'action' (N, a) in "
        "[-1, 1]; the metadata names the task, action mode and observation entries. The export is checked "
        "against torch before it is written. Fly it with heli eval --controller onnx:FILE.onnx.",
    )
    ex.add_argument("--controller", required=True, metavar="sac:PATH", help="the policy file to export")
    ex.add_argument(
        "--out", required=True, metavar="FILE.onnx", type=_out_file(".onnx"), help="ONNX file to write"
    )
    ex.add_argument(
        "--bench",
        action="store_true",
        help="then time one step (batch 1, one core) in onnxruntime beside torch: medians of interleaved rounds",
    )
    ex.set_defaults(func=_cmd_export)

    tr = add(
        "train",
        help="train SAC (TorchRL) to hover",
        description="Soft Actor-Critic with TorchRL on the helicopter domain. Presets: 'fast' (tuned for a 2-core "
        "CPU), 'minute' (a hover in about a minute: 32 batched helicopters, one update per 16 frames, 64x64 "
        "networks; stops at the first 27/27), 'quick' (fast on 4 batched helicopters, stopping at the first "
        "27/27), 'robust' (servos, sensors, wind and other airframes; see docs/training.md) and 'paper' (the thesis's "
        "table 4.1: actor 128x128, critic 256x256, batch 2048, lr 3e-3, gamma 0.99, "
        "tau 5e-3, temperature 3 e^(-0.009 i), log-std in [-20, 1], gains action mode). Every preset value can be "
        "overridden by its flag. The run folder gets config.json, log/, returns.csv, evals.jsonl, curve.png, "
        "policy_best.pt, policy_last.pt, checkpoint.pt, replay/ and summary.json. Ctrl-C saves and exits; "
        "--resume DIR continues.",
    )
    tr.add_argument("--out", metavar="DIR", help="run folder (default runs/sac_TASK_PRESET_seedN)")
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    _add_config_flags(tr)
    tr.set_defaults(func=_cmd_train)

    rec = add(
        "record",
        help="log flights to a Rerun recording",
        description="Fly a controller and log the flight(s) to a .rrd file with the Rerun SDK: the helicopter "
        "in 3-D (fuselage, spinning rotors, tail), its path, the set-point, the wind; all 16 states, the "
        "controls, each reward term and the rotor quantities over simulation time. Open with `rerun FILE.rrd`.",
    )
    _flight_args(rec, "NED start offset in m (default: all 27 starts, one entity each)")
    rec.add_argument(
        "--out", required=True, metavar="FILE.rrd", type=_out_file(".rrd"), help="recording to write"
    )
    rec.add_argument("--spawn", action="store_true",
                     help="also open the recording in the Rerun viewer (needs a display; without one, a note)")  # fmt: skip
    rec.set_defaults(func=_cmd_record)

    chk = add(
        "check-recording",
        help="open a recording in the Rerun web viewer in headless Chromium and check that it displays",
        description="Serve the Rerun web viewer on 127.0.0.1 (rerun --serve-web), open FILE.rrd in headless "
        "Chromium (Debian's chromium; Playwright drives it; WebGL under the software rasteriser), wait until the "
        "viewer holds all the data, and screenshot it. Passes (exit 0) when the 3-D view is not blank and differs "
        "from the viewer's empty state (the same blueprint without data). Prints the load time.",
    )
    chk.add_argument("rrd", metavar="FILE.rrd", help="a recording written by heli record")
    chk.add_argument("--out", metavar="FILE.png", type=_out_file(".png"),
                     help="screenshot to write (default FILE.png beside the recording)")  # fmt: skip
    chk.add_argument("--time", type=_non_negative_float, default=None, metavar="S",
                     help="move the time cursor to S seconds of sim_time before the screenshot (default: where the "
                     "viewer opens it, t = 0)")  # fmt: skip
    chk.add_argument("--timeout", type=_positive_float, default=600.0, metavar="S",
                     help="seconds to wait for the viewer on each page (default 600)")  # fmt: skip
    chk.set_defaults(func=_cmd_check_recording)

    vw = add(
        "view",
        help="watch a controller fly in dm_control's interactive viewer (a window)",
        description="Open dm_control's viewer (a GLFW window) on the task, flown by the controller in real "
        "time. It opens paused: space starts and pauses, backspace restarts the episode, drag turns the camera, "
        "F1 lists the keys. "
        "Needs a display; on a machine without one, heli render writes a video and heli record a Rerun "
        "recording.",
    )
    _flight_args(vw, "NED start offset in m (default: the task's own start)")
    vw.set_defaults(func=_cmd_view)

    ren = add(
        "render",
        help="render flights to MP4 off-screen (EGL)",
        description="Fly a controller and render the flight with MuJoCo off-screen through EGL to MP4, with a "
        "time and state overlay. One --start gives one video; without it the 27 starts are tiled 9 x 3 "
        "(--width/--height are then the tile size).",
    )
    _flight_args(ren, "NED start offset in m (default: all 27 starts, tiled)")
    ren.add_argument(
        "--out", required=True, metavar="FILE.mp4", type=_out_file(".mp4"), help="video to write"
    )
    ren.add_argument("--camera", default="chase", choices=["chase", "fixed"], help="camera (default chase)")
    ren.add_argument(
        "--width", type=_positive_int, help="frame width in pixels, even (default 640; tiles 320)"
    )
    ren.add_argument(
        "--height", type=_positive_int, help="frame height in pixels, even (default 480; tiles 240)"
    )
    ren.add_argument(
        "--fps", type=_positive_float, default=None, help="frame rate (default: one frame per 0.03 s step)"
    )
    ren.set_defaults(func=_cmd_render)

    plot = add(
        "plot",
        help="PNG figures of a flight or a training run",
        description="States and controls against time for one flight (the thesis's figures 4.6 and 4.7; "
        "default start 0,0,1), or with --run the return per training iteration (figure 4.5).",
    )
    _flight_args(plot, "NED start offset in m (default 0,0,1)")
    plot.add_argument("--run", metavar="DIR", help="plot the training curve of this heli train run instead")
    plot.add_argument(
        "--out",
        default="runs/figures",
        type=_out_dir,
        metavar="DIR",
        help="output folder (default runs/figures)",
    )
    plot.set_defaults(func=_cmd_plot)

    tu = add(
        "tune",
        help="Optuna hyperparameter search for SAC",
        description="Tune the SAC hyperparameters (lr, initial temperature, updates per frame, initial log-std, "
        "gamma, batch size, reward) with Optuna, two objectives from the 27-start evaluation: maximise "
        "successes, minimise the max settle time. Each process is one worker; start several with the same "
        "--study and --storage (a journal file, or a database URL that several machines reach) to share a study. "
        "heli train's flags fix an option instead of searching it (e.g. --batch-size 256).",
    )
    tu.add_argument("--study", type=_study_name, default="sac_hover",
                    help="study name: letters, digits, _ . - (default sac_hover; its runs go to runs/tune/STUDY)")  # fmt: skip
    tu.add_argument("--storage", default="journal:runs/tune/journal.log",
                    help="journal:PATH, sqlite:///PATH, or a database URL (default journal:runs/tune/journal.log)")  # fmt: skip
    tu.add_argument("--trials", type=_positive_int, default=10, help="trials this worker runs (default 10)")
    tu.add_argument("--frames", type=int, default=60_000, help="frames per trial (default 60000)")
    tu.add_argument("--eval-every", type=int,
                    help="frames between 27-start evaluations in a trial; the objectives come from the best one "
                    "(default: the preset's, 5000 for fast)")  # fmt: skip
    tu.add_argument(
        "--preset", default="fast", choices=config_choices("preset"), help="base configuration (default fast)"
    )
    tu.add_argument("--task", default="hover", help="task to train on (default hover)")
    tu.add_argument(
        "--sampler-seed", type=_seed, metavar="N", help="the Optuna sampler's seed (default: random)"
    )
    tu.add_argument("--heartbeat", type=_positive_int, default=60, metavar="S",
                    help="database storages: seconds between a worker's heartbeats; a trial silent for 3 "
                    "heartbeats (its worker died) is failed and retried, at most twice (default 60)")  # fmt: skip
    tu.add_argument("--out", metavar="DIR", help="folder for the trials' runs (default runs/tune/STUDY)")
    _add_config_flags(tu, own=TUNE_OWN_FLAGS)  # a heli train flag given here is fixed, not searched
    tu.set_defaults(func=_cmd_tune)

    demo = add(
        "demo",
        help="the README's main job",
        description="Evaluate the best controller available (the shipped SAC policy if present, else LQR) on "
        "hover and hover_wind from the 27 starts; print the tables and write JSON under --out.",
    )
    rep = add(
        "report",
        help="write the result tables of the README and docs/results.md from results/",
        description="Render the tables between the <!-- report:NAME --> markers of README.md and docs/results.md "
        "from the evaluation JSONs in results/ (make results re-flies them).",
    )
    rep.add_argument("--check", action="store_true",
                     help="write nothing; exit 1 where a table differs from its JSONs")  # fmt: skip
    rep.add_argument("--compare", metavar="DIR", type=_existing_dir,
                     help="write nothing; compare results/ episode by episode with DIR, a results/fly.sh DIR run "
                     "(another CPU, NPY_DISABLE_CPU_FEATURES=X86_V3): successes, outcomes that differ, largest "
                     "relative difference of a figure")  # fmt: skip
    rep.set_defaults(func=_cmd_report)

    demo.add_argument("--out", default="runs/demo", metavar="DIR", type=_out_dir,
                      help="output folder (default runs/demo)")  # fmt: skip
    demo.set_defaults(func=_cmd_demo)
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
    choose_gl_backend()
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # a bad argument (one line printed, status 2), or --help (0)
        return e.code
    try:
        return args.func(args)
    except UserError as e:
        print(f"heli {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (CheckpointError, ControllerError) as e:  # a policy file or controller name: the user's, one line
        print(f"heli {args.command}: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"heli {args.command}: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as e:  # an optional dependency of this subcommand (pyproject.toml's extras)
        from agents.extras import missing_extra_message

        message = missing_extra_message(e)
        if message is None:
            raise
        print(f"heli {args.command}: error: {message}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk or an unwritable file: every output is written atomically
        from agents.io import write_failure

        print(f"heli {args.command}: error: {write_failure(e)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
