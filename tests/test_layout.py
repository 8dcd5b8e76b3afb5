"""The package layout's promises: the simulator package knows no learning library."""

from __future__ import annotations

import subprocess
import sys


def test_import_heli_mj_loads_no_learning_library() -> None:
    """`import heli_mj` (and its batched environment) leaves torch, tensordict and torchrl unloaded."""
    code = (
        "import sys, heli_mj, heli_mj.batched_env, heli_mj.flight; "
        "heli_mj.load('track').reset(); "
        "print(','.join(m for m in ('torch', 'tensordict', 'torchrl') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"heli_mj imported {out.stdout.strip()}"
    # and the check itself can see such an import:
    code_torch = code.replace("import sys, heli_mj", "import sys, torch, heli_mj")
    out = subprocess.run([sys.executable, "-c", code_torch], capture_output=True, text=True, check=True)
    assert "torch" in out.stdout


def test_eval_lqr_and_record_load_no_torch(tmp_path) -> None:
    """`heli eval --controller lqr` and `heli record` fly without torch: it is imported only where a policy
    is loaded (the CLI names its errors from the torch-free agents.errors)."""
    rrd = tmp_path / "f.rrd"
    code = (
        "import sys; from agents.cli import main; "
        "assert main(['eval', '--controller', 'lqr', '--duration', '0.3', '--no-progress']) == 0; "
        f"assert main(['record', '--controller', 'lqr', '--start', '0,0,1', '--duration', '0.3', '--out', {str(rrd)!r}]) == 0; "
        "print('LOADED:' + ','.join(m for m in ('torch', 'tensordict', 'torchrl') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "LOADED:", out.stdout[-500:]
