"""Stable-Baselines3's SAC on the Gymnasium id `heli_mj/Hover-v1`, then scored by `heli eval` beside the LQR
(needs `gymnasium` and stable-baselines3).

As `heli train --preset minute` trains: torch on one thread, 64 x 64 networks, and several helicopters
stepped together with one update per vectorised step (16 helicopters: one update per 16 frames, minute's
ratio). SB3's defaults (256 x 256 networks, one helicopter, an update per frame, torch's one thread per core)
run several times fewer steps a second on a small machine (docs/results.md has the measured figures).

    python examples/sb3_sac.py --timesteps 16000 --save sb3_hover.zip

With --save the model is written and scored from the 27 starts by `heli eval --controller
python:examples/sb3_sac.py:controller` (this file's `controller` factory, which loads the model named by
$HELI_SB3_MODEL) and by `heli eval --controller lqr`. Any policy scores this way: a factory env -> a function
observation dict -> action, flown one observation at a time (agents.custom).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env

import heli_mj.gym  # (registers the heli_mj/... ids)

MODEL_VARIABLE = "HELI_SB3_MODEL"
"""The environment variable that names the saved model `controller` loads."""


def controller(env):
    """`heli eval --controller python:examples/sb3_sac.py:controller`: the saved SB3 model as a per-observation
    policy (one observation dict in, one action out) for the environment env (its task's, unused here)."""
    model = SAC.load(os.environ.get(MODEL_VARIABLE, "sb3_hover.zip"), device="cpu")
    return lambda observation: model.predict(heli_mj.gym.flat_observation(observation), deterministic=True)[0]


def score(model_path: Path) -> None:
    """The saved model and the LQR from the 27 starts of hover, each by `heli eval`: its summary line."""
    env = {**os.environ, MODEL_VARIABLE: str(model_path)}
    for spec in (f"python:{Path(__file__).resolve()}:controller", "lqr"):
        r = subprocess.run([sys.executable, "-m", "heli", "eval", "--controller", spec, "--task", "hover"],
                           capture_output=True, text=True, env=env, check=True)  # fmt: skip
        summary = next(line for line in r.stdout.splitlines() if line.startswith("success "))
        print(f"heli eval {'sb3 sac' if spec != 'lqr' else 'lqr'}: {summary.split(';')[0]}")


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
    parser.add_argument(
        "--save", type=Path, metavar="FILE.zip", help="save the model and score it with heli eval"
    )
    args = parser.parse_args(argv)

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    net_arch = [int(n) for n in args.net_arch.split(",")]
    env = make_vec_env("heli_mj/Hover-v1", n_envs=args.envs, seed=0)
    model = SAC("MlpPolicy", env, learning_starts=100, train_freq=1, gradient_steps=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": net_arch})  # fmt: skip
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    steps_per_s = model.num_timesteps / (time.perf_counter() - start)
    print(f"{model.num_timesteps} SAC steps on heli_mj/Hover-v1 at {steps_per_s:.0f} steps/s")
    if args.save:
        model.save(args.save)
        score(args.save)
    return steps_per_s


if __name__ == "__main__":
    main()
