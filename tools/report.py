"""`python -m tools.report [--check | --compare DIR]`: the result tables of the README and docs/results.md,
rendered from the JSONs in `results/` (the evaluations here, the benchmarks' speed in tools/bench_tables.py).

It writes each table between its markers (`<!-- report:NAME -->` and `<!-- /report -->`) in the clone's
README and docs/results.md; `--check` (and tests/test_report.py) fails where a table differs from what its
JSONs say. `make results` re-flies the JSONs (`results/fly.sh`). A clone's tool, not in the wheel: it reads
and writes the clone's documents.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import re
import sys
from pathlib import Path
from typing import NamedTuple

from agents.evaluate import cell
from agents.metrics import SUCCESS_RADIUS_M, SUCCESS_YAW_DEG, many_summary
from agents.names import BUILT_IN
from heli.args import Parser
from heli.cli import run_command
from heli_mj.tasks import BENCHMARK_FACTORS
from tools import bench_tables

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
"""The evaluation JSONs: `eval/CONTROLLER_TASK.json` (`heli eval`), `robust/CONTROLLER.json.gz` (`heli
robust`, gzipped)."""
CONTROLLERS = ("lqr", "lqi", "lqr_oracle", "heli_sac", "hover_sac", "hover_sac_robust", "hover_sac_gains")
"""The shipped controllers, in the tables' order (a policy by its file name in policies/, without .pt)."""
TASKS = ("hover", "hover_jitter", "hover_wind", "recover", "track")
"""The evaluations of each controller (file-name suffixes of results/eval/)."""
TASK_TITLES = {"hover": "hover", "hover_jitter": "hover, perturbed starts", "hover_wind": "hover_wind",
               "recover": "recover", "track": "track"}  # fmt: skip
DOCUMENTS = ("README.md", "docs/results.md")
"""The files whose tables this writes."""
_BLOCK = re.compile(r"(<!-- report:(\w+) -->\n)(.*?)(<!-- /report -->)", re.S)


def _name(controller: str) -> str:
    return controller if controller in BUILT_IN else f"`{controller}.pt`"


def _read(path: Path) -> tuple[bytes, bool] | None:
    """The bytes of an evaluation JSON, or of its gzipped copy (path + ".gz"), and whether they are gzipped;
    None if neither exists."""
    for candidate, packed in ((path, False), (path.with_name(path.name + ".gz"), True)):
        if candidate.is_file():
            return candidate.read_bytes(), packed
    return None


def _decode(data: bytes, packed: bool) -> dict:
    return json.loads(gzip.decompress(data) if packed else data)


def _load(path: Path) -> dict | None:
    """An evaluation JSON, or its gzipped copy (path + ".gz"); None if neither exists."""
    found = _read(path)
    return None if found is None else _decode(*found)


def _seeds(doc: dict) -> str:
    seeds = doc.get("seeds", [doc.get("seed")])
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


class _Evaluation(NamedTuple):
    summary: dict  # agents.metrics.many_summary of its episodes
    seeds: str  # as the tables write them


_SUMMARIES: dict[bytes, _Evaluation] = {}
"""Each evaluation file's summary by the BLAKE2 digest of its bytes: summarised once per content in a
process (every table and document reads the same files, the robustness JSONs are large, and hashing a file
costs a fraction of decoding it)."""


def _evaluation(path: Path) -> _Evaluation | None:
    """The summary and seeds of an evaluation JSON (or its gzipped copy), None if neither exists."""
    found = _read(path)
    if found is None:
        return None
    key = hashlib.blake2b(found[0]).digest()
    if key not in _SUMMARIES:
        doc = _decode(*found)
        _SUMMARIES[key] = _Evaluation(many_summary(doc["episodes"]), _seeds(doc))
    return _SUMMARIES[key]


def _rate(ev: _Evaluation | None) -> str:
    if ev is None:
        return "-"
    return f"{100 * ev.summary['success_rate']:.1f} %"


