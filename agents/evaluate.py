"""The 27-start evaluation harness behind `heli eval` (docs/DESIGN.md "Evaluation")."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from tqdm import tqdm

import heli_mj
from agents.checks import SEEDS_PER_BASE, check_duration, check_seed
from agents.controllers import OpenedController, open_controller
from agents.custom import per_observation as one_at_a_time
from agents.custom import takes_batches
from agents.metrics import episode_metrics, many_summary, margin_text, summarize
from heli_mj.batched import MAX_HELICOPTERS as MAX_BATCH  # episodes flown in one batched environment
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import FlightRecord, fly, fly_batched
from heli_mj.starts import START_POINTS_NED
from heli_mj.tasks import base_airframe, known_task


def evaluate(
    controller: str | Callable,
    task: str = "hover",
    seed: int | Sequence[int] = 0,
    duration_s: float | None = None,
    task_kwargs: dict | None = None,
    progress: bool = True,
    keep_flights: bool = False,
    starts=None,
    batched: bool = True,
    per_observation: bool | None = None,
) -> tuple[dict, list[FlightRecord]]:
    """Fly one episode from each of the 27 starts (or the given ones) and score it.

    Args:
        controller: "trim", "lqr", "sac:PATH", "onnx:PATH", "python:MODULE:FACTORY" (read once:
            agents.controllers.open_controller), an OpenedController, a controller object (with `act`, see
            agents.controllers and agents.custom), or a callable (env -> controller) that builds one per
            environment.
        task: a `helicopter` task name.
        seed: base seed in 0..agents.checks.MAX_SEED; start i uses seed * SEEDS_PER_BASE + i (wind, upsets,
            the track's phase, start jitter). A sequence of base seeds flies every seed's starts, all as one
            batched environment (seed s's flights are those of `evaluate(..., seed=s)` to 1e-9), and returns the
            many-seed document: `seeds` for `seed`, each episode with its `seed`, `per_seed` success counts
            and `agents.metrics.many_summary` (the success rate's Wilson interval, medians, p90s, the worst).
        duration_s: episode length [s] (default: the task's).
        task_kwargs: extra task arguments (e.g. action_mode, wind). A `sac:`/`onnx:` policy's action mode
            is the one its file names unless task_kwargs sets one.
        progress: show a progress bar.
        keep_flights: also return the FlightRecords.
        starts: NED start offsets (k, 3) [m] to fly instead of the 27; start i still seeds seed * 1000 + i.
        batched: fly all starts at once in one `BatchedEnvironment` (a named controller or a controller
            object; a callable builder always flies the starts one by one through dm_control). Both give the
            same flights.
        per_observation: hand the controller one observation at a time (entries (n,) -> action (a,)) even
            in the batched environment; None (the default) detects it: a controller that does not declare
            `batched = True` (agents.custom.takes_batches) gets one observation at a time, so another
            library's policy (SB3's `predict` behind a small adapter) scores as it is.

    Returns:
        (the `heli eval` JSON document, the flights or an empty list).

    Raises:
        ValueError: unknown task or controller, a duration outside (0, 3600] s, a start beyond the crash bound.
    """
    known_task(task)
    many = not isinstance(seed, (int, np.integer))
    base_seeds = [check_seed(s, "seed") for s in (seed if many else [seed])]
    if not base_seeds:
        raise ValueError("give at least one seed")
    if duration_s is not None:  # a NaN never ended an episode, -1 scored 0/27
        duration_s = check_duration(duration_s, "duration_s")
    if isinstance(controller, str):  # a policy file read once; it flies in the mode it learnt
        controller = open_controller(controller)
        task_kwargs = {**controller.task_options, **(task_kwargs or {})}
    starts = START_POINTS_NED if starts is None else np.asarray(starts, dtype=float).reshape(-1, 3)
    seeds = [s * SEEDS_PER_BASE + i for s in base_seeds for i in range(len(starts))]
    all_starts = np.tile(starts, (len(base_seeds), 1))
    name = getattr(controller, "name", "custom")
    if batched and (isinstance(controller, OpenedController) or hasattr(controller, "act")):
        flights = fly_many(controller, task, seeds, all_starts, duration_s, task_kwargs, progress=progress,
                           per_observation=per_observation)  # fmt: skip
    else:
        flights = _fly_sequential(
            controller, task, seeds, all_starts, duration_s, task_kwargs, progress, name
        )
    episodes = [episode_metrics(flight) for flight in flights]
    duration = max((f.duration_s for f in flights), default=0.0)  # the longest episode flown [s]
    options = task_kwargs or {}
    airframe = base_airframe(options.get("airframe"), options.get("params")).record()
    if not many:
        doc = {"task": task, "controller": name, "seed": seed, "duration_s": duration, "episodes": episodes,
               "summary": summarize(episodes), "airframe": airframe}  # fmt: skip
        return doc, flights if keep_flights else []
    for i, episode in enumerate(episodes):
        episode["seed"] = base_seeds[i // len(starts)]
    doc = {
        "task": task,
        "controller": name,
        "seeds": base_seeds,
        "duration_s": duration,
        "task_options": _plain(task_kwargs or {}),
        "episodes": episodes,
        "per_seed": per_seed(episodes, base_seeds),
        "summary": many_summary(episodes),
        "airframe": airframe,
    }
    return doc, flights if keep_flights else []


def _plain(options: dict) -> dict:
    """Task options as JSON values (a model instance by its text)."""
    return {
        k: v if isinstance(v, (int, float, str, bool)) else getattr(v, "label", None) or str(v)
        for k, v in options.items()
    }


def per_seed(episodes: list[dict], seeds: Sequence[int]) -> list[dict]:
    """Each base seed's successes, crashes and episodes, in the order of `seeds`."""
    rows = []
    for s in seeds:
        mine = [ep for ep in episodes if ep["seed"] == s]
        rows.append({"seed": s, "success": sum(ep["success"] for ep in mine),
                     "crashes": sum(ep["crashed"] for ep in mine), "total": len(mine)})  # fmt: skip
    return rows


def fly_many(
    spec,
    task: str,
    seeds: Sequence[int],
    starts: np.ndarray,
    duration_s: float | None = None,
    task_kwargs: dict | None = None,
    airframes: Sequence | None = None,
    progress: bool = False,
    label: str = "eval",
    per_observation: bool | None = None,
) -> list[FlightRecord]:
    """Fly env i with seed seeds[i] from fixed start starts[i] (and airframe airframes[i]) in batched
    environments of at most MAX_BATCH envs each (one for the 27 starts of a seed; many seeds in chunks,
    since one MuJoCo model holds only some thousands of helicopters). A named controller is made for each
    chunk; a controller object flies them all.

    Args:
        spec: a controller name ("lqr", "sac:PATH", ...), an OpenedController (built per chunk) or a
            controller object (with `act`) that flies every chunk.
        task: the task name.
        seeds: one seed per episode.
        starts: (len(seeds), 3) NED start offsets [m].
        duration_s: episode length [s] (default the task's).
        task_kwargs: task options.
        airframes: one airframe (aero.HeliParams) per episode, or None (the task's).
        progress: a progress bar over the control steps of every chunk.
        label: what the progress bar says it is doing ("eval", "robust").
        per_observation: as evaluate's (None: detected, agents.custom.takes_batches).

    Returns:
        The flights, in the order of `seeds`.
    """
    n = len(seeds)
    chunks = [range(i, min(i + MAX_BATCH, n)) for i in range(0, n, MAX_BATCH)]
    flights: list[FlightRecord] = []
    if isinstance(spec, str):
        spec = open_controller(spec)
    desc = f"{label} {getattr(spec, 'name', 'custom')} on {task} ({n} episodes)"
    with tqdm(desc=desc, unit="step", disable=not progress, leave=False) as bar:
        for chunk in chunks:
            benv = BatchedEnvironment(
                task, seeds=[seeds[i] for i in chunk], start=np.asarray(starts)[chunk.start : chunk.stop],
                time_limit=duration_s, airframes=None if airframes is None else [airframes[i] for i in chunk],
                **dict(task_kwargs or {}),
            )  # fmt: skip
            policy = spec.build(benv) if isinstance(spec, OpenedController) else spec
            batch = takes_batches(policy, None if per_observation is None else not per_observation)
            policy_act = policy.act if batch else one_at_a_time(policy.act)
            if math.isfinite(benv.step_limit):
                bar.total = (bar.total or 0) + math.ceil(benv.step_limit)
                bar.refresh()

            def act(observation: dict, policy_act=policy_act) -> np.ndarray:
                bar.update()
                return policy_act(observation)

            flights += fly_batched(benv, act)
    return flights


def _fly_sequential(
    controller, task, seeds, starts, duration_s, task_kwargs, progress, name
) -> list[FlightRecord]:
    """One dm_control environment per start, flown in turn."""
    if isinstance(controller, str):
        controller = open_controller(controller)
    if isinstance(controller, OpenedController):  # one that does not fit the task fails before any flying
        controller.build(heli_mj.load(task, task_kwargs=task_kwargs))
    env_kwargs = {"time_limit": duration_s} if duration_s is not None else None
    flights = []
    bar = tqdm(list(zip(seeds, starts, strict=True)), desc=f"eval {name} on {task}", unit="start",
               disable=not progress, leave=False)  # fmt: skip
    for seed_i, start in bar:
        kwargs = {**(task_kwargs or {}), "random": seed_i, "start": start}
        env = heli_mj.load(task, task_kwargs=kwargs, environment_kwargs=env_kwargs)
        if isinstance(controller, OpenedController):
            policy = controller.build(env)
        else:
            policy = controller if hasattr(controller, "act") else controller(env)
        flights.append(fly(env, policy.act))
    return flights


def cell(value, fmt: str) -> str:
    """A table cell: value formatted with fmt, or "-" for None (a figure that does not exist)."""
    return "-" if value is None else format(value, fmt)


def format_table(doc: dict) -> str:
    """The evaluation as a readable fixed-width table with a summary line (a many-seed one: one row per
    seed, see `format_seeds`)."""
    if "seeds" in doc:
        return format_seeds(doc)
    head = (
        f"{'start x y z':>12} {'ok':>3} {'crash':>5} {'settle s':>8} {'final m':>8} {'yaw deg':>7} "
        f"{'over m':>6} {'effort':>6} {'chatter':>7} {'return':>8}"
    )
    lines = [f"{doc['controller']} on {doc['task']} (seed {doc['seed']})", head, "-" * len(head)]
    for e in doc["episodes"]:
        start = " ".join(f"{v:+.0f}" for v in e["start"])
        lines.append(
            f"{start:>12} {'yes' if e['success'] else 'no':>3} {'yes' if e['crashed'] else '':>5} "
            f"{cell(e['settle_time_s'], '.2f'):>8} {cell(e['final_position_error_m'], '.3f'):>8} "
            f"{cell(e['max_yaw_error_deg'], '.1f'):>7} {cell(e['overshoot_m'], '.3f'):>6} "
            f"{cell(e['control_effort'], '.3f'):>6} {cell(e['chatter'], '.4f'):>7} {cell(e['return'], '.1f'):>8}"
        )
    s = doc["summary"]
    crashes = sum(e["crashed"] for e in doc["episodes"])
    lines.append("-" * len(head))
    lines.append(
        f"success {s['success']}/{s['total']}, crashes {crashes}, max settle {cell(s['max_settle_time_s'], '.2f')} s, "
        f"mean settle {cell(s['mean_settle_time_s'], '.2f')} s, max yaw {cell(s['max_yaw_error_deg'], '.1f')} deg, "
        f"mean chatter {cell(s['mean_chatter'], '.4f')}; {margin_text(s)}"
    )
    return "\n".join(lines)


def format_seeds(doc: dict) -> str:
    """A many-seed evaluation: one row per seed, then the summary with its interval and the worst margin."""
    s = doc["summary"]
    head = f"{'seed':>6} {'success':>9} {'crashes':>7}"
    lines = [f"{doc['controller']} on {doc['task']} ({len(doc['seeds'])} seeds x "
             f"{len(doc['episodes']) // len(doc['seeds'])} episodes)", head, "-" * len(head)]  # fmt: skip
    for row in doc["per_seed"]:
        lines.append(f"{row['seed']:>6} {row['success']:>4}/{row['total']:<4} {row['crashes']:>7}")
    lines.append("-" * len(head))
    low, high = s["success_rate_ci95"]
    lines.append(
        f"success {s['success']}/{s['total']} ({100 * s['success_rate']:.1f} %, 95 % interval "
        f"{100 * low:.1f}-{100 * high:.1f} %), crashes {s['crashes']}"
    )
    lines.append(
        f"settle median {cell(s['median_settle_time_s'], '.2f')} s, p90 {cell(s['p90_settle_time_s'], '.2f')} s, "
        f"max {cell(s['max_settle_time_s'], '.2f')} s; final error median "
        f"{cell(s['median_final_position_error_m'], '.3f')} m, p90 {cell(s['p90_final_position_error_m'], '.3f')} m"
    )
    lines.append(margin_text(s))
    w = s["worst"]
    if w is not None:
        start = " ".join(f"{v:+.2f}" for v in w["start"])
        state = "crashed" if w["crashed"] else ("success" if w["success"] else "failed")
        lines.append(
            f"worst episode: seed {w.get('seed')}, start {start} ({state}; window max error "
            f"{cell(w['window_max_position_error_m'], '.3f')} m, {cell(w['window_max_yaw_error_deg'], '.1f')} deg)"
        )
    return "\n".join(lines)
