"""`heli demo`: the README's main job: the best controller available, scored from the 27 starts."""

from __future__ import annotations

from pathlib import Path

from agents.evaluate import evaluate, format_table
from agents.io import write_json

SHIPPED_POLICY = Path(__file__).resolve().parents[1] / "policies" / "hover_sac.pt"
"""The trained policy that ships with the project (see policies/README.md)."""


def best_controller() -> str:
    """The shipped SAC policy if there is one, else LQR."""
    return f"sac:{SHIPPED_POLICY}" if SHIPPED_POLICY.is_file() else "lqr"


def main(out_dir: str = "runs/demo") -> int:
    controller = best_controller()
    out = Path(out_dir)
    for task in ("hover", "hover_wind"):
        doc, _ = evaluate(controller, task)
        print(format_table(doc))
        print()
        path = out / f"eval_{task}.json"
        write_json(path, doc)
        print(f"wrote {path}\n")
    return 0
