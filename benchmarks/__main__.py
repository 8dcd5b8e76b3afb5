"""`python -m benchmarks {sim,train,solve,inference}`: the benchmarks, each with its own flags; run them with
nothing else running (docs/results.md records every figure with its command)."""

from __future__ import annotations

import argparse
import importlib.util
import sys

from heli.args import (
    Parser,
    UserError,
    int_at_least,
    nonnegative_int,
    output_file,
    output_folder,
    positive_int,
    report,
    seconds_up_to,
    seeds_flags,
    show_progress,
)
from heli.cli import run_command


def _report(doc: dict, args: argparse.Namespace) -> int:
    """Print a benchmark's figures (and its busy-machine warning), write them to --json."""
    from benchmarks.timing import format_figures

    if "warning" in doc:
        print(f"WARNING: {doc['warning']}", file=sys.stderr)
    return report(format_figures(doc), doc, args.json)


def _sizes(text: str) -> tuple[int, ...]:
    """--sizes: helicopter counts N, comma-separated, each 1..65,536."""
    try:
        ns = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected counts such as 1,16,256, got {text!r}") from None
    if not ns or not all(1 <= n <= 65536 for n in ns):
        raise argparse.ArgumentTypeError(f"each count must be in 1..65536, got {text!r}")
    return ns


def _sim_warp(args: argparse.Namespace) -> int:
    """--host warp: the MuJoCo Warp host beside the numpy host (benchmarks.warp_sim)."""
    if importlib.util.find_spec("mujoco_warp") is None:
        raise UserError(
            "--host warp needs the accel extra: .venv/bin/pip install -e '.[accel]' -c constraints.txt"
        )
    from benchmarks.warp_sim import SIZES, bench_warp

    try:
        doc = bench_warp(args.device, args.sizes or SIZES, repeats=min(args.repeats, 3), min_time_s=args.min_time,
                         progress=show_progress(args))  # fmt: skip
    except ValueError as e:  # a device that is not here
        raise UserError(f"--device: {e}") from None
    return _report(doc, args)


def _sim(args: argparse.Namespace) -> int:
    from benchmarks.sim import bench_batched, bench_eval, bench_sim

    if args.host == "warp":
        return _sim_warp(args)
    if args.device != "cpu" or args.sizes is not None:
        raise UserError("--device and --sizes go with --host warp (the numpy host runs on one CPU core)")

    doc = bench_sim(repeats=args.repeats, min_time_s=args.min_time, progress=show_progress(args))
    repeats, progress = min(args.repeats, 3), show_progress(args)
    batched = bench_batched(
        repeats=repeats, min_time_s=args.min_time, progress=progress, compiled_aero=args.compiled_aero
    )
    for part in (batched, bench_eval(repeats=repeats, progress=progress)):
        warnings = [w for w in (doc.pop("warning", None), part.pop("warning", None)) if w]
        doc.update(part)
        if warnings:  # each part's busy rounds named
            doc["warning"] = "; ".join(warnings)
    return _report(doc, args)


def _train(args: argparse.Namespace) -> int:
    from benchmarks.train import bench_collection, bench_train

    doc = bench_train(
        repeats=args.repeats, min_time_s=max(args.min_time, 1.0), compile_update=args.compile,
        threads=args.threads, progress=show_progress(args), preset=args.preset,
    )  # fmt: skip
    doc.update(bench_collection(repeats=min(args.repeats, 3), progress=show_progress(args)))
    return _report(doc, args)


def _solve(args: argparse.Namespace) -> int:
    from agents.checks import seeds_text
    from benchmarks.solve import bench_solve, format_solve

    print(f"benchmarks solve {args.preset}: {len(args.seeds)} whole trainings, seeds {seeds_text(args.seeds)}",
          flush=True)  # fmt: skip
    try:
        doc = bench_solve(args.preset, args.seeds, args.out, frames=args.frames, busy=args.busy,
                          eval_workers=args.eval_workers, compile_loss=args.compile,
                          progress=show_progress(args))  # fmt: skip
    except ValueError as e:
        raise UserError(str(e)) from None
    return report(format_solve(doc), doc, args.json)


def _inference(args: argparse.Namespace) -> int:
    from agents.controllers import sac_policy_file
    from benchmarks.inference import bench_inference

    if not args.controller.startswith("sac:"):
        raise UserError(f"--controller must be sac:PATH (the policy file exported), got {args.controller!r}")
    doc = bench_inference(sac_policy_file(args.controller), args.onnx)
    print(
        f"median time per step, batch 1, one core ({doc['rounds']} interleaved rounds; a shared machine is noisy):"
    )
    return _report({k: v for k, v in doc.items() if k != "rounds"}, args)


