"""Matplotlib figures of the thesis: states and controls of a flight (4.6, 4.7), return per iteration (4.5)."""

from __future__ import annotations

import io
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from aero import INPUT_NAMES, STATE_NAMES
from heli_mj.files import write_atomic


def _save(fig, path: str | Path) -> Path:
    """Save a figure as PNG atomically (temporary name, then rename)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
    return Path(path)


def figure_path(out_dir: str | Path, kind: str, name: str, task: str | None = None, start_ned=None) -> Path:
    """The one naming scheme of figures: out_dir/KIND_NAME[_TASK][_X_Y_Z].png, e.g. states_lqr_hover_0_0_1.png,
    curve_heli_sac.png; another controller, task or start gets another file, never overwriting the first.

    Args:
        out_dir: the folder.
        kind: "states", "controls" or "curve".
        name: the controller's or run's name (agents.names.display_name; characters other than letters,
            digits, "-" and "." become "_").
        task: the task flown, or None.
        start_ned: the NED start offset (3,) [m], or None.
    """
    parts = [kind, re.sub(r"[^A-Za-z0-9.-]+", "_", name).strip("_")]
    if task:
        parts.append(task)
    if start_ned is not None:
        parts.append("_".join(f"{float(v):g}" for v in start_ned))
    return Path(out_dir) / ("_".join(parts) + ".png")


def rolling_mean(values: np.ndarray, weights: np.ndarray, window: int) -> np.ndarray:
    """The weighted mean of the last `window` values at every index (fewer at the start): one point per row."""
    wv = np.cumsum(np.concatenate([[0.0], values * weights]))
    w = np.cumsum(np.concatenate([[0.0], weights]))
    low = np.maximum(np.arange(1, len(values) + 1) - window, 0)
    high = np.arange(1, len(values) + 1)
    return (wv[high] - wv[low]) / np.maximum(w[high] - w[low], 1e-12)


def plot_training_curve(
    rows: Sequence[Mapping[str, float]],
    out_png: str | Path,
    window: int = 10,
    evals: Sequence[Mapping] = (),
    title: str = "SAC training",
) -> Path:
    """Episode return during training with its rolling mean and +-1 std (thesis figure 4.5), and the 27-start
    success of each evaluation on a second axis.

    Args:
        rows: a run's returns.csv rows as agents.sac.logs.read_returns parses them (frames, episodes,
            mean_return, std_return, ...), one per collection iteration that finished episodes.
        out_png: where to write the PNG.
        window: iterations in the rolling mean (weighted by their episodes; with short collections an
            iteration finishes at most one episode, so the spread is taken over `window` iterations).
        evals: the run's evals.jsonl rows ({"frames", "summary": {"success", "total"}}), or none.
        title: the figure's title (the run's or policy's name, not a path).
    """
    if not rows:
        raise ValueError("no finished episodes to plot")
    frames = np.array([r["frames"] for r in rows], dtype=float)
    n = np.array([float(r["episodes"]) for r in rows])
    mean = np.array([float(r["mean_return"]) for r in rows])
    second = np.array([float(r["std_return"]) ** 2 for r in rows]) + mean**2  # E[R^2] per row
    r_mean = rolling_mean(mean, n, window)
    r_std = np.sqrt(np.maximum(rolling_mean(second, n, window) - r_mean**2, 0.0))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(frames, mean, lw=0.6, alpha=0.4, color="tab:blue", label="episode return")
    ax.fill_between(frames, r_mean - r_std, r_mean + r_std, alpha=0.3, color="tab:orange", label="+-1 std")
    ax.plot(frames, r_mean, lw=2, color="tab:orange", label=f"rolling mean of {window} iterations")
    ax.set_xlabel("environment frames")
    ax.set_ylabel("episode return (training reward)")
    ax.set_title(f"{title}: return per iteration, 27-start success per evaluation")
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if evals:
        total = max(int(e["summary"]["total"]) for e in evals)
        success = ax.twinx()
        success.plot([e["frames"] for e in evals], [e["summary"]["success"] for e in evals], "o-", ms=3,
                     color="tab:green", label=f"evaluation: successes of {total}")  # fmt: skip
        success.set_ylim(-0.5, total + 0.5)
        success.set_ylabel(f"evaluation successes (of {total} starts)")
        more_handles, more_labels = success.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    ax.legend(handles, labels, loc="lower right")
    return _save(fig, out_png)


def plot_states(time_s: np.ndarray, state: np.ndarray, out_png: str | Path, title: str = "") -> Path:
    """The 16 states against time, one panel each (thesis figure 4.6)."""
    units = ["m/s"] * 3 + ["rad/s"] * 3 + ["rad"] * 3 + ["m"] * 3 + ["rad"] * 4
    fig, axes = plt.subplots(4, 4, figsize=(14, 9), sharex=True)
    for i, ax in enumerate(axes.flat):
        ax.plot(time_s, state[:, i], lw=1.2)
        ax.set_title(f"{STATE_NAMES[i]} [{units[i]}]", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "states")
    fig.tight_layout()
    return _save(fig, out_png)


def plot_controls(time_s: np.ndarray, controls: np.ndarray, out_png: str | Path, title: str = "") -> Path:
    """The 4 control inputs against time (thesis figure 4.7); time_s has one more sample than controls."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for i, ax in enumerate(axes):
        ax.step(time_s[:-1], controls[:, i], where="post", lw=1.2)
        ax.set_ylabel(f"{INPUT_NAMES[i]} [rad]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "controls")
    fig.tight_layout()
    return _save(fig, out_png)
