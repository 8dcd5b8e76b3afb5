"""The `helicopter` domain as dm_control sees it: load a task from the suite and step it with random actions.

python examples/load_suite.py --task hover_wind --steps 100
"""

from __future__ import annotations

import argparse

import numpy as np
from dm_control import suite

import heli_mj  # registers the domain "helicopter" with dm_control's suite


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="hover", choices=heli_mj.TASKS)
    parser.add_argument("--steps", type=int, default=100, help="control steps of 0.03 s")
    args = parser.parse_args(argv)

    env = suite.load("helicopter", args.task, task_kwargs={"random": 0})
    spec = env.action_spec()
    rng = np.random.default_rng(0)
    time_step, total = env.reset(), 0.0
    print("observation:", {name: value.shape for name, value in time_step.observation.items()})
    for _ in range(args.steps):
        action = 0.1 * rng.uniform(spec.minimum, spec.maximum)  # small random inputs about the trim
        time_step = env.step(action)
        total += time_step.reward
        if time_step.last():
            time_step = env.reset()
    print(f"{args.steps} steps of helicopter/{args.task}: return {total:.2f}")
    return total


if __name__ == "__main__":
    main()
