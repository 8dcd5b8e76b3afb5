"""`heli export`: a SAC policy file to ONNX (the graph and metadata of agents/onnx_policy.py); the inference
benchmark beside torch is benchmarks/inference.py.

The exporter is torch.onnx.export's torch.export-based one (needs onnxscript); the written file passes
onnx.checker and is verified against torch before it is written.
"""

from __future__ import annotations

import contextlib
import json
import logging
import warnings
from pathlib import Path

import numpy as np
import torch

from agents.errors import CheckpointError
from agents.onnx_policy import INPUT_NAME, ONNX_FORMAT, OUTPUT_NAME, load_onnx_policy
from agents.sac.policy import SACPolicy, load_policy, read_checkpoint
from heli_mj import rules
from heli_mj.files import write_atomic

VERIFY_OBSERVATIONS = 1000
"""Random observations on which an export is checked against torch before it is written."""
VERIFY_TOLERANCE = 1e-5
"""Largest |onnxruntime - torch| action difference an export may show (actions are in [-1, 1])."""


class DeterministicActor(torch.nn.Module):
    """The policy's action from the raw flat observation: tanh(loc) of net(observation / scale)."""

    def __init__(self, net: torch.nn.Module, scale: np.ndarray):
        super().__init__()
        self.net = net
        # float32 multiply by 1 / scale, as in training (TorchRL's ObservationNorm)
        self.register_buffer("inverse_scale", torch.as_tensor(1.0 / np.asarray(scale), dtype=torch.float32))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        out = self.net(observation * self.inverse_scale)
        return torch.tanh(out[..., : out.shape[-1] // 2])


def observation_sizes(keys: list[str]) -> list[int]:
    """The size of each observation entry in `keys` (heli_mj.rules)."""
    sizes = {**rules.OBSERVATION_SIZES, **rules.REFERENCE_OBSERVATION_SIZES}
    return [sizes[k] for k in keys]


def sample_observations(policy: SACPolicy, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n random observation dicts (entries (n, k)) around realistic magnitudes: each element normal with
    the policy's observation scale as sigma (its typical magnitude in flight, agents.sac.sac.OBS_SCALE)."""
    rng = np.random.default_rng(seed)
    sigma = np.asarray(policy.scale, dtype=float)
    flat = rng.standard_normal((n, sigma.size)) * sigma
    bounds = np.cumsum([0, *observation_sizes(policy.keys)])
    return {k: flat[:, a:b] for k, a, b in zip(policy.keys, bounds[:-1], bounds[1:], strict=True)}


def export_onnx(policy_path: str | Path, out_path: str | Path) -> dict:
    """Export the deterministic actor of a policy file to ONNX, written atomically.

    Returns:
        {"path", "parameters", "bytes", "max_abs_error" (onnxruntime vs torch on VERIFY_OBSERVATIONS
        random observations), "observations"}.

    Raises:
        CheckpointError: missing, corrupt or not a policy file.
        OSError: out_path cannot be written.
        RuntimeError: the export does not reproduce torch's actions to VERIFY_TOLERANCE.
    """
    import onnx

    policy = load_policy(policy_path)
    config = read_checkpoint(policy_path)["config"]
    sizes = observation_sizes(policy.keys)
    if sum(sizes) != int(config["obs_dim"]):
        raise CheckpointError(f"{policy_path}: observation keys {policy.keys} do not add up to obs_dim")
    actor = DeterministicActor(policy.net, policy.scale).eval()
    example = torch.zeros(2, sum(sizes))  # batch 2: a batch of 1 would be specialised, not kept dynamic
    with _quiet_exporter():
        program = torch.onnx.export(
            actor,
            (example,),
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            dynamic_shapes=({0: torch.export.Dim("batch")},),
            dynamo=True,
            verbose=False,
        )
    model = program.model_proto
    _strip_exporter_notes(model)
    model.doc_string = (
        f"heli-mj deterministic SAC actor from {policy_path}: raw flat observation (N, {sum(sizes)}) "
        f"float32 -> action (N, {config['action_dim']}) in [-1, 1]"
    )
    props = {p.key: p.value for p in model.metadata_props}
    props.update({
        "heli_mj.format": ONNX_FORMAT,
        "heli_mj.task": str(config.get("task")),
        "heli_mj.action_mode": str(config.get("action_mode")),
        "heli_mj.action_size": str(int(config["action_dim"])),
        "heli_mj.observation_keys": json.dumps(policy.keys),
        "heli_mj.observation_sizes": json.dumps(sizes),
        "heli_mj.observation_scale": json.dumps([float(s) for s in policy.scale]),
        "heli_mj.source": str(policy_path),
    })  # fmt: skip
    onnx.helper.set_model_props(model, props)
    onnx.checker.check_model(model, full_check=True)
    data = model.SerializeToString()
    error = _verify(policy, data)
    if not error <= VERIFY_TOLERANCE:
        raise RuntimeError(f"the ONNX export differs from torch by {error:.1e} (> {VERIFY_TOLERANCE:.0e})")
    write_atomic(out_path, data)
    parameters = sum(p.numel() for p in policy.net.parameters())
    return {"path": str(out_path), "parameters": parameters, "bytes": len(data),
            "max_abs_error": error, "observations": VERIFY_OBSERVATIONS}  # fmt: skip


@contextlib.contextmanager
def _quiet_exporter():
    """Silence the exporter's notes that do not concern a user (torchvision missing, deprecations)."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", (FutureWarning, DeprecationWarning, UserWarning))
            yield
    finally:
        logger.setLevel(level)


def _strip_exporter_notes(model) -> None:
    """Drop the exporter's per-node debugging metadata (source paths, FX nodes): not part of the policy."""
    graph = model.graph
    for item in (*graph.node, *graph.input, *graph.output, *graph.value_info, *graph.initializer):
        del item.metadata_props[:]


def _verify(policy: SACPolicy, data: bytes) -> float:
    """max |onnxruntime - torch| over VERIFY_OBSERVATIONS random observations of a serialized export."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "policy.onnx"
        path.write_bytes(data)
        exported = load_onnx_policy(path)
        observations = sample_observations(policy, VERIFY_OBSERVATIONS)
        return float(np.max(np.abs(exported.act(observations) - policy.act(observations))))
