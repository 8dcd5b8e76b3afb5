"""`python -m benchmarks` and `python -m tools.report` from any folder of the clone, not only its root:
torchrl 0.14's wheel installs a stray top-level namespace folder `benchmarks` into site-packages, and
`make setup` puts the clone's root on the venv's sys.path (the Makefile's CLONE_PTH), where our regular
package wins over it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(module: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # as a user's shell has it
    return subprocess.run([sys.executable, "-m", module, "--help"], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip


def test_the_clone_s_command_lines_run_from_another_folder(tmp_path):
    for cwd in (ROOT, ROOT / "docs", tmp_path):
        bench = _run("benchmarks", cwd)
        assert bench.returncode == 0 and "python -m benchmarks" in bench.stdout, (cwd, bench.stderr[-500:])
        report = _run("tools.report", cwd)
        assert report.returncode == 0 and "python -m tools.report" in report.stdout, (
            cwd,
            report.stderr[-500:],
        )


def test_make_setup_writes_the_path_file_the_test_relies_on():
    makefile = (ROOT / "Makefile").read_text()
    name = re.search(r"^CLONE_PTH := (\S+)$", makefile, flags=re.M)[1]
    assert "$(CLONE_PTH)" in makefile and "$(CURDIR)" in makefile
    assert any((Path(p) / name).is_file() for p in sys.path if p), f"{name}: run make setup"
