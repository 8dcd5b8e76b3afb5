"""`heli tune`: Optuna studies over the SAC hyperparameters, objectives from the 27-start evaluation.

Every `heli tune` process is one worker: start several (in several shells, or on several machines) with
the same --study and --storage and they share one study. Storage URLs: anything Optuna's RDBStorage
takes (`sqlite:///runs/tune.db`, `postgresql://user:pass@host/db`, `mysql://...`) or
`journal:PATH` for Optuna's journal file (safe for several processes on one machine or a shared disk).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import optuna

from agents.sac import TrainConfig, preset_config
from agents.train import train

NO_SETTLE_PENALTY_S = 10.0
"""The settle-time objective of a trial that never settled everywhere [s] (longer than any episode)."""


def make_storage(url: str) -> optuna.storages.BaseStorage | str:
    """An Optuna storage from a URL: `journal:PATH` (journal file) or an RDB URL such as sqlite:///x.db."""
    if url.startswith("journal:"):
        path = Path(url.removeprefix("journal:"))
        path.parent.mkdir(parents=True, exist_ok=True)
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    if url.startswith("sqlite:///"):
        Path(url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    return optuna.storages.RDBStorage(
        url, engine_kwargs={"connect_args": {"timeout": 60}} if "sqlite" in url else {}
    )


def suggest_config(trial: optuna.Trial, base: TrainConfig, fixed: dict) -> TrainConfig:
    """The trial's TrainConfig: the search space below over `base`, with `fixed` fields not searched."""
    space = {
        "lr": lambda: trial.suggest_float("lr", 1e-4, 3e-3, log=True),
        "alpha_init": lambda: trial.suggest_float("alpha_init", 0.005, 1.0, log=True),
        "utd_ratio": lambda: trial.suggest_float("utd_ratio", 0.125, 1.0, log=True),
        "init_log_std": lambda: trial.suggest_float("init_log_std", -3.0, 0.0),
        "gamma": lambda: trial.suggest_float("gamma", 0.97, 0.995),
        "batch_size": lambda: trial.suggest_categorical("batch_size", [128, 256, 512]),
        "reward": lambda: trial.suggest_categorical("reward", ["tolerance", "shaped", "thesis"]),
    }
    values = {name: suggest() for name, suggest in space.items() if name not in fixed}
    if values.get("reward", base.reward) == "tolerance":
        values["reward_scale"] = 1.0
    elif "reward" in values:
        values["reward_scale"] = 0.05
    return dataclasses.replace(base, **values, **fixed)


def objective_values(summary: dict) -> tuple[float, float]:
    """(27-start successes of the best evaluation, its max settle time or the penalty)."""
    best = summary["best"]["summary"] or {"success": 0, "max_settle_time_s": None}
    settle = best["max_settle_time_s"]
    return float(best["success"]), float(
        settle if settle is not None and best["success"] else NO_SETTLE_PENALTY_S
    )


def tune(study_name: str, storage_url: str, trials: int, out_dir: str | Path, base: TrainConfig, fixed: dict,
         seed: int | None = None, progress: bool = False) -> optuna.Study:  # fmt: skip
    """Run `trials` trials of the shared study in this process (one worker).

    Each trial trains with `base.eval_every` frames between its 27-start evaluations; its objectives come
    from the best of them (whose policy is the trial's policy_best.pt). progress: a bar (tqdm, stderr) per
    trial, labelled with its run folder, and one per evaluation.
    """
    study = optuna.create_study(
        study_name=study_name,
        storage=make_storage(storage_url),
        directions=["maximize", "minimize"],
        sampler=optuna.samplers.TPESampler(seed=seed),
        load_if_exists=True,
    )
    out = Path(out_dir)

    def objective(trial: optuna.Trial) -> tuple[float, float]:
        cfg = suggest_config(trial, base, fixed)
        run = out / f"trial_{trial.number:04d}"
        trial.set_user_attr("run_dir", str(run))
        summary = train(cfg, run, progress=progress)
        trial.set_user_attr("first_27_of_27", summary["first_27_of_27"])
        return objective_values(summary)

    study.optimize(objective, n_trials=trials)
    return study


def parse_fixed(items: list[str]) -> dict:
    """--fixed key=value pairs into TrainConfig field values (types from the dataclass)."""
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    base = preset_config("fast")
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--fixed takes FIELD=VALUE with a heli train option name, got {item!r}")
        current = getattr(base, key)
        try:
            if isinstance(current, tuple):
                out[key] = tuple(int(v) for v in text.split(","))
            elif isinstance(current, bool):
                out[key] = text.lower() in ("1", "true", "yes")
            elif isinstance(current, int):
                out[key] = int(text)
            elif isinstance(current, float) or current is None:
                out[key] = float(text)
            else:
                out[key] = text
        except ValueError:
            raise ValueError(f"--fixed {key}: cannot read {text!r} as {type(current).__name__}") from None
    return out
