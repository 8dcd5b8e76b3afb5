"""Fly the LQR from one start on a task and print how it went (the core install: no torch).

python examples/fly_lqr.py --task hover --start 1,-1,1
"""

from __future__ import annotations

import argparse

import numpy as np

import heli_mj
from agents.controllers import make_controller
from agents.metrics import episode_metrics
from heli_mj.flight import fly


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="hover", choices=heli_mj.TASKS)
    parser.add_argument("--start", default="0,0,1", help="NED start offset from the set-point, m (x,y,z)")
    parser.add_argument("--duration", type=float, default=None, help="episode length, s (default the task's)")
    args = parser.parse_args(argv)

    start = np.array([float(v) for v in args.start.split(",")])
    env = heli_mj.load(
        args.task,
        task_kwargs={"start": start, "random": 0},
        environment_kwargs=None if args.duration is None else {"time_limit": args.duration},
    )
    controller = make_controller("lqr", env)  # or "sac:hover_sac" with the `learning` extra
    metrics = episode_metrics(fly(env, controller.act))
    settle = metrics["settle_time_s"]
    print(
        f"lqr on {args.task} from {args.start}: success {metrics['success']}, "
        f"final error {metrics['final_position_error_m']:.3f} m, "
        f"settle time {'-' if settle is None else f'{settle:.2f}'} s"
    )
    return metrics


if __name__ == "__main__":
    main()
