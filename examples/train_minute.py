"""Train SAC with the `minute` preset (as `heli train --preset minute`) and fly the result (needs `learning`).

python examples/train_minute.py --out runs/example_minute
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.evaluate import evaluate
from agents.sac.config import preset_config
from agents.sac.train import train


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/example_minute", help="run folder (must not hold a run)")
    parser.add_argument("--frames", type=int, default=None, help="frames to collect (default the preset's)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    cfg = preset_config("minute", frames=args.frames, seed=args.seed)
    summary = train(cfg, args.out, progress=True)
    best = Path(args.out) / "policy_best.pt"  # the best evaluation's policy; the last one before any
    policy = best if best.is_file() else Path(args.out) / "policy_last.pt"
    doc, _ = evaluate(f"sac:{policy}", cfg.task)
    print(f"trained {summary['frames']} frames; the policy hovers from {doc['summary']['success']}/27 starts")
    return doc


if __name__ == "__main__":
    main()
