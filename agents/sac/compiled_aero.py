"""The batched aero compiled by torch once per machine: a kernel for `BatchedHelicopter(aero_kernel=...)`.

`torch.compile` traces the numpy code of `heli_mj.batched.aero_step` (which is `heli_mj.physics.joint_force`
and the `aero` package, the single host's arithmetic: the equations keep one source) into one Inductor C++
kernel, and `agents.sac.aot` keeps it on disk: the first process on a machine compiles it (about 10 s for
each N and airframe), later ones load it. A loaded or freshly compiled kernel is checked against numpy on
the host's state before it flies (every output within AERO_RTOL); one that is not, or a compile that fails
(no C++ compiler), leaves the host on numpy, with one line on stderr.

What it gains (docs/results.md, "Simulator speed"): the aero's call at N = 512 in about half numpy's time;
at N = 32 the kernel's fixed cost (about 90 us a call, most of it torch's wrapper) and the seconds a fresh
process spends loading it outweigh the gain, so `heli train` does not use it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

import aero
import heli_mj.batched
import heli_mj.physics
from agents.sac import aot
from heli_mj.batched import BatchedHelicopter, aero_step

AERO_RTOL = 1e-9
"""How far (relative to each output's largest magnitude) the compiled aero may sit from numpy's."""


def compiled_aero(heli: BatchedHelicopter) -> Callable | None:
    """A kernel for `heli`'s size, parameters and step: `aero_step` compiled by torch (once per machine, then
    loaded), checked against numpy on heli's current state; None where heli flies per-helicopter airframes
    (their arrays would be traced as constants), or where torch cannot compile it or it does not agree.

    Pass it as `BatchedHelicopter(n, aero_kernel=compiled_aero)` (or `BatchedEnvironment(...,
    aero_kernel=compiled_aero)`): the host calls it on its first physics step and after each change of its
    parameters.
    """
    params, timestep_s = heli.params, heli.timestep
    if any(isinstance(v, np.ndarray) for v in vars(params).values()):
        return None
    args = heli.aero_inputs()

    def plain(xmat, qvel, flapping, wind_ned, controls):
        return aero_step(xmat, qvel, flapping, wind_ned, controls, params, timestep_s)

    want = plain(*args)  # also computes the parameters' cached properties, which a trace cannot
    with aot.torch_threads(1):  # one kernel thread: the simulator steps on one core
        parts = [*aot.machine_key(), aot.source_key(aero_sources()), repr(params), timestep_s]
        parts += [(a.shape, str(a.dtype)) for a in args]
        return aot.load_or_compile(
            aot.cache_dir() / f"aero_step-{aot.digest(parts)}.bin",
            lambda: aot.compile_function(plain, tuple(np.ascontiguousarray(a) for a in args)),
            lambda fn: agrees(fn, args, want),
            _note,
            "batched aero",
            "stepping it with numpy",
        )


def agrees(kernel: Callable, args: tuple, want: tuple) -> bool:
    """Whether kernel(*args) gives `want` (numpy's outputs) within AERO_RTOL of each one's largest magnitude,
    NaN where numpy has NaN."""
    got = kernel(*args)
    return len(got) == len(want) and all(
        np.shape(g) == w.shape
        and np.allclose(g, w, rtol=0.0, atol=AERO_RTOL * max(float(np.nanmax(np.abs(w), initial=0.0)), 1e-12),
                        equal_nan=True)
        for g, w in zip(got, want, strict=True)
    )  # fmt: skip


def aero_sources() -> list[Path]:
    """The files whose arithmetic a compiled aero holds (the aero package, the joint force, `aero_step`): an
    edit of one names another file."""
    aero_dir = Path(aero.__file__).resolve().parent
    return [*sorted(aero_dir.glob("*.py")), Path(heli_mj.physics.__file__), Path(heli_mj.batched.__file__)]


def _note(message: str) -> None:
    print(f"heli-mj: {message}", file=sys.stderr, flush=True)
