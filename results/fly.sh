#!/usr/bin/env bash
# Re-fly the shipped controllers' evaluations over seeds 0-9 into results/eval/ and their robustness
# benchmarks, with all their models and each alone, into results/robust/ (gzipped); `python -m tools.report`
# renders the tables of the README and docs/results.md from them. About 25 minutes on one core (the
# factor runs took 22-95 s each here, the oracle's weather the longest).
# Usage: results/fly.sh [OUT_DIR [CONTROLLER...]]   (default results and every controller of the tables;
# set NPY_DISABLE_CPU_FEATURES=X86_V3 for the lowered float path and give another OUT_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results}"
shift $(( $# > 0 ? 1 : 0 ))
mkdir -p "$out/eval" "$out/robust"
heli=.venv/bin/heli
py=.venv/bin/python
seeds=0-9
# The controllers and tasks of the tables (tools/report.py) and the perturbed starts of the claims.
controllers="${*:-$("$py" -c 'from tools.report import CONTROLLERS; print(*CONTROLLERS)')}"
all_tasks=$("$py" -c 'from tools.report import TASKS; print(*TASKS)')
jitter=$("$py" -c 'import json; from agents.claims import JITTER; print(json.dumps(JITTER))')
factors=$("$py" -c 'from heli_mj.tasks import BENCHMARK_FACTORS; print(*BENCHMARK_FACTORS)')
for c in $controllers; do
  spec=$("$py" -c "from agents.names import spec_of; print(spec_of('$c'))")
  for t in $all_tasks; do
    case "$t" in
      hover) args=(--task hover --seed 0) ;;  # the 27 fixed starts: every seed flies the same flights
      hover_jitter) args=(--task hover --seeds "$seeds" --task-options "$jitter") ;;
      *) args=(--task "$t" --seeds "$seeds") ;;
    esac
    "$heli" eval --controller "$spec" "${args[@]}" --no-progress --json "$out/eval/${c}_${t}.json" | tail -n 4
  done
  for f in all $factors; do  # the benchmark (hover's): all its models, then each alone
    name="$c"; [ "$f" = all ] || name="${c}_$f"
    "$heli" robust --controller "$spec" --seeds "$seeds" --factors "$f" --no-progress --json "$out/robust/$name.json" | tail -n 4
    gzip -9 -f "$out/robust/$name.json"
  done
done
