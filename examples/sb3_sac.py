"""Stable-Baselines3's SAC on the Gymnasium id `heli_mj/Hover-v0` (needs `gymnasium` and stable-baselines3).

As `heli train --preset minute` trains: torch on one thread, 64 x 64 networks, and several helicopters
stepped together with one update per vectorised step (16 helicopters: one update per 16 frames, minute's
ratio). SB3's defaults (256 x 256 networks, one helicopter, an update per frame, torch's one thread per core)
run some 10-20x fewer steps a second on a small machine (docs/results.md).

    python examples/sb3_sac.py --timesteps 16000
"""

from __future__ import annotations

import argparse
import time

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env

import heli_mj.gym  # noqa: F401  (registers the heli_mj/... ids)


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=16_000, help="learning to hover takes some 10^5")
    parser.add_argument(
        "--envs", type=int, default=16, help="helicopters stepped together, one update per step (default 16)"
    )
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
    env = make_vec_env("heli_mj/Hover-v0", n_envs=args.envs, seed=0)
    model = SAC("MlpPolicy", env, learning_starts=100, train_freq=1, gradient_steps=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": net_arch})  # fmt: skip
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    steps_per_s = model.num_timesteps / (time.perf_counter() - start)
    print(f"{model.num_timesteps} SAC steps on heli_mj/Hover-v0 at {steps_per_s:.0f} steps/s")
    return steps_per_s


if __name__ == "__main__":
    main()