def build_parser() -> argparse.ArgumentParser:
    """The benchmarks' parser: a subcommand each."""
    from agents.sac.config import choices as config_choices

    parser = Parser(prog="python -m benchmarks", description=__doc__.split("\n\n")[0].replace("\n", " "))
    sub = parser.add_subparsers(dest="command", required=True, metavar="{sim,train,solve,inference}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--no-progress", action="store_true",
                        help="no progress bars (they are shown on stderr when it is a terminal)")  # fmt: skip

    def add(name: str, run, **kwargs) -> argparse.ArgumentParser:
        p = sub.add_parser(name, parents=[common], **kwargs)
        p.add_argument("--json", metavar="FILE", type=output_file(), help="also write the figures as JSON")
        p.set_defaults(func=run)
        return p

    def repeats_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("--repeats", type=int_at_least(1, "an integer in 1..100", 100), default=5,
                       help="interleaved rounds, at most 100 (default 5)")  # fmt: skip
        p.add_argument("--min-time", type=seconds_up_to(60.0), default=0.5,
                       help="seconds per measurement, at most 60 (default 0.5)")  # fmt: skip

    bsim = add(
        "sim", _sim,
        help="simulator speed",
        description="Control steps per second of the RK45 reference (the thesis's way), physics steps per "
        "second of the MuJoCo host with aero and of a bare MuJoCo loop, the dm_control environment's control "
        "steps per second, and their ratios; the batched simulator's helicopter control steps per second at "
        "N = 1, 64, 512, with the aero in numpy and compiled by torch; the batched and sequential 27-start "
        "evaluation times. Medians of interleaved repeats "
        "on one core.",
    )  # fmt: skip
    repeats_flags(bsim)
    bsim.add_argument("--compiled-aero", action=argparse.BooleanOptionalAction, default=True,
                      help="also time the batched simulator and env with the aero compiled by torch "
                      "(agents.sac.compiled_aero; compiled once per machine, needs a C++ compiler; "
                      "default on)")  # fmt: skip
    bsim.add_argument("--host", choices=("mujoco", "warp"), default="mujoco",
                      help="warp: the MuJoCo Warp host (the accel extra) beside the numpy host, helicopter "
                      "control steps per second and the aero's share at each of --sizes (default mujoco: "
                      "the figures above)")  # fmt: skip
    bsim.add_argument("--device", default="cpu", help="the Warp device of --host warp: cpu, cuda or cuda:K "
                      "(default cpu)")  # fmt: skip
    bsim.add_argument("--sizes", type=_sizes, metavar="N,N", help="helicopter counts of --host warp (default "
                      "1,16,256,1024,4096,16384,65536)")  # fmt: skip
    btrain = add(
        "train", _train,
        help="SAC update and collection speed",
        description="SAC updates per second of the TorchRL update heli train uses beside a plain-PyTorch update "
        "with identical networks, batch and optimiser, and their ratio; frames per second of collection with "
        "one and two environment processes.",
    )  # fmt: skip
    repeats_flags(btrain)
    btrain.add_argument(
        "--compile",
        action="store_true",
        help="the TorchRL loss compiled once per machine and loaded (heli train --compile)",
    )
    btrain.add_argument("--preset", choices=config_choices("preset"), default="fast",
                        help="the heli train preset whose networks, batch and learning rate are measured "
                        "(default fast)")  # fmt: skip
    btrain.add_argument(
        "--threads", type=nonnegative_int, default=1, help="torch threads (default 1, as heli train)"
    )
    bsolve = add(
        "solve", _solve,
        help="time to solve a preset over seeds",
        description="One whole heli train --preset P run per seed of --seeds, one after another, each until its "
        "first good hover (27/27 with max settle <= 1.5x LQR's); frames and whole-process seconds to the first "
        "27/27 and to the good hover, with median, interquartile range and max (run it alone).",
    )  # fmt: skip
    bsolve.add_argument("--preset", choices=config_choices("preset"), default="fast",
                        help="the preset to train (default fast)")  # fmt: skip
    seeds_flags(bsolve, "training seeds, a range A-B or a list A,B,C; a bare N is seed N (default 100-109: seeds "
                "no preset was chosen on)", default=list(range(100, 110)))  # fmt: skip
    bsolve.add_argument("--out", type=output_folder, default="runs/solve", metavar="DIR",
                        help="folder for the runs, one per seed (default runs/solve)")  # fmt: skip
    bsolve.add_argument("--frames", type=positive_int, help="most frames per run (default the preset's)")
    bsolve.add_argument("--eval-workers", type=int, choices=(0, 1),
                        help="heli train's --eval-workers (default heli train's: 1, evaluations beside training)")  # fmt: skip
    bsolve.add_argument("--compile", action=argparse.BooleanOptionalAction,
                        help="heli train's --compile or --no-compile (default the preset's)")  # fmt: skip
    bsolve.add_argument("--busy", action="store_true",
                        help="run one CPU-bound process (a busy loop) beside each run, as another user's job would")  # fmt: skip
    binf = add(
        "inference", _inference,
        help="one policy step in onnxruntime beside torch",
        description="Median time per step (batch 1, one core) of a policy file (sac:PATH) and its ONNX export "
        "(heli export) in interleaved rounds: the bare network and the controller's whole step.",
    )  # fmt: skip
    binf.add_argument("--controller", required=True, metavar="sac:PATH", help="the policy file")
    binf.add_argument("--onnx", required=True, metavar="FILE.onnx", help="its export (heli export --out)")
    return parser


if __name__ == "__main__":
    sys.exit(run_command(build_parser))
