"""N helicopters in one MuJoCo model: the 27 starts of `hover` flown by the LQR in one batch (numpy only).

python examples/batched.py --task hover_wind
"""

from __future__ import annotations

import argparse

import heli_mj
from agents.controllers import make_controller
from agents.metrics import episode_metrics
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import fly_batched
from heli_mj.starts import START_POINTS_NED


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="hover", choices=heli_mj.TASKS)
    parser.add_argument("--duration", type=float, default=None, help="episode length, s (default the task's)")
    args = parser.parse_args(argv)

    env = BatchedEnvironment(args.task, seeds=0, n=len(START_POINTS_NED), start=START_POINTS_NED,
                             time_limit=args.duration)  # fmt: skip
    controller = make_controller("lqr", env)  # act() takes the batch of observations
    flights = fly_batched(env, controller.act)
    successes = sum(episode_metrics(flight)["success"] for flight in flights)
    print(f"lqr on {args.task}: {successes}/{env.n} starts in one batch of {env.n} helicopters")
    return successes


if __name__ == "__main__":
    main()
