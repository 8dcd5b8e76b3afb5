"""Saved SAC policies: a small file holding the deterministic actor, loaded without executing code.

Format (torch.save of plain containers and tensors, read back with `torch.load(weights_only=True)`):
    {"format": POLICY_FORMAT, "config": {...}, "actor": state_dict of the MLP}
The config names the task, action mode, observation keys (in order), observation scale and the MLP sizes.
The actor MLP maps the scaled, concatenated observation to (loc, scale) of a TanhNormal; the policy's
action is tanh(loc), the mode TorchRL's SAC uses for deterministic evaluation.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from agents.errors import CheckpointError
from agents.observation import flatten_observation
from heli_mj.files import write_atomic

POLICY_FORMAT = "heli-mj-policy/1"


def build_actor_net(obs_dim: int, action_dim: int, hidden: tuple[int, ...]) -> torch.nn.Sequential:
    """The actor MLP: obs_dim -> hidden (ReLU) -> 2 * action_dim (loc and scale parameters).

    Plain torch layers, so that flying a policy imports no TorchRL (2 s); the same layers, names and
    initialisation as TorchRL's `MLP(num_cells=hidden, activation_class=ReLU)`, which built it in version 0.1.0's
    first policies (a test holds them equal), so older policy files load and a seed trains as before."""
    layers: list[torch.nn.Module] = []
    for size in hidden:
        layers += [torch.nn.Linear(obs_dim, size), torch.nn.ReLU()]
        obs_dim = size
    return torch.nn.Sequential(*layers, torch.nn.Linear(obs_dim, 2 * action_dim))


def save_policy(path: str | Path, actor_net: torch.nn.Module, config: dict) -> None:
    """Write a policy file atomically."""
    buf = io.BytesIO()
    state = {k: v.detach().cpu().clone() for k, v in actor_net.state_dict().items()}
    torch.save({"format": POLICY_FORMAT, "config": config, "actor": state}, buf)
    write_atomic(path, buf.getvalue())


def read_checkpoint(path: str | Path) -> dict:
    """torch.load(weights_only=True) with one-line errors for a missing or corrupt file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(
            f"cannot read checkpoint {path}: corrupt, truncated or not a torch file ({type(e).__name__})"
        ) from None


@dataclass
class SACPolicy:
    """A deterministic SAC actor for a `helicopter` environment: observation in, action out. action_mode,
    action_size and observation_size are what it was trained for (agents.controllers checks them against a
    task)."""

    net: torch.nn.Module
    keys: list[str]
    scale: np.ndarray
    name: str = "sac"
    action_mode: str | None = None
    action_size: int = 0
    observation_size: int = 0
    batched: ClassVar[bool] = True  # act takes a batch along leading axes (agents.custom.takes_batches)
    airframe: dict | None = None  # {"name", "digest"} of the base airframe trained on (None: the default)

    @torch.no_grad()
    def act(self, observation: dict) -> np.ndarray:
        """The action tanh(loc) for one observation dict or a batch along leading axes."""
        obs = flatten_observation(observation, self.keys, self.scale)
        out = self.net(torch.as_tensor(obs, dtype=torch.float32))
        loc = out[..., : out.shape[-1] // 2]
        return torch.tanh(loc).numpy().astype(float)


def _policy_net(path: str | Path, doc: dict) -> tuple[torch.nn.Module, dict]:
    """The actor MLP of a policy document and its checked config.

    Raises:
        CheckpointError: a config of the wrong shape, weights that do not fit it, or non-finite weights.
    """
    cfg = doc.get("config")
    try:
        if not isinstance(cfg, dict):
            raise TypeError("config is not a mapping")
        obs_dim, action_dim = int(cfg["obs_dim"]), int(cfg["action_dim"])
        hidden = tuple(int(n) for n in cfg["hidden"])
        keys = [str(k) for k in cfg["obs_keys"]]
        scale = np.asarray(cfg["obs_scale"], dtype=float)
        if min(obs_dim, action_dim, *hidden) < 1 or not keys:
            raise ValueError("sizes must be positive and obs_keys not empty")
        if scale.shape != (obs_dim,) or not np.all(np.isfinite(scale)) or np.any(scale == 0):
            raise ValueError(f"obs_scale must be {obs_dim} finite non-zero numbers")
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: malformed policy config ({type(e).__name__}: {e})") from None
    with torch.device("meta"):  # the shapes the config asks for, with no memory behind them
        wanted = {
            k: tuple(t.shape) for k, t in build_actor_net(obs_dim, action_dim, hidden).state_dict().items()
        }
    weights = doc.get("actor")
    found = (
        {k: tuple(getattr(t, "shape", ())) for k, t in weights.items()} if isinstance(weights, dict) else {}
    )
    if found != wanted:  # checked before the net is built: a config naming huge layers allocates nothing
        raise CheckpointError(
            f"{path}: policy does not match its config (layers {hidden}): its weights have other names or shapes"
        )
    net = build_actor_net(obs_dim, action_dim, hidden)
    try:
        net.load_state_dict(doc["actor"])
    except (KeyError, RuntimeError, TypeError, AttributeError) as e:
        raise CheckpointError(f"{path}: policy does not match its config: {str(e).splitlines()[0]}") from None
    bad = [name for name, t in net.state_dict().items() if not torch.isfinite(t).all()]
    if bad:
        raise CheckpointError(f"{path}: policy has non-finite weights (NaN or inf) in {', '.join(bad)}")
    return net.eval(), {**cfg, "obs_keys": keys, "obs_scale": scale}


def load_policy(path: str | Path) -> SACPolicy:
    """Read a policy file once and build its actor (agents.controllers.open_controller fits it to a task).

    Raises:
        CheckpointError: missing, corrupt, or not a policy file; a malformed config, weights that do not
            fit it or are not finite.
    """
    doc = read_checkpoint(path)
    if not isinstance(doc, dict) or doc.get("format") != POLICY_FORMAT:
        raise CheckpointError(f"{path} is not a heli-mj policy file (expected format {POLICY_FORMAT})")
    net, cfg = _policy_net(path, doc)
    return SACPolicy(net, cfg["obs_keys"], cfg["obs_scale"], name=f"sac:{path}", action_mode=cfg.get("action_mode"),
                     action_size=int(cfg["action_dim"]), observation_size=int(cfg["obs_dim"]),
                     airframe=_airframe_record(cfg.get("airframe")))  # fmt: skip


def _airframe_record(record) -> dict | None:
    """A policy config's airframe record {"name", "digest"}, or None (none, or not of that shape)."""
    ok = isinstance(record, dict) and all(isinstance(record.get(k), str) for k in ("name", "digest"))
    return {"name": record["name"], "digest": record["digest"]} if ok else None
