"""An exported SAC policy flown through onnxruntime: the controller behind `onnx:PATH`.

An ONNX policy file (written by `heli export`, agents/sac/export.py) holds one graph:
    input  "observation" (N, obs_dim) float32: the raw flat observation, its entries concatenated in the
           order of the metadata's observation_keys, in SI units (m, m/s, rad/s, rad) as the environment
           gives them; the graph divides by the policy's observation scale itself;
    output "action" (N, action_size) float32 in [-1, 1]: tanh(loc), the deterministic SAC action.
Its metadata_props (string -> string; lists as JSON) say what it fits, so a loader can check an
environment before flying: see METADATA_KEYS.
"""

from __future__ import annotations

import atexit
import functools
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from agents.errors import CheckpointError
from agents.observation import flatten_observation

ONNX_FORMAT = "heli-mj-onnx/1"
INPUT_NAME = "observation"
OUTPUT_NAME = "action"
METADATA_KEYS = {
    "heli_mj.format": f"file format, {ONNX_FORMAT!r}",
    "heli_mj.task": "task the policy was trained on (e.g. 'hover')",
    "heli_mj.action_mode": "'direct' or 'gains'",
    "heli_mj.action_size": "actions per helicopter (4 direct, 12 gains)",
    "heli_mj.observation_keys": "JSON list: observation entries, in input order",
    "heli_mj.observation_sizes": "JSON list: the size of each entry",
    "heli_mj.observation_scale": "JSON list: per-element divisor applied inside the graph",
    "heli_mj.source": "the policy file it was exported from",
}
"""Every metadata_props key of an exported policy and what it holds."""


@dataclass
class OnnxPolicy:
    """A deterministic SAC actor in onnxruntime for a `helicopter` environment: observation in, action out.

    The same interface as agents.sac.policy.SACPolicy."""

    session: object  # onnxruntime.InferenceSession
    keys: list[str]
    metadata: dict[str, str]
    name: str = "onnx"
    action_mode: str | None = None
    action_size: int = 0
    observation_size: int = 0
    batched: ClassVar[bool] = True  # act takes a batch along leading axes (agents.custom.takes_batches)

    def act(self, observation: dict) -> np.ndarray:
        """The action in [-1, 1], float64, for one observation dict (-> (a,)) or a batch along leading
        axes (entries (..., k) -> (..., a))."""
        flat = flatten_observation(observation, self.keys, 1.0).astype(np.float32)
        lead = flat.shape[:-1]
        (action,) = self.session.run([OUTPUT_NAME], {INPUT_NAME: flat.reshape(-1, flat.shape[-1])})
        return action.reshape(*lead, action.shape[-1]).astype(float)


@functools.cache
def import_onnxruntime():
    """onnxruntime with its telemetry off: ORT_DISABLE_TELEMETRY set before its first import (else the import
    writes a device id and an event database under ~/.cache/Microsoft and a `mat-debug-PID.log` in the
    temporary folder), its telemetry events disabled, and a debug file an earlier import left removed at
    exit."""
    os.environ.setdefault("ORT_DISABLE_TELEMETRY", "1")
    import onnxruntime as ort

    ort.disable_telemetry_events()
    debug_log = Path(tempfile.gettempdir()) / f"mat-debug-{os.getpid()}.log"
    if debug_log.is_file() and not debug_log.is_symlink():  # imported before the variable was set
        atexit.register(debug_log.unlink, missing_ok=True)
    return ort


def make_session(path: str | Path):
    """An onnxruntime session on one CPU thread (a flight computer's core; also the fastest for this
    small a network).

    Raises:
        CheckpointError: missing, corrupt, or not an ONNX model.
    """
    ort = import_onnxruntime()
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no ONNX policy at {path}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.log_severity_level = 3  # errors only
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as e:
        raise CheckpointError(
            f"cannot read ONNX policy {path}: corrupt, truncated or not an ONNX model ({type(e).__name__})"
        ) from None


def load_onnx_policy(path: str | Path) -> OnnxPolicy:
    """Open an exported policy once (agents.controllers.open_controller fits it to a task).

    Raises:
        CheckpointError: missing, corrupt, or not a heli-mj ONNX policy.
    """
    session = make_session(path)
    meta = dict(session.get_modelmeta().custom_metadata_map)
    if meta.get("heli_mj.format") != ONNX_FORMAT:
        raise CheckpointError(f"{path} is not a heli-mj ONNX policy (expected format {ONNX_FORMAT})")
    try:
        keys = list(json.loads(meta["heli_mj.observation_keys"]))
        sizes = [int(n) for n in json.loads(meta["heli_mj.observation_sizes"])]
        action_size = int(meta["heli_mj.action_size"])
    except (KeyError, ValueError, TypeError) as e:
        raise CheckpointError(f"{path}: unreadable heli-mj metadata ({type(e).__name__}: {e})") from None
    inputs, outputs = session.get_inputs(), session.get_outputs()
    if (
        [i.name for i in inputs] != [INPUT_NAME]
        or [o.name for o in outputs] != [OUTPUT_NAME]
        or inputs[0].shape[-1] != sum(sizes)
        or outputs[0].shape[-1] != action_size
        or len(keys) != len(sizes)
    ):
        raise CheckpointError(f"{path}: graph inputs/outputs do not match its heli-mj metadata")
    probe = session.run(None, {INPUT_NAME: np.zeros((1, sum(sizes)), dtype=np.float32)})[0]
    if not np.all(np.isfinite(probe)):  # the .pt's weights are checked; an edited ONNX file's are not
        raise CheckpointError(
            f"{path}: its actions are not finite (NaN or inf) at the set-point: non-finite weights"
        )
    return OnnxPolicy(session, keys, meta, name=f"onnx:{path}", action_mode=meta.get("heli_mj.action_mode"),
                      action_size=action_size, observation_size=sum(sizes))  # fmt: skip
