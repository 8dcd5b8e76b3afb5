"""Policy files that do not fit (wrong observation size, malformed config, NaN weights) are refused in one
line by every command that flies a controller, before anything is written."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from helpers import heli

import heli_mj
from agents.controllers import make_controller
from agents.errors import CheckpointError
from agents.sac.policy import POLICY_FORMAT, build_actor_net, save_policy


def _good(env) -> tuple[torch.nn.Module, dict]:
    keys = list(env.observation_spec())
    obs_dim = sum(int(np.prod(env.observation_spec()[k].shape)) for k in keys)
    torch.manual_seed(0)
    net = build_actor_net(obs_dim, 4, (8, 8))
    cfg = {"obs_dim": obs_dim, "action_dim": 4, "hidden": [8, 8], "obs_keys": keys,
           "obs_scale": [1.0] * obs_dim, "action_mode": "direct", "task": "hover"}  # fmt: skip
    return net, cfg


def _write_bad(kind: str, path, env) -> None:
    net, cfg = _good(env)
    if kind == "obs_size":  # a consistent file, but for a 5-element observation
        cfg = {**cfg, "obs_dim": 5, "obs_keys": cfg["obs_keys"][:1], "obs_scale": [1.0] * 5}
        net = build_actor_net(5, 4, (8, 8))
    elif kind == "no_hidden":
        del cfg["hidden"]
    elif kind == "bad_hidden":
        cfg["hidden"] = "wide"
    elif kind == "bad_scale":
        cfg["obs_scale"] = [0.0] * cfg["obs_dim"]
    elif kind == "config_list":
        torch.save({"format": POLICY_FORMAT, "config": [1, 2], "actor": net.state_dict()}, path)
        return
    elif kind == "huge_hidden":  # weights of 8 x 8 layers, a config of 10^9 x 10^9: a 4 EB allocation
        cfg["hidden"] = [10**9, 10**9]
    elif kind == "other_hidden":
        cfg["hidden"] = [16, 16]
    elif kind == "nan":
        with torch.no_grad():
            next(net.parameters())[0, 0] = float("nan")
    save_policy(path, net, cfg)


KINDS = {
    "obs_size": "takes a 5-element observation",
    "no_hidden": "malformed policy config (KeyError",
    "bad_hidden": "malformed policy config (ValueError",
    "bad_scale": "obs_scale must be",
    "config_list": "malformed policy config (TypeError",
    "nan": "non-finite weights (NaN or inf) in 0.weight",
    "huge_hidden": "policy does not match its config (layers (1000000000, 1000000000))",
    "other_hidden": "policy does not match its config (layers (16, 16)): its weights have other names or shapes",
}


@pytest.mark.parametrize("kind", KINDS)
def test_load_policy_refuses(tmp_path, kind):
    env = heli_mj.load("hover")
    path = tmp_path / "p.pt"
    _write_bad(kind, path, env)
    with pytest.raises(CheckpointError, match=re.escape(KINDS[kind])):
        make_controller(f"sac:{path}", env)


def test_good_policy_still_loads(tmp_path):
    env = heli_mj.load("hover")
    net, cfg = _good(env)
    save_policy(tmp_path / "p.pt", net, cfg)
    assert make_controller(f"sac:{tmp_path / 'p.pt'}", env).act(env.reset().observation).shape == (4,)


COMMANDS = {
    "eval": ["eval", "--json", "OUT/e.json"],
    "record": ["record", "--out", "OUT/f.rrd"],
    "render": ["render", "--start", "0,0,1", "--out", "OUT/f.mp4"],
    "plot": ["plot", "--out", "OUT/figures"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("kind", ["obs_size", "bad_hidden", "nan"])
def test_every_command_refuses_a_bad_policy_in_one_line(capsys, tmp_path, command, kind):
    policy = tmp_path / "bad.pt"
    _write_bad(kind, policy, heli_mj.load("hover"))
    out = tmp_path / "out"
    argv = [a.replace("OUT", str(out)) for a in COMMANDS[command]]
    rc, lines, _ = heli(capsys, *argv, "--controller", f"sac:{policy}", "--duration", "0.3")
    assert rc == 2
    assert (
        len(lines) == 1
        and lines[0].startswith(f"heli {command}: error: {policy}")
        and KINDS[kind] in lines[0]
    )
    assert not out.exists()


def test_the_actor_is_torchrls_mlp_without_torchrl():
    """build_actor_net's plain layers are TorchRL's MLP (which built the actor before): the same parameter
    names, the same initial weights from a seed and the same outputs, so policy files of either load in the
    other and a seed trains as it did."""
    from torchrl.modules import MLP

    torch.manual_seed(7)
    ours = build_actor_net(20, 4, (64, 32))
    torch.manual_seed(7)
    theirs = MLP(in_features=20, out_features=8, num_cells=[64, 32], activation_class=torch.nn.ReLU)
    a, b = ours.state_dict(), theirs.state_dict()
    assert list(a) == list(b) and all(torch.equal(a[k], b[k]) for k in a)
    x = torch.randn(5, 20)
    assert torch.equal(ours(x), theirs(x))
