"""`python -m benchmarks sim`: simulator speed, reference vs host vs bare MuJoCo vs the environments, side by side."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np
from tqdm import tqdm

import aero
import heli_mj
import heli_mj.batched
from aero.state import POSITION_NED
from benchmarks.timing import rate, spread_report
from heli_mj import Physics
from heli_mj.rules import CONTROL_TIMESTEP_S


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
    x0[POSITION_NED] = (1.0, -1.0, 1.0)
    rng = np.random.default_rng(0)
    controls = u_trim + 0.01 * rng.uniform(-1, 1, (64, 4))

    ref_state = {"x": x0.copy(), "k": 0}

    def reference() -> int:
        k = ref_state["k"] = (ref_state["k"] + 1) % 64
        ref_state["x"] = aero.step_reference(ref_state["x"], controls[k], CONTROL_TIMESTEP_S)
        if ref_state["k"] == 0:
            ref_state["x"] = x0.copy()
        return 1

    host = Physics.from_scene()
    host.set_state(x0)
    substeps = round(CONTROL_TIMESTEP_S / host.model.opt.timestep)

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
    results["env_control_steps_per_s"] = []
    for _ in tqdm(range(repeats), desc="bench sim", unit="round", disable=not progress, leave=False):
        results["rk45_reference_control_steps_per_s"].append(rate(reference, min_time_s))
        results["host_physics_steps_per_s"].append(rate(hosted, min_time_s))
        results["bare_mujoco_physics_steps_per_s"].append(rate(bare_loop, min_time_s))
        results["env_control_steps_per_s"].append(rate(env_fn, min_time_s))
    doc: dict = {key: statistics.median(vals) for key, vals in results.items()}
    doc["host_control_steps_per_s"] = doc["host_physics_steps_per_s"] / substeps
    doc["bare_over_host_per_physics_step"] = (
        doc["bare_mujoco_physics_steps_per_s"] / doc["host_physics_steps_per_s"]
    )
    doc["env_over_rk45_per_control_step"] = (
        doc["env_control_steps_per_s"] / doc["rk45_reference_control_steps_per_s"]
    )
    doc["physics_steps_per_control_step"] = substeps
    doc.update(spread_report(results))
    doc["repeats"] = repeats
    doc["samples"] = results
    return doc


def _env_stepper(controls: np.ndarray) -> Callable[[], int]:
    """A function stepping the dm_control `hover` task 64 times."""
    env = heli_mj.load("hover", task_kwargs={"random": 0})
    u_trim = aero.hover_trim()[1]
    spans = env.task.action_span_rad
    actions = np.clip((controls - u_trim) / spans, -1, 1)

    def stepper() -> int:
        env.reset()
        for k in range(64):
            env.step(actions[k])
        return 64

    return stepper


def bench_batched(
    ns: tuple[int, ...] = (1, 64, 512),
    repeats: int = 3,
    min_time_s: float = 0.5,
    pin_core: bool = True,
    progress: bool = False,
    compiled_aero: bool = True,
) -> dict:
    """Helicopter control steps per second (N x batch steps per second) of the batched stack at each N,
    beside the single dm_control env and MuJoCo's own floor, interleaved in the same rounds.

    Per N: `batched_sim_...` is `BatchedHelicopter` alone (aero + MuJoCo, controls set every control step),
    `batched_env_...` the numpy `BatchedEnvironment("hover")` (plus the task rules), `batched_torchrl_env_...`
    the TorchRL `BatchedHelicopterEnv("hover")` (plus TensorDicts), and `bare_mujoco_batched_...` a bare
    `mj_step` loop on the same N-helicopter model with no aero at all (the floor). `single_env_...` is the
    dm_control `hover` env, one helicopter. Every loop resets every 64 control steps. Medians over
    `repeats` rounds; with pin_core the process runs on one core (like bench_sim); progress shows
    a bar (tqdm, stderr) over the rounds. With compiled_aero, `batched_sim_compiled_aero_...` and
    `batched_env_compiled_aero_...` are the same two with `aero_kernel=agents.sac.compiled_aero.compiled_aero` (compiled
    on the benchmark's first run on a machine, outside the rounds).

    Returns:
        {key: {N: value}} for the batched keys, the single env's figure, the ratios
        `batched_env_over_single_env` {N: ratio}, and `cost_split_us_per_helicopter_step` at the largest N
        (each part the difference of two loops' times: the aero is the simulator's time less the floor
        loop's). At the largest N, `aero_over_rest_of_flown_step` (and `compiled_aero_...`) time the same
        share inside the simulator's own steps: the aero call against the rest of those steps, MuJoCo on the
        flown states included (median and range over the rounds).
    """
    if pin_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    steppers = {
        "bare_mujoco_batched_control_steps_per_s": {n: bare_batched_stepper(n) for n in ns},
        "batched_sim_control_steps_per_s": {n: _batched_sim_stepper(n) for n in ns},
        "batched_env_control_steps_per_s": {n: _batched_env_stepper(n, torchrl=False) for n in ns},
        "batched_torchrl_env_control_steps_per_s": {n: _batched_env_stepper(n, torchrl=True) for n in ns},
    }
    if compiled_aero:
        steppers["batched_sim_compiled_aero_control_steps_per_s"] = {
            n: _batched_sim_stepper(n, compiled_aero=True) for n in ns
        }
        steppers["batched_env_compiled_aero_control_steps_per_s"] = {
            n: _batched_env_stepper(n, torchrl=False, compiled_aero=True) for n in ns
        }
    for per_n in steppers.values():  # warm up: the compiled aero compiles or loads on its first step
        for fn in per_n.values():
            fn()
    controls, _ = _batched_controls(1)
    single = _env_stepper(controls[:, 0])
    samples = {key: {n: [] for n in ns} for key in steppers}
    aero_fractions: dict[str, list[float]] = {}  # per simulator key at the largest N, per round
    single_samples: list[float] = []
    for _ in tqdm(range(repeats), desc="bench batched", unit="round", disable=not progress, leave=False):
        single_samples.append(rate(single, min_time_s))
        for key, per_n in steppers.items():
            for n, fn in per_n.items():
                value, fraction = _measure(fn, min_time_s)
                samples[key][n].append(value)
                if fraction is not None and n == max(ns):
                    aero_fractions.setdefault(key, []).append(fraction)
    doc: dict = {key: {n: statistics.median(v) for n, v in per_n.items()} for key, per_n in samples.items()}
    doc["single_env_control_steps_per_s"] = statistics.median(single_samples)
    doc.update(spread_report({f"{key}_{n}": v for key, per_n in samples.items() for n, v in per_n.items()}))
    for env in ("batched_env", "batched_env_compiled_aero") if compiled_aero else ("batched_env",):
        doc[f"{env}_over_single_env"] = {
            n: v / doc["single_env_control_steps_per_s"] for n, v in doc[f"{env}_control_steps_per_s"].items()
        }
    n = max(ns)
    us = {key: 1e6 / doc[key][n] for key in steppers}
    mujoco_us = us["bare_mujoco_batched_control_steps_per_s"]
    doc["cost_split_us_per_helicopter_step"] = {
        "n": n,
        "mujoco": mujoco_us,
        "aero": us["batched_sim_control_steps_per_s"] - mujoco_us,
        "task_rules": us["batched_env_control_steps_per_s"] - us["batched_sim_control_steps_per_s"],
        "torchrl": us["batched_torchrl_env_control_steps_per_s"] - us["batched_env_control_steps_per_s"],
    }
    split = doc["cost_split_us_per_helicopter_step"]
    doc["aero_over_mujoco_per_helicopter_step"] = split["aero"] / mujoco_us
    if compiled_aero:
        split["compiled_aero"] = us["batched_sim_compiled_aero_control_steps_per_s"] - mujoco_us
        doc["compiled_aero_over_mujoco_per_helicopter_step"] = split["compiled_aero"] / mujoco_us
    doc.update(_flown_shares(aero_fractions))
    doc.update(batched_floor(n, doc["bare_mujoco_batched_control_steps_per_s"][n]))
    floor_rate = doc["floor_control_steps_per_s"]
    doc["batched_sim_over_floor"] = doc["batched_sim_control_steps_per_s"][n] / floor_rate
    if compiled_aero:
        doc["batched_sim_compiled_aero_over_floor"] = (
            doc["batched_sim_compiled_aero_control_steps_per_s"][n] / floor_rate
        )
    return doc


def _measure(fn: Callable[[], int], min_time_s: float) -> tuple[float, float | None]:
    """fn's rate, and where fn keeps an aero split (`_batched_sim_stepper`'s), the share of its time spent in
    the aero call."""
    split = getattr(fn, "split", None)
    if split is not None:
        split.update(aero_s=0.0, step_s=0.0)
    value = rate(fn, min_time_s)
    return value, None if split is None else split["aero_s"] / split["step_s"]


def _flown_shares(aero_fractions: dict[str, list[float]]) -> dict:
    """The aero's share timed inside the simulator's flown steps: the aero call over the rest of the same steps
    (MuJoCo on the flown states, which costs it more than the floor loop's fall from rest, and the loop), the
    median and range over the rounds, per simulator key."""
    doc = {}
    for key, fractions in aero_fractions.items():
        name = "compiled_aero" if "compiled_aero" in key else "aero"
        ratios = [f / (1.0 - f) for f in fractions]
        doc[f"{name}_over_rest_of_flown_step"] = statistics.median(ratios)
        doc[f"{name}_over_rest_of_flown_step_range"] = [min(ratios), max(ratios)]
    return doc


def batched_floor(n: int, bare_rate: float, peaks: dict | None = None) -> dict:
    """The floor of n helicopters' control steps per second (benchmarks.floor), from MuJoCo's own rate of the
    n-body model (`bare_rate`, helicopter control steps per second: `bare_batched_stepper`) and this core's
    peaks (measured here unless given)."""
    from benchmarks.floor import aero_operations, batched_step_floor_s, cpu_peaks

    substeps = round(CONTROL_TIMESTEP_S / heli_mj.batched.BatchedHelicopter(1).timestep)
    peaks = peaks or cpu_peaks()
    operations = aero_operations()
    floor = batched_step_floor_s(n, n / bare_rate / substeps, peaks, operations)
    return {
        "cpu_peaks": peaks,
        "aero_operations_per_physics_step": operations,
        "floor_us_per_physics_step": {k: 1e6 * v for k, v in floor.items()},
        "floor_control_steps_per_s": n / (floor["floor_s"] * substeps),
    }


def bench_eval(task: str = "hover", repeats: int = 3, progress: bool = False) -> dict:
    """Wall-clock [s] of the 27-start `heli eval --controller lqr`, batched vs sequential, interleaved.

    progress: a bar (tqdm, stderr) over the rounds.
    """
    from agents.evaluate import evaluate

    times: dict[str, list[float]] = {"eval_batched_s": [], "eval_sequential_s": []}
    for _ in tqdm(range(repeats), desc="bench eval", unit="round", disable=not progress, leave=False):
        for key, batched in (("eval_batched_s", True), ("eval_sequential_s", False)):
            start = time.perf_counter()
            evaluate("lqr", task, progress=False, batched=batched)
            times[key].append(time.perf_counter() - start)
    doc: dict = {key: statistics.median(v) for key, v in times.items()}
    doc["eval_sequential_over_batched"] = doc["eval_sequential_s"] / doc["eval_batched_s"]
    return doc


def _batched_controls(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(64, n, 4) controls near the hover trim [rad] and the (n, 16) start states (offset (1, -1, 1) m)."""
    x_trim, u_trim = aero.hover_trim()
    x0 = np.tile(x_trim, (n, 1))
    x0[:, POSITION_NED] = (1.0, -1.0, 1.0)
    return u_trim + 0.01 * np.random.default_rng(0).uniform(-1, 1, (64, n, 4)), x0


def _kernel(compiled_aero: bool):
    """BatchedHelicopter's aero_kernel: torch's compile of the aero (agents.sac.compiled_aero), or None (numpy)."""
    if not compiled_aero:
        return None
    from agents.sac.compiled_aero import compiled_aero as kernel

    return kernel


def bare_batched_stepper(n: int) -> Callable[[], int]:
    """A function running bare mj_step on the n-helicopter model (no aero) for 64 control steps."""
    from heli_mj.batched import BatchedHelicopter

    heli = BatchedHelicopter(n)
    m, d = heli.model, heli.data
    substeps = round(CONTROL_TIMESTEP_S / heli.timestep)

    def stepper() -> int:
        mujoco.mj_resetData(m, d)
        for _ in range(64 * substeps):
            mujoco.mj_step(m, d)
        return 64 * n

    return stepper


def _batched_sim_stepper(
    n: int, compiled_aero: bool = False, heli=None, control_steps: int = 64
) -> Callable[[], int]:
    """A function flying n batched helicopters (a `BatchedHelicopter`, or `heli`, e.g. a `WarpHelicopter`)
    control_steps control steps; returns the helicopter control steps done."""
    from heli_mj.batched import BatchedHelicopter

    controls, x0 = _batched_controls(n)
    heli = heli if heli is not None else BatchedHelicopter(n, aero_kernel=_kernel(compiled_aero))
    substeps = round(CONTROL_TIMESTEP_S / heli.timestep)
    split = {"aero_s": 0.0, "step_s": 0.0}  # seconds in the aero call, and in the whole calls of stepper
    apply_aero = heli._apply_aero

    # An attribute of this instance: BatchedHelicopter.step calls self._apply_aero each physics step.
    def timed_aero() -> None:
        start = time.perf_counter()
        apply_aero()
        split["aero_s"] += time.perf_counter() - start

    heli._apply_aero = timed_aero

    def stepper() -> int:
        start = time.perf_counter()
        heli.set_state(None, x0)
        for k in range(control_steps):
            heli.set_controls(controls[k % 64])
            heli.step(substeps)
        split["step_s"] += time.perf_counter() - start
        return control_steps * n

    stepper.split = split  # type: ignore[attr-defined]  (bench_batched reads the aero's share from it)
    return stepper


def _batched_env_stepper(n: int, torchrl: bool, compiled_aero: bool = False) -> Callable[[], int]:
    """A function stepping the batched `hover` env of n envs 64 times (numpy or TorchRL); returns n * 64."""
    from heli_mj.batched_env import BatchedEnvironment
    from heli_mj.rules import ACTION_SPAN_RAD

    controls, _ = _batched_controls(n)
    benv = BatchedEnvironment("hover", seeds=0, n=n, aero_kernel=_kernel(compiled_aero))
    actions = np.clip((controls - benv.u_trim) / ACTION_SPAN_RAD, -1, 1)
    if not torchrl:

        def stepper() -> int:
            benv.reset()
            for k in range(64):
                benv.step(actions[k])
            return 64 * n

        return stepper
    import torch

    from agents.sac.torchrl_env import BatchedHelicopterEnv

    env = BatchedHelicopterEnv("hover", seeds=0, n=n)
    torch_actions = torch.from_numpy(actions)

    def torch_stepper() -> int:
        td = env.reset()
        for k in range(64):
            td["action"] = torch_actions[k]
            env.step(td)
        return 64 * n

    return torch_stepper
