"""The 27-start evaluation harness behind `heli eval` (docs/DESIGN.md "Evaluation")."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from tqdm import tqdm

import heli_mj
from agents.checks import SEEDS_PER_BASE, check_seed
from agents.controllers import make_controller, trained_action_mode
from agents.metrics import episode_metrics, summarize
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import FlightRecord, fly, fly_batched
from heli_mj.starts import START_POINTS_NED


def evaluate(
    controller: str | Callable,
    task: str = "hover",
    seed: int = 0,
    duration_s: float | None = None,
    task_kwargs: dict | None = None,
    progress: bool = True,
    keep_flights: bool = False,
    starts=None,
    batched: bool = True,
) -> tuple[dict, list[FlightRecord]]:
    """Fly one episode from each of the 27 starts (or the given ones) and score it.

    Args:
        controller: "trim", "lqr", "sac:PATH", a controller object (with `act`, see agents.controllers), or
            a callable (env -> policy) that builds one per environment.
        task: a `helicopter` task name.
        seed: base seed in 0..agents.checks.MAX_SEED; start i uses seed * SEEDS_PER_BASE + i (wind, upsets).
        duration_s: episode length [s] (default: the task's).
        task_kwargs: extra task arguments (e.g. action_mode, wind). A `sac:`/`onnx:` policy's action mode
            is the one its file names unless task_kwargs sets one.
        progress: show a progress bar.
        keep_flights: also return the FlightRecords.
        starts: NED start offsets (k, 3) [m] to fly instead of the 27; start i still seeds seed * 1000 + i.
        batched: fly all starts at once in one `BatchedEnvironment` (a named controller or a controller
            object; a callable builder always flies the starts one by one through dm_control). Both give the
            same flights.

    Returns:
        (the `heli eval` JSON document, the flights or an empty list).

    Raises:
        ValueError: unknown task or controller.
    """
    if task not in heli_mj.TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(heli_mj.TASKS)}")
    check_seed(seed, "seed")
    mode = trained_action_mode(controller)
    if mode is not None and "action_mode" not in (task_kwargs or {}):  # a policy flies in the mode it learnt
        task_kwargs = {**(task_kwargs or {}), "action_mode": mode}
    starts = START_POINTS_NED if starts is None else np.asarray(starts, dtype=float).reshape(-1, 3)
    seeds = [seed * SEEDS_PER_BASE + i for i in range(len(starts))]
    name = controller if isinstance(controller, str) else getattr(controller, "name", "custom")
    if batched and (isinstance(controller, str) or hasattr(controller, "act")):
        flights = _fly_batched(controller, task, seeds, starts, duration_s, task_kwargs, progress)
    else:
        flights = _fly_sequential(controller, task, seeds, starts, duration_s, task_kwargs, progress, name)
    episodes = [episode_metrics(flight) for flight in flights]
    doc = {
        "task": task,
        "controller": name,
        "seed": seed,
        "duration_s": max((f.duration_s for f in flights), default=0.0),  # the longest episode flown [s]
        "episodes": episodes,
        "summary": summarize(episodes),
    }
    return doc, flights if keep_flights else []


def _fly_batched(spec, task, seeds, starts, duration_s, task_kwargs, progress) -> list[FlightRecord]:
    """All starts as one batched environment: env i has seed seeds[i] and fixed start starts[i]."""
    benv = BatchedEnvironment(
        task, seeds=seeds, start=starts, time_limit=duration_s, **dict(task_kwargs or {})
    )
    policy = make_controller(spec, benv) if isinstance(spec, str) else spec
    steps = math.ceil(benv.step_limit) if math.isfinite(benv.step_limit) else None
    with tqdm(total=steps, desc=f"eval {getattr(policy, 'name', spec)} on {task} ({len(seeds)} starts)", unit="step",
              disable=not progress, leave=False) as bar:  # fmt: skip

        def act(observation: dict) -> np.ndarray:
            bar.update()
            return policy.act(observation)

        return fly_batched(benv, act)


def _fly_sequential(
    controller, task, seeds, starts, duration_s, task_kwargs, progress, name
) -> list[FlightRecord]:
    """One dm_control environment per start, flown in turn."""
    if isinstance(controller, str):  # fail on a bad controller before any flying
        make_controller(controller, heli_mj.load(task, task_kwargs=task_kwargs))
    env_kwargs = {"time_limit": duration_s} if duration_s is not None else None
    flights = []
    bar = tqdm(list(zip(seeds, starts, strict=True)), desc=f"eval {name} on {task}", unit="start",
               disable=not progress, leave=False)  # fmt: skip
    for seed_i, start in bar:
        kwargs = {**(task_kwargs or {}), "random": seed_i, "start": start}
        env = heli_mj.load(task, task_kwargs=kwargs, environment_kwargs=env_kwargs)
        if isinstance(controller, str):
            policy = make_controller(controller, env)
        else:
            policy = controller if hasattr(controller, "act") else controller(env)
        flights.append(fly(env, policy))
    return flights


def _cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def format_table(doc: dict) -> str:
    """The evaluation as a readable fixed-width table with a summary line."""
    head = (
        f"{'start x y z':>12} {'ok':>3} {'crash':>5} {'settle s':>8} {'final m':>8} {'yaw deg':>7} "
        f"{'over m':>6} {'effort':>6} {'chatter':>7} {'return':>8}"
    )
    lines = [f"{doc['controller']} on {doc['task']} (seed {doc['seed']})", head, "-" * len(head)]
    for e in doc["episodes"]:
        start = " ".join(f"{v:+.0f}" for v in e["start"])
        lines.append(
            f"{start:>12} {'yes' if e['success'] else 'no':>3} {'yes' if e['crashed'] else '':>5} "
            f"{_cell(e['settle_time_s'], '.2f'):>8} {_cell(e['final_position_error_m'], '.3f'):>8} "
            f"{_cell(e['max_yaw_error_deg'], '.1f'):>7} {_cell(e['overshoot_m'], '.3f'):>6} "
            f"{_cell(e['control_effort'], '.3f'):>6} {_cell(e['chatter'], '.4f'):>7} {_cell(e['return'], '.1f'):>8}"
        )
    s = doc["summary"]
    crashes = sum(e["crashed"] for e in doc["episodes"])
    lines.append("-" * len(head))
    lines.append(
        f"success {s['success']}/{s['total']}, crashes {crashes}, max settle {_cell(s['max_settle_time_s'], '.2f')} s, "
        f"mean settle {_cell(s['mean_settle_time_s'], '.2f')} s, max yaw {_cell(s['max_yaw_error_deg'], '.1f')} deg, "
        f"mean chatter {_cell(s['mean_chatter'], '.4f')}"
    )
    return "\n".join(lines)
