"""The batched aero as torch on the Warp host's device: a kernel for `WarpHelicopter(aero_kernel=...)`.

`torch.compile` traces the numpy code of `heli_mj.batched.aero_step` (the single host's arithmetic, the one
source of the equations) with `torch.compiler.wrap_numpy`, so that it runs on torch tensors of the host's
device ("cpu", "cuda:k") in float32, MuJoCo Warp's precision: Inductor writes C++ for the CPU and Triton for
a GPU. tests/test_warp_host.py checks it against numpy's float64 `aero_step` on random states.

What it does not do yet: the flapping, controls and wind stay numpy arrays of the host (the task rules read
them), so on a CUDA device they cross to the device and back each physics step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from heli_mj.batched import aero_step

DTYPE = torch.float32
"""The device aero's precision (MuJoCo Warp's)."""


def device_aero(heli) -> Callable | None:
    """A kernel for `heli` (a `heli_mj.warp_host.WarpHelicopter`): `aero_step` compiled by torch for its device,
    parameters and step; None (numpy) where heli flies per-helicopter airframes (their arrays would be traced
    as constants).

    The kernel takes heli.aero_inputs() (xmat (N, 9), qvel (N, 6), flapping (4, N), wind_ned (3, N),
    controls (4, N)) and returns numpy (the qfrc rows (N, 6) [N, N m], the flapping after one Euler step (4, N)
    [rad]); on the CPU device the arrays are shared with torch, not copied.
    """
    params, timestep_s = heli.params, heli.timestep
    if any(isinstance(v, np.ndarray) for v in vars(params).values()):
        return None
    aero_step(*heli.aero_inputs(), params, timestep_s)  # computes the parameters' cached properties first
    return make_kernel(params, timestep_s, torch.device(heli.device))


def make_kernel(params, timestep_s: float, device: torch.device) -> Callable:
    """`aero_step` for these parameters and physics step [s], compiled by torch for `device`, in DTYPE."""

    @torch.compiler.wrap_numpy
    def step(xmat, qvel, flapping, wind_ned, controls):
        return aero_step(xmat, qvel, flapping, wind_ned, controls, params, timestep_s)

    compiled = torch.compile(step, fullgraph=True, dynamic=False)

    def kernel(*arrays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tensors = [torch.as_tensor(a, device=device).to(DTYPE) for a in arrays]
        with torch._dynamo.config.patch(numpy_default_float="float32"):
            qfrc, flapping = compiled(*tensors)
        return qfrc.cpu().numpy(), flapping.cpu().numpy()

    return kernel


__all__ = ["DTYPE", "device_aero", "make_kernel"]
