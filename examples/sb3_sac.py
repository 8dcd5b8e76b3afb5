"""Stable-Baselines3's SAC on the Gymnasium id `heli_mj/Hover-v0` (needs `gymnasium` and stable-baselines3).

torch uses one thread and the networks are 64 x 64 (as `heli train --preset minute`'s): SB3's default
256 x 256 networks and torch's default of one thread per core make each update several times slower on a
small, busy machine (docs/results.md).

    python examples/sb3_sac.py --timesteps 1000
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch
from stable_baselines3 import SAC

import heli_mj.gym  # noqa: F401  (registers the heli_mj/... ids)


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=1_000, help="learning to hover takes some 10^5")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1; 0: torch's default)"
    )
    parser.add_argument(
        "--net-arch", default="64,64", help="hidden layer sizes (default 64,64; SB3's: 256,256)"
    )
    args = parser.parse_args(argv)

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    net_arch = [int(n) for n in args.net_arch.split(",")]
    env = gym.make("heli_mj/Hover-v0")
    model = SAC(
        "MlpPolicy", env, learning_starts=100, seed=0, device="cpu", policy_kwargs={"net_arch": net_arch}
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    steps_per_s = args.timesteps / (time.perf_counter() - start)
    print(f"{args.timesteps} SAC steps on heli_mj/Hover-v0 at {steps_per_s:.0f} steps/s")
    return steps_per_s


if __name__ == "__main__":
    main()
