"""Matplotlib figures of the thesis: states and controls of a flight (4.6, 4.7), return per iteration (4.5)."""

from __future__ import annotations

import io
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


def plot_training_curve(rows: Sequence[Mapping[str, float]], out_png: str | Path, window: int = 10) -> Path:
    """Episode return during training: mean and +-1 std per group of iterations (thesis figure 4.5).

    Args:
        rows: a run's returns.csv rows as agents.sac.logs.read_returns parses them (frames, episodes,
            mean_return, std_return, ...), one per collection iteration that finished episodes.
        out_png: where to write the PNG.
        window: rows pooled into each plotted point (with short collections an iteration finishes at most
            one episode, so the spread is taken over the episodes of `window` consecutive iterations).
    """
    if not rows:
        raise ValueError("no finished episodes to plot")
    frames = np.array([r["frames"] for r in rows])
    n = np.array([float(r["episodes"]) for r in rows])
    mean = np.array([float(r["mean_return"]) for r in rows])
    second = np.array([float(r["std_return"]) ** 2 for r in rows]) + mean**2  # E[R^2] per row
    groups = [slice(i, i + window) for i in range(0, len(rows), window)]
    g_frames = np.array([frames[g][-1] for g in groups])
    g_mean = np.array([np.average(mean[g], weights=n[g]) for g in groups])
    g_std = np.sqrt(np.maximum([np.average(second[g], weights=n[g]) for g in groups] - g_mean**2, 0.0))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(frames, mean, lw=0.6, alpha=0.4, color="tab:blue", label="episode return")
    ax.fill_between(g_frames, g_mean - g_std, g_mean + g_std, alpha=0.3, color="tab:orange", label="+-1 std")
    ax.plot(g_frames, g_mean, lw=2, color="tab:orange", label=f"mean over {window} iterations")
    ax.set_xlabel("environment frames")
    ax.set_ylabel("episode return (training reward)")
    ax.set_title("SAC training: return per iteration")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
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
