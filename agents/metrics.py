"""Evaluation metrics for one flight and a set of flights (docs/DESIGN.md, "Evaluation").

Every value returned is a plain Python float, int, bool, list or None (never a numpy type, never NaN), so the
dicts can go straight into the `heli eval --json` document.
"""

from __future__ import annotations

import math

import numpy as np

from aero.state import POSITION_NED, PSI
from heli_mj.flight import FlightRecord

SUCCESS_RADIUS_M = 0.1
"""Largest position error |X - X_set|_2 that counts as on the set-point [m]."""
SUCCESS_YAW_DEG = 5.0
"""Largest |psi| that counts as on heading [deg]."""
SUCCESS_WINDOW_S = 2.0
"""Length of the final window over which a successful flight holds both tolerances [s]."""

GOOD_SETTLE_RATIO = 1.5
"""A good hover: 27/27 with a max settle time at most this many times LQR's."""

_TIME_EPS_S = 1e-9
"""Slack on sample times, so that float noise in time_s does not drop the window's boundary sample [s]."""
_TOL_EPS = 1e-12
"""Slack on the tolerances, so that a value equal to a bound up to rounding still counts as inside it."""


def _float_or_none(value: float) -> float | None:
    """Return value as a Python float, or None where it is not finite."""
    value = float(value)
    return value if math.isfinite(value) else None


def wrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi).

    Args:
        angle_rad: angles of any shape [rad].

    Returns:
        The same angles wrapped to [-pi, pi) [rad]; non-finite entries stay non-finite.
    """
    with np.errstate(invalid="ignore"):
        return (np.asarray(angle_rad, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def position_error_m(flight: FlightRecord) -> np.ndarray:
    """Position error e = |X - X_set|_2 at every sample.

    Args:
        flight: the episode.

    Returns:
        (n + 1,) position error [m].
    """
    err = np.asarray(flight.state, dtype=float)[:, POSITION_NED] - np.asarray(
        flight.setpoint_ned, dtype=float
    )
    return np.linalg.norm(err, axis=1)


def _settle_index(e_m: np.ndarray) -> int | None:
    """Index of the first sample from which e stays within SUCCESS_RADIUS_M to the end; None if none."""
    outside = ~(e_m <= SUCCESS_RADIUS_M + _TOL_EPS)  # a NaN error counts as outside
    if e_m.size == 0 or outside[-1]:
        return None
    bad = np.flatnonzero(outside)
    return int(bad[-1]) + 1 if bad.size else 0


def _overshoot_m(flight: FlightRecord) -> float:
    """Largest distance past the set-point, away from the start, along any axis the start was off [m]."""
    start = np.asarray(flight.start_ned, dtype=float)
    err = np.asarray(flight.state, dtype=float)[:, POSITION_NED] - np.asarray(
        flight.setpoint_ned, dtype=float
    )
    overshoot = 0.0
    for i in range(3):
        if start[i] == 0.0:
            continue
        past = -np.sign(start[i]) * err[:, i]
        past = past[np.isfinite(past)]
        if past.size:
            overshoot = max(overshoot, float(np.max(past)))
    return overshoot


def episode_metrics(flight: FlightRecord) -> dict:
    """Metrics of one episode, as one entry of `heli eval --json`'s "episodes" list.

    Args:
        flight: the episode (n control steps, n + 1 samples).

    Returns:
        A dict with keys:
            start: the start offset from the set-point, 3 floats [m].
            crashed: whether the episode ended by a crash.
            success: not crashed, and over the last SUCCESS_WINDOW_S of the flight (samples with
                t >= t_end - SUCCESS_WINDOW_S) every e <= SUCCESS_RADIUS_M and every |psi| <= SUCCESS_YAW_DEG
                (bounds inclusive). A flight shorter than the window is never a success.
            settle_time_s: the earliest sample time (from time_s[0]) after which e stays <= SUCCESS_RADIUS_M
                to the end [s]; None if the flight crashed or ends outside the radius.
            final_position_error_m: e at the last sample [m]; None if not finite.
            max_yaw_error_deg: max |psi| over the flight, psi wrapped to [-pi, pi) [deg]; over the finite
                samples, None if there are none.
            overshoot_m: max over the axes i with start_ned[i] != 0 of max_t max(0, -sign(start_i) err_i(t)),
                err = X - X_set [m]; 0.0 when the start is the set-point.
            control_effort: mean over the n steps of |U_k - U_trim|_2 [rad]; 0.0 when n = 0.
            chatter: mean over k = 1..n-1 of |U_k - U_(k-1)|_1 [rad per step]; 0.0 when n < 2.
            return: sum of the rewards; None if not finite.
            window_max_position_error_m, window_max_yaw_error_deg: the largest e [m] and |psi| [deg] over the
                success window (the episode's margin: a success has them within SUCCESS_RADIUS_M and
                SUCCESS_YAW_DEG); None if the flight crashed or is shorter than the window.
    """
    time_s = np.asarray(flight.time_s, dtype=float)
    e_m = position_error_m(flight)
    psi_abs = np.abs(wrap_angle(np.asarray(flight.state, dtype=float)[:, PSI]))
    crashed = bool(flight.crashed)

    success = False
    window_e_m = window_psi_deg = None
    if not crashed and time_s.size and time_s[-1] - time_s[0] >= SUCCESS_WINDOW_S - _TIME_EPS_S:
        window = time_s >= time_s[-1] - SUCCESS_WINDOW_S - _TIME_EPS_S
        success = bool(
            np.all(e_m[window] <= SUCCESS_RADIUS_M + _TOL_EPS)
            and np.all(psi_abs[window] <= math.radians(SUCCESS_YAW_DEG) + _TOL_EPS)
        )
        window_e_m = _float_or_none(np.max(e_m[window]))
        window_psi_deg = _float_or_none(np.degrees(np.max(psi_abs[window])))

    settle_time_s = None
    if not crashed:
        k = _settle_index(e_m)
        if k is not None:
            settle_time_s = float(time_s[k] - time_s[0])

    finite_psi = psi_abs[np.isfinite(psi_abs)]
    max_yaw_error_deg = float(np.degrees(np.max(finite_psi))) if finite_psi.size else None

    controls = np.asarray(flight.controls, dtype=float).reshape(-1, 4)
    trim = np.asarray(flight.trim_controls, dtype=float).reshape(4)
    n = controls.shape[0]
    control_effort = float(np.mean(np.linalg.norm(controls - trim, axis=1))) if n else 0.0
    chatter = float(np.mean(np.sum(np.abs(np.diff(controls, axis=0)), axis=1))) if n >= 2 else 0.0

    return {
        "start": [float(v) for v in np.asarray(flight.start_ned, dtype=float).reshape(3)],
        "crashed": crashed,
        "success": success,
        "settle_time_s": settle_time_s,
        "final_position_error_m": _float_or_none(e_m[-1]) if e_m.size else None,
        "max_yaw_error_deg": max_yaw_error_deg,
        "overshoot_m": _overshoot_m(flight),
        "control_effort": _float_or_none(control_effort),
        "chatter": _float_or_none(chatter),
        "return": _float_or_none(np.sum(np.asarray(flight.reward, dtype=float))),
        "window_max_position_error_m": window_e_m,
        "window_max_yaw_error_deg": window_psi_deg,
    }


def margin_ratio(episode: dict) -> float:
    """How much of the success tolerances an episode used over its success window: max(e / SUCCESS_RADIUS_M,
    |psi| / SUCCESS_YAW_DEG), <= 1 for a success; inf for a crash or a flight without a window."""
    e_m, psi_deg = episode.get("window_max_position_error_m"), episode.get("window_max_yaw_error_deg")
    if episode.get("crashed") or e_m is None or psi_deg is None:
        return math.inf
    return max(e_m / SUCCESS_RADIUS_M, psi_deg / SUCCESS_YAW_DEG)


def _present(episodes: list[dict], key: str) -> list[float]:
    """The non-None values of key over the episodes."""
    return [float(ep[key]) for ep in episodes if ep.get(key) is not None]


def summarize(episodes: list[dict]) -> dict:
    """Summary of a set of episodes, as `heli eval --json`'s "summary".

    Args:
        episodes: dicts from `episode_metrics`.

    Returns:
        A dict with keys:
            success: number of successful episodes.
            total: number of episodes.
            success_rate: success / total; None when there are no episodes.
            max_settle_time_s, mean_settle_time_s: max and mean over the episodes that have a settle
                time [s]; None if none has.
            max_yaw_error_deg: max over the episodes [deg].
            mean_chatter: mean chatter [rad per step].
            mean_return: mean return.
            median_final_position_error_m: median final position error [m].
            worst_window_position_error_m, worst_window_yaw_error_deg: the largest window error [m] and
                heading error [deg] over the successful episodes: how close a success came to failing.
        Each statistic is taken over the episodes where the value is not None, and is None if there is none.
    """
    total = len(episodes)
    success = sum(1 for ep in episodes if ep.get("success"))
    settle = _present(episodes, "settle_time_s")
    yaw = _present(episodes, "max_yaw_error_deg")
    chatter = _present(episodes, "chatter")
    returns = _present(episodes, "return")
    final_err = _present(episodes, "final_position_error_m")
    return {
        "success": success,
        "total": total,
        "success_rate": success / total if total else None,
        "max_settle_time_s": max(settle) if settle else None,
        "mean_settle_time_s": float(np.mean(settle)) if settle else None,
        "max_yaw_error_deg": max(yaw) if yaw else None,
        "mean_chatter": float(np.mean(chatter)) if chatter else None,
        "mean_return": float(np.mean(returns)) if returns else None,
        "median_final_position_error_m": float(np.median(final_err)) if final_err else None,
        **worst_margins(episodes),
    }


def worst_margins(episodes: list[dict]) -> dict:
    """The successful episodes' largest window position error [m] and heading error [deg] (None if none)."""
    won = [ep for ep in episodes if ep.get("success")]
    e_m, psi_deg = _present(won, "window_max_position_error_m"), _present(won, "window_max_yaw_error_deg")
    return {
        "worst_window_position_error_m": max(e_m) if e_m else None,
        "worst_window_yaw_error_deg": max(psi_deg) if psi_deg else None,
    }


