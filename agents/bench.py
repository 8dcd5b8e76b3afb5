"""`heli bench sim`: simulator speed, reference vs host vs bare MuJoCo, measured side by side."""

from __future__ import annotations

import copy
import os
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np
from tqdm import tqdm

import aero
from heli_mj import Physics

CONTROL_STEP_S = 0.03


def _rate(fn: Callable[[], int], min_time_s: float) -> float:
    """Calls per second of fn (which returns how many units it did), over at least min_time_s."""
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < min_time_s:
        done += fn()
    return done / elapsed


def bench_sim(
    repeats: int = 5, min_time_s: float = 0.5, pin_core: bool = True, progress: bool = False
) -> dict:
    """Steps per second of the RK45 reference, the MuJoCo host, a bare MuJoCo loop and the dm_control env.

    The measurements are interleaved over `repeats` rounds and the medians reported, so that the noise of
    a shared machine hits all of them alike. With pin_core the process runs on one core; progress shows a
    bar (tqdm, stderr) over the rounds.
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    x_trim, u_trim = aero.hover_trim()
    x0 = x_trim.copy()
    x0[9:12] = (1.0, -1.0, 1.0)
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
    for _ in tqdm(range(repeats), desc="bench sim", unit="round", disable=not progress, leave=False):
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


def bench_train(
    repeats: int = 5, min_time_s: float = 2.0, compile_update: bool = False, progress: bool = False
) -> dict:
    """SAC updates per second: TorchRL's SACLoss update (as `heli train` runs it) beside plain PyTorch.

    Same networks (the `fast` preset's), batch and Adam; medians of interleaved rounds (progress: a bar over
    them, tqdm on stderr).
    """
    import torch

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
    for _ in tqdm(range(repeats), desc="bench train", unit="round", disable=not progress, leave=False):
        samples["torchrl_updates_per_s"].append(_rate(torchrl_update, min_time_s))
        samples["plain_torch_updates_per_s"].append(_rate(plain_update, min_time_s))
    doc: dict = {k: statistics.median(v) for k, v in samples.items()}
    doc["ratio"] = doc["torchrl_updates_per_s"] / doc["plain_torch_updates_per_s"]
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
    ns: tuple[int, ...] = (1, 64, 512),
    repeats: int = 3,
    min_time_s: float = 0.5,
    pin_core: bool = True,
    progress: bool = False,
) -> dict:
    """Helicopter control steps per second (N x batch steps per second) of the batched simulator at each N.

    `batched_control_steps_per_s`: `heli_mj.batched.BatchedHelicopter` alone, controls set every control
    step (0.03 s = 10 physics steps of 3 ms), from a 16-state set every 64 control steps (as bench_sim's
    host loop). `batched_env_control_steps_per_s`: the TorchRL `BatchedHoverEnv("hover")`, `env.step` with
    the same controls as actions, reset every 64 steps. Interleaved over `repeats` rounds, medians reported;
    with pin_core the process runs on one core (like bench_sim); progress shows a bar over the rounds.

    Returns:
        {"batched_control_steps_per_s": {N: value}, "batched_env_control_steps_per_s": {N: value}}.
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    sim = {n: _batched_sim_stepper(n) for n in ns}
    env = {n: _batched_env_stepper(n) for n in ns}
    samples: dict[str, dict[int, list[float]]] = {
        "batched_control_steps_per_s": {n: [] for n in ns},
        "batched_env_control_steps_per_s": {n: [] for n in ns},
    }
    for _ in tqdm(range(repeats), desc="bench batched", unit="round", disable=not progress, leave=False):
        for n in ns:
            samples["batched_control_steps_per_s"][n].append(_rate(sim[n], min_time_s))
            samples["batched_env_control_steps_per_s"][n].append(_rate(env[n], min_time_s))
    return {key: {n: statistics.median(v) for n, v in per_n.items()} for key, per_n in samples.items()}


def _batched_controls(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(64, n, 4) controls near the hover trim [rad] and the (n, 16) start states (offset (1, -1, 1) m)."""
    x_trim, u_trim = aero.hover_trim()
    x0 = np.tile(x_trim, (n, 1))
    x0[:, 9:12] = (1.0, -1.0, 1.0)
    return u_trim + 0.01 * np.random.default_rng(0).uniform(-1, 1, (64, n, 4)), x0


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


def _batched_env_stepper(n: int) -> Callable[[], int]:
    """A function stepping `BatchedHoverEnv("hover")` of n envs 64 times; returns n * 64."""
    import torch

    from heli_mj.batched import BatchedHoverEnv

    controls, _ = _batched_controls(n)
    env = BatchedHoverEnv("hover", seeds=0, n=n)
    actions = torch.from_numpy(np.clip((controls - env.u_trim) / env.action_span_rad, -1, 1))

    def stepper() -> int:
        td = env.reset()
        for k in range(64):
            td["action"] = actions[k]
            env.step(td)
        return 64 * n

    return stepper
