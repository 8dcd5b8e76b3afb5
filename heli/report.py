"""`heli report`: the result tables of the README and docs/results.md from results/ (agents.report)."""

from __future__ import annotations

import argparse


def add_parser(add) -> None:
    """Declare `heli report` with add(name, **kwargs), the parent parser's subparser factory."""
    rep = add(
        "report",
        help="write the result tables of the README and docs/results.md from results/",
        description="Render the tables between the <!-- report:NAME --> markers of README.md and docs/results.md "
        "from the evaluation JSONs in results/ (make results re-flies them).",
    )
    rep.add_argument("--check", action="store_true",
                     help="write nothing; exit 1 where a table differs from its JSONs")  # fmt: skip
    rep.add_argument("--compare", metavar="DIR", type=existing_dir,
                     help="write nothing; compare results/ episode by episode with DIR, a results/fly.sh DIR run "
                     "(another CPU, NPY_DISABLE_CPU_FEATURES=X86_V3): successes, outcomes that differ, largest "
                     "relative difference of a figure")  # fmt: skip
    rep.set_defaults(func=run)


def existing_dir(text: str):
    from pathlib import Path

    try:
        found = Path(text).is_dir()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        found = False
    if not found:
        raise argparse.ArgumentTypeError(f"no folder {text!r}")
    return Path(text)


def run(args: argparse.Namespace) -> int:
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