def headline(results: Path = RESULTS) -> str:
    """One row per shipped controller: its success rate on each task and on the robustness benchmark."""
    head = "| controller | " + " | ".join(TASK_TITLES[t] for t in TASKS) + " | benchmark |"
    lines = [head, "|---" * (len(TASKS) + 2) + "|"]
    for c in CONTROLLERS:
        cells = [_rate(_evaluation(results / "eval" / f"{c}_{t}.json")) for t in TASKS]
        cells.append(_rate(_evaluation(results / "robust" / f"{c}.json")))
        lines.append(f"| {_name(c)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _row(name: str, task: str, ev: _Evaluation) -> str:
    s = ev.summary
    ci = s["success_rate_ci95"]
    worst = "-"
    if s["worst_window_position_error_m"] is not None:
        worst = f"{s['worst_window_position_error_m']:.4f}, {s['worst_window_yaw_error_deg']:.1f}"
    return (
        f"| {name} | {task} | {ev.seeds} | {s['success']}/{s['total']} ({100 * s['success_rate']:.1f} %) "
        f"| {100 * ci[0]:.1f}-{100 * ci[1]:.1f} % | {cell(s['max_settle_time_s'], '.2f')} "
        f"| {cell(s['median_settle_time_s'], '.2f')} | {cell(s['p90_final_position_error_m'], '.3f')} | {worst} "
        f"| {cell(s['max_yaw_error_deg'], '.1f')} | {cell(s['mean_chatter'], '.4f')} |"
    )


_HEADER = (
    "| controller | task | seeds | success | 95 % interval | max settle s | median settle s | p90 final error m "
    f"| worst success (m of {SUCCESS_RADIUS_M:g}, deg of {SUCCESS_YAW_DEG:g}) | max yaw deg | mean chatter rad/step |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def evaluations(results: Path = RESULTS) -> str:
    """Every controller on every task it was flown on, and on the benchmark: one row each, with the
    interval, settle times, final error and the worst successful margin."""
    lines = [_HEADER]
    for c in CONTROLLERS:
        for t in TASKS:
            ev = _evaluation(results / "eval" / f"{c}_{t}.json")
            if ev is not None:
                lines.append(_row(_name(c), TASK_TITLES[t], ev))
        ev = _evaluation(results / "robust" / f"{c}.json")
        if ev is not None:
            lines.append(_row(_name(c), "benchmark (`heli robust`)", ev))
    return "\n".join(lines)


def _rate_ci(ev: _Evaluation | None) -> str:
    if ev is None:
        return "-"
    lo, hi = ev.summary["success_rate_ci95"]
    return f"{100 * ev.summary['success_rate']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def factors(results: Path = RESULTS) -> str:
    """The benchmark with all its models and with each alone (`heli robust --factors F`), per controller:
    success rate and 95 % interval (results/robust/C.json.gz, C_FACTOR.json.gz)."""
    names = ("all", *BENCHMARK_FACTORS)
    lines = ["| controller | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for c in CONTROLLERS:
        cells = [
            _rate_ci(_evaluation(results / "robust" / (f"{c}.json" if f == "all" else f"{c}_{f}.json")))
            for f in names
        ]
        if any(cell != "-" for cell in cells):
            lines.append(f"| {_name(c)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


TABLES = {"headline": headline, "evaluations": evaluations, "factors": factors, **bench_tables.TABLES}
"""Marker name -> the function rendering its table."""


def rendered(text: str, results: Path = RESULTS) -> str:
    """text with every marked table replaced by its rendering."""

    def replace(m: re.Match) -> str:
        if m.group(2) not in TABLES:
            raise ValueError(f"unknown report table {m.group(2)!r}; the tables are {', '.join(TABLES)}")
        return f"{m.group(1)}{TABLES[m.group(2)](results)}\n{m.group(4)}"

    return _BLOCK.sub(replace, text)


def stale(root: Path = ROOT, results: Path = RESULTS) -> list[str]:
    """The documents whose tables differ from their JSONs."""
    return [d for d in DOCUMENTS if (root / d).read_text() != rendered((root / d).read_text(), results)]


def write(root: Path = ROOT, results: Path = RESULTS) -> list[str]:
    """Rewrite every marked table; the documents that changed."""
    from heli_mj.files import write_atomic

    changed = stale(root, results)
    for d in changed:
        write_atomic(root / d, rendered((root / d).read_text(), results).encode())
    return changed


def _relative_difference(a: dict, b: dict) -> float:
    """The largest relative difference between the float figures two episodes share."""
    worst = 0.0
    for key, value in a.items():
        other = b.get(key)
        if isinstance(value, float) and isinstance(other, float) and abs(value) > 1e-9:
            worst = max(worst, abs(value - other) / abs(value))
    return worst


def compare(other: Path, results: Path = RESULTS) -> list[dict]:
    """Every JSON of `results` beside its namesake in `other` (a `results/fly.sh OTHER` run, e.g. on another
    float path), episode by episode: successes in each, episodes whose outcome (success, crash) differs, and
    the largest relative difference of a figure. A JSON missing from `other` has `missing`."""
    rows = []
    for path in sorted([*(results / "eval").glob("*.json"), *(results / "robust").glob("*.json.gz")]):
        relative = path.relative_to(results)
        name = str(relative).removesuffix(".gz")
        mine, theirs = _load(results / name), _load(other / name)
        if theirs is None:
            rows.append({"file": name, "missing": True})
            continue
        pairs = list(zip(mine["episodes"], theirs["episodes"], strict=True))
        rows.append({
            "file": name,
            "success": (sum(a["success"] for a, _ in pairs), sum(b["success"] for _, b in pairs), len(pairs)),
            "outcomes_differ": sum(a["success"] != b["success"] or a["crashed"] != b["crashed"] for a, b in pairs),
            "max_relative_difference": max((_relative_difference(a, b) for a, b in pairs), default=0.0),
        })  # fmt: skip
    return rows


def format_comparison(rows: list[dict], other: Path) -> str:
    """The comparison as a table, one row per JSON."""
    lines = [f"{'file':<42} {'results/':>11} {str(other)[-11:]:>11} {'differ':>6} {'max rel':>8}"]
    for r in rows:
        if r.get("missing"):
            lines.append(f"{r['file']:<42} missing in {other}")
            continue
        a, b, n = r["success"]
        lines.append(
            f"{r['file']:<42} {f'{a}/{n}':>11} {f'{b}/{n}':>11} {r['outcomes_differ']:>6} "
            f"{r['max_relative_difference']:>8.1e}"
        )
    return "\n".join(lines)


PROG = "python -m tools.report"


def existing_dir(text: str) -> Path:
    """A folder that exists (argparse type)."""
    try:
        found = Path(text).is_dir()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        found = False
    if not found:
        raise argparse.ArgumentTypeError(f"no folder {text!r}")
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m tools.report`."""
    parser = Parser(
        prog=PROG,
        description="Render the tables between the <!-- report:NAME --> markers of README.md and docs/results.md "
        "from the JSONs in results/ (make results re-flies the evaluations).",
    )
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 where a table differs from its JSONs")  # fmt: skip
    parser.add_argument("--compare", metavar="DIR", type=existing_dir,
                        help="write nothing; compare results/ episode by episode with DIR, a results/fly.sh DIR "
                        "run (another CPU, NPY_DISABLE_CPU_FEATURES=X86_V3): successes, outcomes that differ, "
                        "largest relative difference of a figure")  # fmt: skip
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Write the tables (or check them, or compare results/ with another run of the evaluations)."""
    if args.compare:
        print(format_comparison(compare(args.compare), args.compare))
        return 0
    if args.check:
        stale_documents = stale()
        for name in stale_documents:
            print(f"{name}: its tables differ from results/ (run {PROG})")
        return 1 if stale_documents else 0
    changed = write()
    print("\n".join(f"wrote {name}" for name in changed) or "every table is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(run_command(build_parser))