def wilson_interval(successes: int, total: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate (scipy's `binomtest(...).proportion_ci`).

    Args:
        successes: successful episodes (0..total).
        total: episodes (>= 1).
        confidence: the interval's confidence level.

    Returns:
        (low, high) bounds of the success rate, in [0, 1].
    """
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(total)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def many_summary(episodes: list[dict]) -> dict:
    """`summarize` plus what a set of many episodes (many seeds, many airframes) is reported by.

    Returns:
        `summarize`'s keys and:
            crashes: number of crashed episodes.
            success_rate_ci95: the success rate's 95 % Wilson interval [low, high]; None without episodes.
            median_settle_time_s, p90_settle_time_s: over the episodes that settle [s].
            p90_final_position_error_m: 90th percentile of the final position error [m].
            worst: the episode with the largest `margin_ratio` (a failure before any success): its seed
                (where the episodes carry one), start, success and window errors.
    """
    summary = summarize(episodes)
    settle = _present(episodes, "settle_time_s")
    final = _present(episodes, "final_position_error_m")
    total = len(episodes)
    worst = max(episodes, key=margin_ratio, default=None)
    summary.update(
        crashes=sum(1 for ep in episodes if ep.get("crashed")),
        success_rate_ci95=list(wilson_interval(summary["success"], total)) if total else None,
        median_settle_time_s=float(np.median(settle)) if settle else None,
        p90_settle_time_s=_percentile(settle, 90),
        p90_final_position_error_m=_percentile(final, 90),
        worst=None if worst is None else {
            k: worst.get(k) for k in ("seed", "start", "success", "crashed", "final_position_error_m",
                                      "window_max_position_error_m", "window_max_yaw_error_deg")
        },
    )  # fmt: skip
    return summary


def margin_text(summary: dict) -> str:
    """The summary's worst margin in words: "worst success 0.081 m of 0.1 m, 3.9 of 5 deg"."""
    e_m, psi_deg = summary.get("worst_window_position_error_m"), summary.get("worst_window_yaw_error_deg")
    if e_m is None or psi_deg is None:
        return "no success"
    return f"worst success {e_m:.3f} m of {SUCCESS_RADIUS_M:g} m, {psi_deg:.1f} of {SUCCESS_YAW_DEG:g} deg"
