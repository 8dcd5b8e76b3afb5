"""`heli train`: TorchRL SAC on the helicopter domain (agents.sac.train), new or resumed."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import signal
import sys

from agents.errors import CheckpointError, TrainingDiverged, cause_of
from heli.args import UserError, add_config_flags, show_progress

DEFAULT_OUT = "runs/sac_{task}_{preset}_seed{seed}"
"""The run folder of a new run without --out (str.format of the config's task, preset and seed)."""


def add_parser(add) -> None:
    """Declare `heli train` with add(name, **kwargs), the parent parser's subparser factory."""
    tr = add(
        "train",
        help="train SAC (TorchRL) to hover",
        description="Soft Actor-Critic with TorchRL on the helicopter domain. Presets: 'fast' (tuned for a 2-core "
        "CPU), 'minute' (the fastest hover; docs/results.md times it: 32 batched helicopters, one update per 16 frames, 64x64 "
        "networks; stops at the first 27/27), 'quick' (fast on 4 batched helicopters, stopping at the first "
        "27/27), 'robust' (servos, sensors, wind and other airframes; see docs/training.md), 'flight' (robust on "
        "hover, hover_wind, recover and track at once: one policy for every task) and 'paper' (the thesis's "
        "table 4.1: actor 128x128, critic 256x256, batch 2048, lr 3e-3, gamma 0.99, "
        "tau 5e-3, temperature 3 e^(-0.009 i), log-std in [-20, 1], gains action mode). Every preset value can be "
        "overridden by its flag. The run folder gets config.json, log/, returns.csv, evals.jsonl, curve.png, "
        "policy_best.pt, policy_last.pt, checkpoint.pt, replay/ and summary.json. Ctrl-C or SIGTERM saves and "
        "exits; --resume DIR continues.",
    )
    tr.add_argument("--out", metavar="DIR",
                    help=f"run folder (default {DEFAULT_OUT.format(task='TASK', preset='PRESET', seed='N')})")  # fmt: skip
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    tr.add_argument(
        "--print-config",
        action="store_true",
        help="print the resolved configuration (what the run writes to config.json) as JSON, then exit",
    )
    add_config_flags(tr)
    tr.set_defaults(func=run)


def _resumed_run(args: argparse.Namespace):
    """(config, checkpoint state, run folder) of --resume DIR, the flags resume may change applied
    (agents.sac.checkpoint.RESUME_MAY_CHANGE), the memory checked again."""
    from pathlib import Path

    from agents.sac.checkpoint import RESUME_MAY_CHANGE, load_run
    from agents.sac.config import flag, settings
    from agents.sac.preflight import check_memory

    given = [
        flag(f.name)
        for f in settings()
        if f.name not in RESUME_MAY_CHANGE and getattr(args, f.name) is not None
    ]
    given += ["--out"] if args.out is not None else []  # the run continues in its own folder
    if given:
        raise UserError(
            f"--resume continues the run as it was set up: {', '.join(given)} cannot change (only --frames, "
            "--threads, --stop-on-success and --stop-settle may); start a new run with --out, or --init-from it"
        )
    run = Path(args.resume)
    try:
        cfg, state = load_run(run)  # a CheckpointError is main's one line
        changes = {k: getattr(args, k) for k in RESUME_MAY_CHANGE if getattr(args, k) is not None}
        cfg = dataclasses.replace(cfg, **changes)
        check_memory(cfg)
    except CheckpointError:
        raise
    except ValueError as e:
        raise UserError(str(e)) from None
    _check_more_to_do(cfg, state, run, frames_given=args.frames is not None)
    return cfg, state, run


def _check_more_to_do(cfg, state: dict, run, frames_given: bool) -> None:
    """Refuse a resume that would train no further, in one line saying why: the run is complete, --frames is
    not above its frames, or it stopped at its first 27/27 and still stops there."""
    from agents.sac.config import flag
    from agents.sac.train import stops_on_success

    done = state["counters"]["frames"]
    if cfg.frames <= done:
        if frames_given:
            raise UserError(
                f"--frames {cfg.frames}: the run in {run} already has {done} frames; ask for more"
            )
        raise UserError(f"the run in {run} is complete ({done} frames); ask for more with --frames")
    first = state.get("first_success")
    if stops_on_success(cfg, first, state["best"]):
        raise UserError(
            f"the run in {run} stopped on success ({flag('stop_on_success')}: {first['summary']['success']}/"
            f"{first['summary']['total']} at {first['frames']:,} frames); train on with --resume {run} {flag('no_stop_on_success')}"
        )


def _new_run(args: argparse.Namespace):
    """(config, None, run folder) of a new run: the preset with the flags given, its task checked."""
    from pathlib import Path

    from agents.checks import check_output_dir
    from agents.sac.config import TrainConfig, preset_config, settings
    from agents.sac.preflight import check_memory, check_task

    overrides = {f.name: getattr(args, f.name) for f in settings() if f.name != "preset"}
    try:
        cfg = preset_config(args.preset or TrainConfig.preset, **overrides)
        check_task(cfg)
        check_memory(cfg)
        out = Path(args.out or DEFAULT_OUT.format(task=cfg.task, preset=cfg.preset, seed=cfg.seed))
        check_output_dir(out)
    except ValueError as e:
        raise UserError(str(e)) from None
    return cfg, None, out  # a folder that already holds a run is refused by train(), under its lock


def run(args: argparse.Namespace) -> int:
    from agents.sac.config import whole_collections
    from agents.sac.train import train
    from heli_mj.files import write_failure

    cfg, state, out = _resumed_run(args) if args.resume else _new_run(args)
    if args.print_config:  # what _prepare_folder writes to config.json, byte for byte
        sys.stdout.write(json.dumps(cfg.to_json(), indent=2) + "\n")
        return 0
    if cfg.logger == "tensorboard" and importlib.util.find_spec("tensorboard") is None:
        raise UserError(
            "--logger tensorboard needs the tensorboard package: .venv/bin/pip install tensorboard"
        )
    collected = whole_collections(cfg.frames, cfg.frames_per_batch)
    if collected != cfg.frames:  # said before it starts: the collector takes whole batches
        print(f"heli train: --frames {cfg.frames:,} rounds up to {collected:,}, whole collections of "
              f"{cfg.frames_per_batch:,} frames (--frames-per-batch)", file=sys.stderr)  # fmt: skip
    from agents.sac.io import FolderInUse

    def interrupted(e: BaseException) -> int:
        saved = (
            f"the last checkpoint is in {out} (continue with --resume {out})"
            if (out / "checkpoint.pt").is_file()
            else "before its first checkpoint: nothing to resume"
        )
        signum = getattr(e, "signum", signal.SIGINT)
        what = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
        print(f"heli train: {what}; {saved}", file=sys.stderr)
        return 128 + signum

    try:
        summary = train(cfg, out, resume=state, progress=show_progress(args))
    except FolderInUse as e:
        raise UserError(f"{e}; wait for it to finish, or pick another --out") from None
    except KeyboardInterrupt as e:
        return interrupted(e)
    except RuntimeError as e:  # a second Ctrl-C inside TorchRL's update, which wraps it in its own error
        if cause_of(e, KeyboardInterrupt) is None:
            raise
        return interrupted(cause_of(e, KeyboardInterrupt))
    except TrainingDiverged as e:
        print(f"heli train: error: {e}", file=sys.stderr)
        return 1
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
    all_ = best.get("total", 27)  # the evaluation's episodes: 27 starts of each task trained on
    print(
        f"trained {summary['frames']:,} frames, {summary['updates']:,} updates in {summary['wall_s']:.0f} s; "
        f"best eval {cell(best.get('success'), 'd')}/{cell(best.get('total'), 'd')} "
        f"(max settle {cell(best.get('max_settle_time_s'), '.2f')} s); "
        + (
            f"first {all_}/{all_} at {first['frames']:,} frames, {first['wall_s']:.0f} s"
            if first
            else f"never {all_}/{all_}"
        )
    )
    print(f"run folder: {out} (policy: {out / 'policy_best.pt'})")
    return 0
