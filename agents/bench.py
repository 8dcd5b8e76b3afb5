"""`heli bench sim`: simulator speed, reference vs host vs bare MuJoCo, measured side by side."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np

import aero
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
