"""`heli tune`: an Optuna search of SAC's hyperparameters (agents.sac.tune)."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from agents.checks import HEARTBEAT_MAX_S
from agents.errors import cause_of
from heli.args import (
    UserError,
    add_config_flags,
    int_at_least,
    positive_int,
    seed_value,
    show_progress,
    task_flag,
)


def add_parser(add) -> None:
    """Declare `heli tune` with add(name, **kwargs), the parent parser's subparser factory."""
    from agents.sac.config import choices as config_choices

    tu = add(
        "tune",
        help="Optuna hyperparameter search for SAC",
        description="Tune the SAC hyperparameters (lr, initial temperature, updates per frame, initial log-std, "
        "gamma, batch size, reward) with Optuna, two objectives from the 27-start evaluation: maximise "
        "successes, minimise the max settle time. Each process is one worker; start several with the same "
        "--study and --storage (a journal file, or a database URL that several machines reach) to share a study. "
        "heli train's flags fix an option instead of searching it (e.g. --batch-size 256).",
    )
    tu.add_argument("--study", type=study_name, default="sac_hover",
                    help="study name: letters, digits, _ . - (default sac_hover; its runs go to runs/tune/STUDY)")  # fmt: skip
    tu.add_argument("--storage", default="journal:runs/tune/journal.log",
                    help="journal:PATH, sqlite:///PATH, or a database URL (default journal:runs/tune/journal.log)")  # fmt: skip
    tu.add_argument("--trials", type=positive_int, default=10, help="trials this worker runs (default 10)")
    tu.add_argument("--frames", type=int, default=60_000, help="frames per trial (default 60000)")
    tu.add_argument("--eval-every", type=int,
                    help="frames between 27-start evaluations in a trial; the objectives come from the best one "
                    "(default: the preset's, 5000 for fast)")  # fmt: skip
    tu.add_argument(
        "--preset", default="fast", choices=config_choices("preset"), help="base configuration (default fast)"
    )
    task_flag(tu, "the task to train on")
    tu.add_argument(
        "--sampler-seed", type=seed_value, metavar="N", help="the Optuna sampler's seed (default: random)"
    )
    tu.add_argument("--heartbeat", type=int_at_least(1, f"1 to {HEARTBEAT_MAX_S} seconds", HEARTBEAT_MAX_S),
                    default=60, metavar="S",
                    help="database storages: seconds between a worker's heartbeats; a trial silent for 3 "
                    "heartbeats (its worker died) is failed and retried, at most twice (default 60)")  # fmt: skip
    tu.add_argument("--out", metavar="DIR", help="folder for the trials' runs (default runs/tune/STUDY)")
    add_config_flags(tu, own=TUNE_OWN_FLAGS)  # a heli train flag given here is fixed, not searched
    tu.set_defaults(func=run)


TUNE_OWN_FLAGS = ("preset", "frames", "eval_every", "task")
"""The TrainConfig fields `heli tune` declares itself (same flags as `heli train`'s, the study's defaults)."""


def study_name(text: str) -> str:
    """A study name, which also names a folder under runs/tune/: no path separators, no '..'."""
    import re

    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", text) or ".." in text:
        raise argparse.ArgumentTypeError(
            f"expected letters, digits, _ . - (it names a folder under runs/tune/), got {text!r}"
        )
    return text


def run(args: argparse.Namespace) -> int:
    from agents.checks import check_output_dir
    from agents.errors import StorageError
    from agents.sac.config import preset_config, settings
    from agents.sac.preflight import check_memory, check_task
    from agents.sac.tune import make_storage, shown_url, tune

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
                     progress=show_progress(args))  # fmt: skip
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
        if written.filename is None:  # a failed write() names no file: name the folder the trials write
            raise OSError(written.errno, written.strerror, str(out)) from None
        raise written from None  # main's one line, exit 1
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    print(f"study {args.study!r} in {shown_url(args.storage)}: {len(done)} complete trials")
    for t in study.best_trials:
        print(f"  trial {t.number}: success {t.values[0]:.0f}/27, max settle {t.values[1]:.2f} s, {t.params}")
    return 0
