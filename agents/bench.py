"""`heli bench sim`: simulator speed, reference vs host vs bare MuJoCo, measured side by side."""

from __future__ import annotations

import copy
import os
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np

import aero
from aero.state import POSITION_NED
from heli_mj import Physics

CONTROL_STEP_S = 0.03


def _rate(fn: Callable[[], int], min_time_s: float) -> float:
    """Calls per second of fn (which returns how many units it did), over at least min_time_s."""
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < min_time_s:
        done += fn()
    return done / elapsed


def bench_sim(repeats: int = 5, min_time_s: float = 0.5, pin_core: bool = True) -> dict:
    """Steps per second of the RK45 reference, the MuJoCo host, a bare MuJoCo loop and the dm_control env.

    The measurements are interleaved over `repeats` rounds and the medians reported, so that the noise of
    a shared machine hits all of them alike. With pin_core the process runs on one core.
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    x_trim, u_trim = aero.hover_trim()
    x0 = x_trim.copy()
    x0[POSITION_NED] = (1.0, -1.0, 1.0)
    rng = np.random.default_rng(0)
    controls = u_trim + 0.01 * rng.uniform(-1, 1, (64, 4))

    ref_state = {"x": x0.copy(), "k": 0}

    def reference() -> int:
        k = ref_state["k"] = (ref_state["k"] + 1) % 64
        ref_state["x"] = aero.step_reference(ref_state["x"], controls[k], CONTROL_STEP_S)
        if ref_state["k"] == 0:
            ref_state["x"] = x0.copy()
        return 1

    host = Physics.from_scene()
    host.set_state(x0)
    substeps = round(CONTROL_STEP_S / host.model.opt.timestep)

    def hosted() -> int:
        host.set_state(x0)
        for k in range(64):
            host.set_controls(controls[k])
            host.step(substeps)
        return 64 * substeps

    bare = Physics.from_scene()
    m, d = bare.model.ptr, bare.data.ptr

    def bare_loop() -> int:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for _ in range(64 * substeps):
            mujoco.mj_step(m, d)
        return 64 * substeps

    results: dict[str, list[float]] = {
        "rk45_reference_control_steps_per_s": [],
        "host_physics_steps_per_s": [],
        "bare_mujoco_physics_steps_per_s": [],
    }
    env_fn = _env_stepper(controls)
    if env_fn is not None:
        results["env_control_steps_per_s"] = []
    for _ in range(repeats):
        results["rk45_reference_control_steps_per_s"].append(_rate(reference, min_time_s))
        results["host_physics_steps_per_s"].append(_rate(hosted, min_time_s))
        results["bare_mujoco_physics_steps_per_s"].append(_rate(bare_loop, min_time_s))
        if env_fn is not None:
            results["env_control_steps_per_s"].append(_rate(env_fn, min_time_s))
    doc: dict = {key: statistics.median(vals) for key, vals in results.items()}
    doc["host_control_steps_per_s"] = doc["host_physics_steps_per_s"] / substeps
    doc["bare_over_host_per_physics_step"] = (
        doc["bare_mujoco_physics_steps_per_s"] / doc["host_physics_steps_per_s"]
    )
    env_rate = doc.get("env_control_steps_per_s", doc["host_control_steps_per_s"])
    doc["env_over_rk45_per_control_step"] = env_rate / doc["rk45_reference_control_steps_per_s"]
    doc["physics_steps_per_control_step"] = substeps
    doc.update(spread_report(results))
    doc["repeats"] = repeats
    doc["samples"] = results
    return doc


def _env_stepper(controls: np.ndarray) -> Callable[[], int] | None:
    """A function stepping the dm_control `hover` task 64 times, or None where the domain is missing."""
    try:
        import heli_mj

        env = heli_mj.load("hover", task_kwargs={"random": 0})
    except (ImportError, AttributeError):
        return None
    u_trim = aero.hover_trim()[1]
    spans = env.task.action_span_rad
    actions = np.clip((controls - u_trim) / spans, -1, 1)

    def stepper() -> int:
        env.reset()
        for k in range(64):
            env.step(actions[k])
        return 64

    return stepper


def _plain_sac_update(obs_dim: int, act_dim: int, cfg, batch_size: int):
    """A plain-PyTorch SAC update with the same networks, batch and optimiser as the TorchRL one."""
    import torch
    from torch import nn
    from torchrl.modules import MLP

    from agents.policy import build_actor_net

    actor = build_actor_net(obs_dim, act_dim, cfg.actor_hidden)
    critics = nn.ModuleList(
        [MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=list(cfg.critic_hidden),
             activation_class=nn.ReLU) for _ in range(2)]
    )  # fmt: skip
    targets = [copy.deepcopy(c).requires_grad_(False) for c in critics]
    log_alpha = torch.zeros((), requires_grad=True)
    opt_actor = torch.optim.Adam(actor.parameters(), lr=cfg.lr)
    opt_critic = torch.optim.Adam(critics.parameters(), lr=cfg.lr)
    opt_alpha = torch.optim.Adam([log_alpha], lr=cfg.lr)
    target_entropy = -float(act_dim)
    g = torch.Generator().manual_seed(0)
    data = {
        "obs": torch.randn(10_000, obs_dim, generator=g),
        "act": torch.rand(10_000, act_dim, generator=g) * 2 - 1,
        "rew": torch.randn(10_000, 1, generator=g),
        "next_obs": torch.randn(10_000, obs_dim, generator=g),
        "done": torch.zeros(10_000, 1),
    }

    def sample_action(obs):
        loc, log_std = actor(obs).chunk(2, -1)
        std = log_std.clamp(cfg.log_std_min, cfg.log_std_max).exp()
        pre = loc + std * torch.randn_like(loc)
        act = torch.tanh(pre)
        logp = (torch.distributions.Normal(loc, std).log_prob(pre) - torch.log1p(-act.pow(2) + 1e-6)).sum(
            -1, True
        )
        return act, logp

    def update() -> int:
        idx = torch.randint(0, 10_000, (batch_size,))
        obs, act, rew = data["obs"][idx], data["act"][idx], data["rew"][idx]
        next_obs, done = data["next_obs"][idx], data["done"][idx]
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            next_act, next_logp = sample_action(next_obs)
            x = torch.cat([next_obs, next_act], -1)
            q_next = torch.min(targets[0](x), targets[1](x)) - alpha * next_logp
            target = rew + cfg.gamma * (1 - done) * q_next
        x = torch.cat([obs, act], -1)
        critic_loss = sum(((c(x) - target) ** 2).mean() for c in critics)
        opt_critic.zero_grad()
        critic_loss.backward()
        opt_critic.step()
        new_act, logp = sample_action(obs)
        x = torch.cat([obs, new_act], -1)
        actor_loss = (alpha * logp - torch.min(critics[0](x), critics[1](x))).mean()
        opt_actor.zero_grad()
        actor_loss.backward()
        opt_actor.step()
        alpha_loss = -(log_alpha * (logp.detach() + target_entropy)).mean()
        opt_alpha.zero_grad()
        alpha_loss.backward()
        opt_alpha.step()
        with torch.no_grad():
            for c, t in zip(critics, targets, strict=True):
                for p, tp in zip(c.parameters(), t.parameters(), strict=True):
                    tp.lerp_(p, cfg.tau)
        return 1

    return update


BUSY_SPREAD = 1.5
"""A figure whose rounds range (max / min) wider than this was measured on a busy machine."""


def spread_report(samples: dict[str, list[float]]) -> dict:
    """Per figure the (min, max) of its rounds and max / min, and a warning where that exceeds BUSY_SPREAD."""
    doc: dict = {}
    busy = []
    for key, values in samples.items():
        lo, hi = min(values), max(values)
        ratio = hi / lo if lo > 0 else float("inf")
        doc[f"{key}_range"] = [lo, hi]
        doc[f"{key}_spread"] = ratio
        if ratio > BUSY_SPREAD:
            busy.append(f"{key} rounds range {lo:,.0f}-{hi:,.0f} ({ratio:.1f}x)")
    if busy:
        doc["warning"] = (
            "the machine was too busy to trust these figures: "
            + "; ".join(busy)
            + " (rerun with nothing else running)"
        )
    return doc


def bench_train(
    repeats: int = 5, min_time_s: float = 2.0, compile_update: bool = False, threads: int = 1
) -> dict:
    """SAC updates per second: TorchRL's SACLoss update (as `heli train` runs it) beside plain PyTorch.

    Same networks (the `fast` preset's), batch and Adam, `threads` torch threads (the training default);
    medians of interleaved rounds, with each figure's range and a warning when the rounds disagree by more
    than BUSY_SPREAD.
    """
    import torch

    from agents.sac import set_threads

    set_threads(threads)
    from agents.sac import (
        make_agent,
        make_environment,
        make_loss,
        make_optimizer,
        make_replay_buffer,
        make_update,
        preset_config,
    )

    cfg = preset_config("fast")
    env = make_environment(cfg, seed=0)
    actor, qvalue, _ = make_agent(cfg, env)
    loss, target_updater = make_loss(cfg, actor, qvalue)
    optimizer = make_optimizer(cfg, loss)
    rb = make_replay_buffer(cfg)
    rb.extend(env.rollout(2000, break_when_any_done=False).reshape(-1))

    torchrl_update_step = make_update(loss, optimizer, target_updater)
    step = torch.compile(torchrl_update_step) if compile_update else torchrl_update_step

    def torchrl_update() -> int:
        step(rb.sample())
        return 1

    obs_dim = env.observation_spec["observation"].shape[-1]
    plain_update = _plain_sac_update(obs_dim, env.action_spec_unbatched.shape[-1], cfg, cfg.batch_size)
    for _ in range(5):  # warm up (and compile)
        torchrl_update()
        plain_update()
    samples: dict[str, list[float]] = {"torchrl_updates_per_s": [], "plain_torch_updates_per_s": []}
    for _ in range(repeats):
        samples["torchrl_updates_per_s"].append(_rate(torchrl_update, min_time_s))
        samples["plain_torch_updates_per_s"].append(_rate(plain_update, min_time_s))
    doc: dict = {k: statistics.median(v) for k, v in samples.items()}
    doc["ratio"] = doc["torchrl_updates_per_s"] / doc["plain_torch_updates_per_s"]
    doc.update(spread_report(samples))
    doc.update(
        batch_size=cfg.batch_size,
        actor_hidden=list(cfg.actor_hidden),
        critic_hidden=list(cfg.critic_hidden),
        torch_threads=torch.get_num_threads(),
        compiled=compile_update,
        repeats=repeats,
        samples=samples,
    )
    return doc


def bench_batched(
    ns: tuple[int, ...] = (1, 64, 512), repeats: int = 3, min_time_s: float = 0.5, pin_core: bool = True
) -> dict:
    """Helicopter control steps per second (N x batch steps per second) of the batched stack at each N,
    beside the single dm_control env and MuJoCo's own floor, interleaved in the same rounds.

    Per N: `batched_sim_...` is `BatchedHelicopter` alone (aero + MuJoCo, controls set every control step),
    `batched_env_...` the numpy `BatchedEnvironment("hover")` (plus the task rules), `batched_torchrl_env_...`
    the TorchRL `BatchedHelicopterEnv("hover")` (plus TensorDicts), and `bare_mujoco_batched_...` a bare
    `mj_step` loop on the same N-helicopter model with no aero at all (the floor). `single_env_...` is the
    dm_control `hover` env, one helicopter. Every loop resets every 64 control steps. Medians over
    `repeats` rounds; with pin_core the process runs on one core (like bench_sim).

    Returns:
        {key: {N: value}} for the batched keys, the single env's figure, the ratios
        `batched_env_over_single_env` {N: ratio}, and `cost_split_us_per_helicopter_step` at the largest N.
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    steppers = {
        "bare_mujoco_batched_control_steps_per_s": {n: _bare_batched_stepper(n) for n in ns},
        "batched_sim_control_steps_per_s": {n: _batched_sim_stepper(n) for n in ns},
        "batched_env_control_steps_per_s": {n: _batched_env_stepper(n, torchrl=False) for n in ns},
        "batched_torchrl_env_control_steps_per_s": {n: _batched_env_stepper(n, torchrl=True) for n in ns},
    }
    controls, _ = _batched_controls(1)
    single = _env_stepper(controls[:, 0])
    samples = {key: {n: [] for n in ns} for key in steppers}
    single_samples: list[float] = []
    for _ in range(repeats):
        single_samples.append(_rate(single, min_time_s))
        for key, per_n in steppers.items():
            for n, fn in per_n.items():
                samples[key][n].append(_rate(fn, min_time_s))
    doc: dict = {key: {n: statistics.median(v) for n, v in per_n.items()} for key, per_n in samples.items()}
    doc["single_env_control_steps_per_s"] = statistics.median(single_samples)
    doc["batched_env_over_single_env"] = {
        n: v / doc["single_env_control_steps_per_s"]
        for n, v in doc["batched_env_control_steps_per_s"].items()
    }
    n = max(ns)
    us = {key: 1e6 / doc[key][n] for key in steppers}
    doc["cost_split_us_per_helicopter_step"] = {
        "n": n,
        "mujoco": us["bare_mujoco_batched_control_steps_per_s"],
        "aero": us["batched_sim_control_steps_per_s"] - us["bare_mujoco_batched_control_steps_per_s"],
        "task_rules": us["batched_env_control_steps_per_s"] - us["batched_sim_control_steps_per_s"],
        "torchrl": us["batched_torchrl_env_control_steps_per_s"] - us["batched_env_control_steps_per_s"],
    }
    return doc


def bench_eval(task: str = "hover", repeats: int = 3) -> dict:
    """Wall-clock [s] of the 27-start `heli eval --controller lqr`, batched vs sequential, interleaved."""
    from agents.evaluate import evaluate

    times: dict[str, list[float]] = {"eval_batched_s": [], "eval_sequential_s": []}
    for _ in range(repeats):
        for key, batched in (("eval_batched_s", True), ("eval_sequential_s", False)):
            start = time.perf_counter()
            evaluate("lqr", task, progress=False, batched=batched)
            times[key].append(time.perf_counter() - start)
    doc: dict = {key: statistics.median(v) for key, v in times.items()}
    doc["eval_sequential_over_batched"] = doc["eval_sequential_s"] / doc["eval_batched_s"]
    return doc


def _batched_controls(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(64, n, 4) controls near the hover trim [rad] and the (n, 16) start states (offset (1, -1, 1) m)."""
    x_trim, u_trim = aero.hover_trim()
    x0 = np.tile(x_trim, (n, 1))
    x0[:, POSITION_NED] = (1.0, -1.0, 1.0)
    return u_trim + 0.01 * np.random.default_rng(0).uniform(-1, 1, (64, n, 4)), x0


def _bare_batched_stepper(n: int) -> Callable[[], int]:
    """A function running bare mj_step on the n-helicopter model (no aero) for 64 control steps."""
    from heli_mj.batched import BatchedHelicopter

    heli = BatchedHelicopter(n)
    m, d = heli.model, heli.data
    substeps = round(CONTROL_STEP_S / heli.timestep)

    def stepper() -> int:
        mujoco.mj_resetData(m, d)
        for _ in range(64 * substeps):
            mujoco.mj_step(m, d)
        return 64 * n

    return stepper


def _batched_sim_stepper(n: int) -> Callable[[], int]:
    """A function flying n batched helicopters 64 control steps; returns the helicopter control steps done."""
    from heli_mj.batched import BatchedHelicopter

    controls, x0 = _batched_controls(n)
    heli = BatchedHelicopter(n)
    substeps = round(CONTROL_STEP_S / heli.timestep)

    def stepper() -> int:
        heli.set_state(None, x0)
        for k in range(64):
            heli.set_controls(controls[k])
            heli.step(substeps)
        return 64 * n

    return stepper


def _batched_env_stepper(n: int, torchrl: bool) -> Callable[[], int]:
    """A function stepping the batched `hover` env of n envs 64 times (numpy or TorchRL); returns n * 64."""
    from heli_mj.batched_env import BatchedEnvironment
    from heli_mj.rules import ACTION_SPAN_RAD

    controls, _ = _batched_controls(n)
    benv = BatchedEnvironment("hover", seeds=0, n=n)
    actions = np.clip((controls - benv.u_trim) / ACTION_SPAN_RAD, -1, 1)
    if not torchrl:

        def stepper() -> int:
            benv.reset()
            for k in range(64):
                benv.step(actions[k])
            return 64 * n

        return stepper
    import torch

    from agents.torchrl_env import BatchedHelicopterEnv

    env = BatchedHelicopterEnv("hover", seeds=0, n=n)
    torch_actions = torch.from_numpy(actions)

    def torch_stepper() -> int:
        td = env.reset()
        for k in range(64):
            td["action"] = torch_actions[k]
            env.step(td)
        return 64 * n

    return torch_stepper
