"""A policy's input: the observation's entries concatenated in the policy's order and scaled (one home for
the SAC policy file's and the ONNX policy's input)."""

from __future__ import annotations

import numpy as np

from heli_mj import rules


def flatten_observation(observation: dict, keys: list[str], scale: np.ndarray) -> np.ndarray:
    """Concatenate the observation's entries in `keys` order (along the last axis, so one observation or a
    batch along leading axes) and divide by `scale`; a still task's reference entries, which it does not
    emit, are its set-point's (rules.with_reference)."""
    if any(k not in observation for k in keys):
        observation = rules.with_reference(observation)
    return np.concatenate([np.asarray(observation[k], dtype=float) for k in keys], axis=-1) / scale
