"""The training presets: each a preset's differences from TrainConfig's defaults (agents.sac.config), plain
data (`heli train --preset NAME`; docs/training.md says what each is for)."""

from __future__ import annotations

from heli_mj.tasks import BENCHMARK_TASK_OPTIONS

PRESETS = {
    # The thesis's table 4.1 and section 4.1.1 (its reward, scaled for learning; random first frames; the
    # policy as built). Its networks (128 x 128, 256 x 256), gamma 0.99, tau 5e-3 and
    # log-std clamps -20 and 1 are fast's too.
    "paper": dict(
        action_mode="gains",
        reward="thesis",
        reward_scale=0.05,
        init_random_frames=5_000,
        init_log_std=None,
        eval_every=10_000,
        batch_size=2048,
        lr=3e-3,
        alpha_schedule="thesis",
        alpha_init=3.0,
        frames=1_000_000,
        utd_ratio=1.0,
        frames_per_batch=1000,
    ),
    # Tuned for a 2-core CPU (docs/training.md): TrainConfig's defaults. The dm_control-style tolerance
    # reward (1 inside 2 cm and 2 deg, long tails outside), a quiet first policy (mean at trim, log-std -1.5),
    # a small initial temperature, lr 1e-3, half an update per frame.
    "fast": dict(),
}
PRESETS["quick"] = dict(PRESETS["fast"], envs=4, frames_per_batch=256, eval_every=4_096, stop_on_success=True)
"""`fast` collecting from 4 batched helicopters, a cheap batched evaluation every 4,096 frames, stopping at the
first 27/27: the first step toward a hover in a minute (docs/training.md), which `minute` reaches."""
CHEAP_UPDATES = dict(
    utd_ratio=1 / 16,
    actor_hidden=(64, 64),
    critic_hidden=(64, 64),
    lr=2e-3,
    gamma=0.97,
    tau=0.02,
    target_entropy=2.0,
)
"""`minute`'s learner, which `flight` shares: one update per 16 frames (the frames are cheap, the updates are
not), 64x64 networks, a shorter horizon (gamma 0.97), faster targets (tau 0.02) and a target entropy of +2
(a wide policy does not learn to chatter: docs/history.md)."""
PRESETS["minute"] = dict(
    PRESETS["fast"],
    **CHEAP_UPDATES,
    envs=32,
    frames_per_batch=2048,
    frames=200_000,
    eval_every=2_048,
    stop_on_success=True,
    compile=True,
)
"""A hover in a minute (docs/training.md): CHEAP_UPDATES on 32 batched helicopters, the 27-start evaluation
every 2,048 frames, stopping at the first 27/27, the SAC loss compiled once per machine (agents.sac.compiled)."""
PRESETS["robust"] = dict(
    PRESETS["fast"],
    envs=16,
    nominal_envs=8,
    frames_per_batch=256,
    task_options=BENCHMARK_TASK_OPTIONS,  # the benchmark's models (heli robust), drawn per episode
    observe_integral=True,
    observe_history=True,
    privileged_critic=True,
    frames=150_000,
    eval_every=8_192,
)
"""`fast` on 16 batched helicopters, 8 with the benchmark's models and 8 nominal (so the policy does not lean
on the servos' filter), the networks seeing the error integral and the command history, the critics also the
hidden state (docs/history.md: what each of these fixed)."""
PRESETS["flight"] = dict(
    PRESETS["robust"],
    tasks=("hover", "hover_wind", "recover", "track"),
    envs=64,
    nominal_envs=40,
    frames_per_batch=4096,
    **CHEAP_UPDATES,
    frames=600_000,
    eval_every=40_960,
)
"""One policy for every task (issue 23, `policies/heli_sac.pt`): `robust`'s observations and models with
`minute`'s learner (CHEAP_UPDATES), on 64 batched helicopters: 24 flying `hover` with the benchmark's models and 10
nominal ones on each of hover, hover_wind, recover and track, every task observing the reference. The target
entropy is +2 (not auto's -4): a policy kept wide has no reason to saturate, so it does not learn the
bang-bang, chattering flight that lower targets give (docs/training.md). Each evaluation flies the four
tasks' 27 starts (108 episodes)."""
