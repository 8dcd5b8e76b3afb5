"""A plain-PyTorch SAC update: the reference `python -m benchmarks train` measures TorchRL's update against.

The same networks (agents.sac.policy.build_actor_net, TorchRL's MLP critics), batch, fused Adam optimisers (agents.sac.sac.adam), automatic
temperature and Polyak targets as the update `heli train` runs (agents.sac.sac.make_update), written as
CleanRL-style PyTorch on a fixed random batch source.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch
from torch import nn
from torchrl.modules import MLP

from agents.sac.config import TrainConfig
from agents.sac.policy import build_actor_net
from agents.sac.sac import adam


def plain_sac_update(obs_dim: int, act_dim: int, cfg: TrainConfig, batch_size: int) -> Callable[[], int]:
    """A plain-PyTorch SAC update with the same networks, batch and optimiser as the TorchRL one.

    Args:
        obs_dim: observation size. act_dim: action size. cfg: the sizes, lr, gamma, tau and log-std bounds.
        batch_size: samples per update.

    Returns:
        A function doing one update per call (returns 1, as benchmarks.timing.rate wants).
    """
    actor = build_actor_net(obs_dim, act_dim, cfg.actor_hidden)
    critics = nn.ModuleList(
        [MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=list(cfg.critic_hidden),
             activation_class=nn.ReLU) for _ in range(2)]
    )  # fmt: skip
    targets = [copy.deepcopy(c).requires_grad_(False) for c in critics]
    target_params = [p for t in targets for p in t.parameters()]
    critic_params = [p for c in critics for p in c.parameters()]
    log_alpha = torch.zeros((), requires_grad=True)
    opt_actor = adam(actor.parameters(), cfg.lr)
    opt_critic = adam(critics.parameters(), cfg.lr)
    opt_alpha = adam([log_alpha], cfg.lr)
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
            torch._foreach_lerp_(target_params, critic_params, cfg.tau)
        return 1

    return update
