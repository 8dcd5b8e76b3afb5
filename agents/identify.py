"""Identification: an airframe's parameters estimated from flight logs by output error (docs/identification.md).

Multiple shooting: the logs are cut into windows of `window_steps` control steps. Each window starts from its
logged state and flies its logged controls (and wind, where the log has it) on the simulator itself, N
windows at once in one `heli_mj.batched.BatchedHelicopter`: the model is `aero`'s, integrated as every
flight is, with no second copy of the equations. The residual is the predicted minus the logged state over
each window, every state divided by its sensor sigma; `scipy.optimize.least_squares` minimises it over the
chosen parameters. Their Jacobian comes from one batched flight of every window under each parameter's
perturbation. The standard errors and correlations are those of the Gauss-Newton covariance
s^2 (J^T J)^-1 at the estimate; a pair correlated past CORRELATION_LIMIT is reported as not told apart by
these logs, a rank-deficient J (too little excitation) refused in one line.

Every fifth block of 2 s (HOLDOUT_EVERY, VALIDATION_STEPS) is held out of the fit; `validate` flies each held-out
block open loop from its logged start and reports the position and attitude error at its end, on the fitted
and on the base airframe, beside what the sensor noise alone explains.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

import aero
from aero.state import EULER, FLAPPING, POSITION_NED, STATE_SIZE
from heli_mj.airframe import AIRFRAME_OFFSETS, AIRFRAME_SCALED
from heli_mj.batched import MAX_HELICOPTERS, BatchedHelicopter
from heli_mj.flight_log import FlightLog, LogError

FITTABLE = (*AIRFRAME_SCALED, *AIRFRAME_OFFSETS)
"""The parameters a fit can estimate: those the batched host flies per helicopter (heli_mj.airframe)."""
DEFAULT_FIT = (
    "lift_slope_per_rad",
    "tail_lift_slope_per_rad",
    "flap_time_constant_s",
    "hub_stiffness_nmprad",
    "collective_offset_rad",
    "lateral_offset_rad",
    "longitudinal_offset_rad",
)
"""What `heli identify` estimates unless told (--fit): the rotors' lift slopes, the flapping time constant,
the hub stiffness and the rigging offsets. The mass is weighed and the inertias swung (docs/airframes.md):
from hover logs each inertia is confounded with the hub stiffness (both set the roll and pitch response to
flapping: correlation 0.99999 in a fit of both), the mass with the lift slope; the rotor speed is read off a
tachometer; the fuselage's flat-plate areas are barely excited at hover speeds."""
OFFSET_SCALE_RAD = 0.01
"""The step of a rigging offset's fit variable [rad] (the others are fitted as log-ratios to the base)."""
STATE_SIGMA_DEFAULT = np.array([0.05] * 3 + [0.01] * 3 + [0.01] * 3 + [0.02] * 3 + [0.005] * 4)
"""Each state's residual scale where the log names no sensor noise: heli_mj.sensors' `typical` sigmas in
docs/MODEL.md's state order (velocity m/s, rates rad/s, angles rad, position m, flapping rad)."""
FITTED_STATES = np.r_[0:9, FLAPPING]
"""The states whose prediction error is fitted: velocities, rates, angles, flapping (position is their
integral and adds nothing but drift)."""
CORRELATION_LIMIT = 0.95
"""Two estimates correlated past this are reported as not told apart by the logs."""
CONDITION_LIMIT = 1e10
"""The largest condition number of the scaled J^T J accepted: beyond it the logs excite too little."""
EXCITATION_STEP = 0.1
"""A fit variable's change (10 % of a scaled parameter, 0.001 rad of an offset) that must move the scaled
residuals by at least one sigma: less, and the logs say nothing about it."""
WINDOW_STEPS = 10
"""Control steps per fitted window (0.3 s at 0.03 s: shorter than the unstable hover mode's doubling)."""
HOLDOUT_EVERY = 5
"""Every fifth 2 s block of the logs is held out of the fit, for validation."""
FIT_RANGE = 0.5
"""The bound of a scaled parameter's fit variable: within exp(+-0.5) (0.61-1.65x) of its base."""
OFFSET_RANGE_RAD = 0.03
"""The bound of a rigging offset: within +-0.03 rad (1.7 deg) of its base (heli_mj.airframe draws +-0.01 at
the benchmark's spread)."""
VERBOSE = 0
VALIDATION_STEPS = 66
"""Control steps of a validation flight (about 2 s)."""


@dataclass
class Fit:
    """The result of a fit.

    Attributes:
        params: the base airframe with the estimates in place.
        names: the fitted parameters.
        estimate: (p,) their estimates [their units].
        std_error: (p,) their standard errors [their units].
        correlation: (p, p) the estimates' correlation matrix.
        cost_before, cost_after: half the sum of squared scaled residuals at the base and at the estimate.
        windows: windows fitted.
        samples: scaled residuals fitted.
    """

    params: aero.HeliParams
    names: tuple[str, ...]
    estimate: np.ndarray
    std_error: np.ndarray
    correlation: np.ndarray
    cost_before: float
    cost_after: float
    windows: int
    samples: int

    def confounded(self) -> list[tuple[str, str, float]]:
        """The pairs of estimates correlated past CORRELATION_LIMIT, with their correlation."""
        p = len(self.names)
        return [
            (self.names[i], self.names[j], float(self.correlation[i, j]))
            for i in range(p)
            for j in range(i + 1, p)
            if abs(self.correlation[i, j]) > CORRELATION_LIMIT
        ]


@dataclass
class Windows:
    """Windows cut from logs, stacked: start states (W, 16), controls (W, k, 4), logged states (W, k, 16),
    winds (W, 3) held over each window [SI]."""

    start: np.ndarray
    controls: np.ndarray
    logged: np.ndarray
    wind_ned: np.ndarray


def aligned(log: FlightLog) -> FlightLog:
    """The log with its sensor delay taken out (`sensor_delay_steps` in its header): state row k then is the
    state at time_s[k], which the controls of row k act on."""
    delay = int(log.meta.get("sensor_delay_steps", 0) or 0)
    if delay <= 0:
        return log
    n = len(log.controls) - delay
    return dataclasses.replace(
        log,
        time_s=log.time_s[: n + 1],
        state=log.state[delay:],
        controls=log.controls[:n],
        wind_ned=None if log.wind_ned is None else log.wind_ned[: n + 1],
    )


def held_out_blocks(n_steps: int, first_block: int) -> list[int]:
    """The first control step of each held-out block of a log of n_steps control steps: blocks of
    VALIDATION_STEPS, numbered on from first_block across the logs, every HOLDOUT_EVERY-th held out from the
    third on (so a log of 6 s or more holds one out)."""
    return [
        b * VALIDATION_STEPS
        for b in range(n_steps // VALIDATION_STEPS)
        if (first_block + b) % HOLDOUT_EVERY == HOLDOUT_EVERY // 2
    ]


def cut_windows(logs: Sequence[FlightLog], steps: int, held_out: bool) -> Windows:
    """Windows of `steps` control steps: with held_out, one at the start of each held-out block (of at most
    VALIDATION_STEPS steps); otherwise every `steps` samples outside the held-out blocks (the fit's)."""
    parts: list[tuple] = []
    blocks = 0
    for log in map(aligned, logs):
        n = len(log.controls)
        wind = log.wind_ned if log.wind_ned is not None else np.zeros((len(log.time_s), 3))
        out = held_out_blocks(n, blocks)
        blocks += n // VALIDATION_STEPS
        if held_out:
            starts = out
        else:
            free = np.ones(n, dtype=bool)
            for s in out:
                free[s : s + VALIDATION_STEPS] = False
            starts = [s for s in range(0, n - steps + 1, steps) if free[s : s + steps].all()]
        for s in starts:
            parts.append(
                (log.state[s], log.controls[s : s + steps], log.state[s + 1 : s + steps + 1], wind[s])
            )
    if not parts:
        what = "held-out flight" if held_out else "window"
        raise LogError(f"the logs hold no {what} of {steps} control steps; give longer logs (6 s or more)")
    start, controls, logged, wind = (np.array(x) for x in zip(*parts, strict=True))
    return Windows(start, controls, logged, wind)


def fly_windows(
    windows: Windows,
    airframes: Sequence[aero.HeliParams],
    substeps: int,
    starts: Sequence[np.ndarray] | None = None,
) -> np.ndarray:
    """The predicted states (len(airframes), W, k, 16): every window flown on every airframe (run r from
    starts[r] (W, 16), default the windows' logged starts), in chunks of at most MAX_HELICOPTERS."""
    w, k = windows.controls.shape[:2]
    starts = [windows.start] * len(airframes) if starts is None else starts
    jobs = [(a, i) for a in range(len(airframes)) for i in range(w)]
    out = np.empty((len(airframes), w, k, STATE_SIZE))
    for lo in range(0, len(jobs), MAX_HELICOPTERS):
        chunk = jobs[lo : lo + MAX_HELICOPTERS]
        host = BatchedHelicopter(len(chunk), airframes[0])
        index = np.arange(len(chunk))
        host.set_airframes(index, [airframes[a] for a, _ in chunk])
        airframe_of, windows_of = (np.array(x) for x in zip(*chunk, strict=True))
        host.set_state(index, np.array([starts[a][i] for a, i in chunk]))
        host.set_wind_ned(windows.wind_ned[windows_of], index)
        for step in range(k):
            host.set_controls(windows.controls[windows_of, step], index)
            host.step(substeps)
            out[airframe_of, windows_of, step] = host.state()
    return out


def state_error(predicted: np.ndarray, logged: np.ndarray) -> np.ndarray:
    """predicted - logged (..., 16), the Euler angles' difference wrapped into [-pi, pi)."""
    error = predicted - logged
    error[..., EULER] = (error[..., EULER] + np.pi) % (2 * np.pi) - np.pi
    return error


INERTIAS = ("ixx_kgm2", "iyy_kgm2", "izz_kgm2")


def with_values(base: aero.HeliParams, names: Sequence[str], z: np.ndarray) -> aero.HeliParams:
    """base with the fit variables z applied: log-ratios for scaled parameters, OFFSET_SCALE_RAD steps for
    the rigging offsets. An inertia past the triangle inequality (the Evolution-EX's sits on it: Izz = Ixx +
    Iyy) is brought back onto it, the largest moment cut to the sum of the other two, so that the cost is
    defined, and continuous, everywhere."""
    changes = {}
    for name, zi in zip(names, z, strict=True):
        if name in AIRFRAME_OFFSETS:
            changes[name] = float(getattr(base, name) + OFFSET_SCALE_RAD * zi)
        else:
            changes[name] = float(getattr(base, name) * np.exp(zi))
    moments = [changes.get(n, getattr(base, n)) for n in INERTIAS]
    k = int(np.argmax(moments))
    rest = sum(m for j, m in enumerate(moments) if j != k)
    if moments[k] > rest:
        changes[INERTIAS[k]] = rest
    return dataclasses.replace(base, **changes)


def checked_names(names: Sequence[str]) -> tuple[str, ...]:
    """The names to fit, each one FITTABLE, none twice.

    Raises:
        ValueError: an unknown or unfittable name, named.
    """
    names = tuple(names)
    fields = {f.name for f in dataclasses.fields(aero.HeliParams)}
    for name in names:
        if name not in FITTABLE:
            what = (
                "not a parameter" if name not in fields else "not one the batched host varies per helicopter"
            )
            raise ValueError(f"--fit {name}: {what}; choose from {', '.join(FITTABLE)}")
    if len(set(names)) != len(names) or not names:
        raise ValueError("--fit: name each parameter once, at least one")
    return names


def substeps_of(logs: Sequence[FlightLog]) -> int:
    """Physics steps per control step of these logs (their sample interval over MuJoCo's timestep)."""
    timestep_s = BatchedHelicopter(1).timestep
    step_s = {round(log.control_step_s, 9) for log in logs}
    if len(step_s) != 1:
        raise LogError(f"the logs have different control steps {sorted(step_s)} s; fit them separately")
    n = step_s.pop() / timestep_s
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise LogError(
            f"a control step of {n * timestep_s} s is not a whole number of {timestep_s} s physics steps"
        )
    return round(n)


def fit(
    logs: Sequence[FlightLog],
    base: aero.HeliParams,
    names: Sequence[str] = DEFAULT_FIT,
    sigma_by_state: np.ndarray | None = None,
    window_steps: int = WINDOW_STEPS,
    max_evaluations: int = 30,
) -> Fit:
    """Estimate `names` of base from the logs (output error over short windows, see the module docstring).

    Raises:
        ValueError: an unknown parameter name.
        LogError: logs too short, or too little excitation to tell the parameters apart.
    """
    names = checked_names(names)
    sigma = STATE_SIGMA_DEFAULT if sigma_by_state is None else np.maximum(np.asarray(sigma_by_state), 1e-6)
    substeps = substeps_of(logs)
    windows = cut_windows(logs, window_steps, held_out=False)
    scale = 1.0 / sigma[FITTED_STATES]

    def residual_of(predicted: np.ndarray) -> np.ndarray:
        error = state_error(predicted, windows.logged[None])[..., FITTED_STATES] * scale
        return error.reshape(len(predicted), -1)

    # With sensor noise the windows' start states are estimated too, each within its sigma of the logged one
    # (a prior residual per estimated state): a noisy start otherwise biases the parameters.
    noisy = np.flatnonzero(sigma_by_state > 0) if sigma_by_state is not None else np.array([], dtype=int)
    p, w, e = len(names), len(windows.start), len(noisy)
    h, h_state = 1e-4, 1e-3  # difference steps: 0.01 % of a scaled parameter; 0.001 sigma of a start state
    cache: dict[bytes, tuple[np.ndarray, scipy.sparse.csr_matrix]] = {}

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, scipy.sparse.csr_matrix]:
        key = x.tobytes()
        if key not in cache:
            z, delta = x[:p], x[p:].reshape(w, e)
            start = windows.start.copy()
            start[:, noisy] += delta * sigma[noisy]
            steps = np.array([h if _feasible(base, names, z + h * u) else -h for u in np.eye(p)])
            airframes = [with_values(base, names, z)]
            airframes += [with_values(base, names, z + dz) for dz in np.diag(steps)]
            starts = [start] * (1 + p)
            for j in noisy:
                moved = start.copy()
                moved[:, j] += h_state * sigma[j]
                airframes.append(airframes[0])
                starts.append(moved)
            r = residual_of(fly_windows(windows, airframes, substeps, starts))
            cache.clear()
            cache[key] = (np.concatenate([r[0], delta.ravel()]), _jacobian(r, steps, h_state, w, e))
        return cache[key]

    x0 = np.zeros(p + w * e)
    bound = np.array(
        [OFFSET_RANGE_RAD / OFFSET_SCALE_RAD if n in AIRFRAME_OFFSETS else FIT_RANGE for n in names]
    )
    bound = np.concatenate([bound, np.full(w * e, np.inf)])
    r0, j0 = evaluate(x0)
    _refuse_unexcited(j0[:, :p].toarray(), names)
    solution = scipy.optimize.least_squares(
        lambda x: evaluate(x)[0],
        x0,
        jac=lambda x: evaluate(x)[1],
        bounds=(-bound, bound),
        x_scale="jac",
        max_nfev=max_evaluations,
        verbose=VERBOSE,
    )
    r, jac = evaluate(solution.x)
    params = with_values(base, names, solution.x[:p])
    estimate = np.array([getattr(params, n) for n in names])
    dof = max(r.size - len(solution.x), 1)
    dense = jac.toarray()
    cov_z = (float(r @ r) / dof * np.linalg.pinv(dense.T @ dense))[:p, :p]
    d_value_dz = np.array(
        [OFFSET_SCALE_RAD if n in AIRFRAME_OFFSETS else v for n, v in zip(names, estimate, strict=True)]
    )
    std_z = np.sqrt(np.clip(np.diag(cov_z), 0.0, None))
    correlation = cov_z / np.outer(std_z, std_z).clip(1e-300)
    return Fit(
        params=params,
        names=names,
        estimate=estimate,
        std_error=np.abs(d_value_dz) * std_z,
        correlation=correlation,
        cost_before=0.5 * float(r0 @ r0),
        cost_after=0.5 * float(r @ r),
        windows=len(windows.start),
        samples=r.size,
    )


def _jacobian(r: np.ndarray, steps: np.ndarray, h_state: float, w: int, e: int) -> scipy.sparse.csr_matrix:
    """The sparse Jacobian of [window residuals; start-state priors] from the runs' residuals r (1 + p + e,
    W * k * s): dense parameter columns, then W blocks of e start-state columns (each window's residual
    depends on its own start only) over an identity for the priors."""
    p = len(steps)
    base, rows_per_window = r[0], r.shape[1] // w
    param = (r[1 : 1 + p] - base) / steps[:, None]  # (p, W k s)
    blocks = [scipy.sparse.csr_matrix(param.T)]
    if e:
        state = ((r[1 + p :] - base) / h_state).reshape(e, w, rows_per_window)  # (e, W, k s)
        data = state.transpose(1, 2, 0).ravel()  # window, row, state
        rows = np.repeat(np.arange(w * rows_per_window), e)
        cols = (
            (np.arange(w)[:, None, None] * e + np.arange(e)[None, None, :]).repeat(rows_per_window, 1).ravel()
        )
        blocks = [
            scipy.sparse.hstack(
                [blocks[0], scipy.sparse.csr_matrix((data, (rows, cols)), shape=(len(base), w * e))]
            )
        ]
        prior = scipy.sparse.hstack([scipy.sparse.csr_matrix((w * e, p)), scipy.sparse.identity(w * e)])
        blocks.append(prior)
    return scipy.sparse.vstack(blocks).tocsr()


def _feasible(base: aero.HeliParams, names: Sequence[str], z: np.ndarray) -> bool:
    """Whether z's inertias keep the triangle inequality without with_values' projection (the Jacobian's
    difference steps go the other way where they would not)."""
    moments = [
        getattr(base, n) * np.exp(z[names.index(n)]) if n in names else getattr(base, n) for n in INERTIAS
    ]
    return 2 * max(moments) <= sum(moments)


def _refuse_unexcited(jac: np.ndarray, names: Sequence[str]) -> None:
    """Refuse a fit whose logs cannot tell its parameters apart: a parameter whose EXCITATION_STEP moves the
    scaled residuals by less than one sensor sigma in all, or an information matrix J^T J beyond
    CONDITION_LIMIT (named: the pair most nearly dependent)."""
    norms = np.linalg.norm(jac, axis=0)
    dead = [n for n, v in zip(names, norms, strict=True) if not v * EXCITATION_STEP >= 1.0]
    if dead:
        raise LogError(
            f"too little excitation: a {EXCITATION_STEP:.0%} change of {', '.join(dead)} moves these logs by "
            "less than their sensor noise (fly `heli eval --excite`)"
        )
    unit = jac / norms
    info = unit.T @ unit
    if np.linalg.cond(info) > CONDITION_LIMIT:
        corr = info.copy()
        np.fill_diagonal(corr, 0.0)
        i, j = np.unravel_index(np.argmax(np.abs(corr)), corr.shape)
        raise LogError(
            f"too little excitation: {names[i]} and {names[j]} cannot be told apart from these logs "
            "(fly a multistep on more axes, or fit one of them)"
        )


@dataclass
class Validation:
    """Open-loop flights of the held-out windows: RMS position error [m] and attitude error [rad] at their
    end, for the fitted model, the base one, and what the sensor noise alone explains."""

    windows: int
    duration_s: float
    position_rms_m: float
    attitude_rms_rad: float
    base_position_rms_m: float
    base_attitude_rms_rad: float
    noise_position_m: float
    noise_attitude_rad: float


def validate(
    logs: Sequence[FlightLog],
    fitted: aero.HeliParams,
    base: aero.HeliParams,
    sigma_by_state: np.ndarray | None = None,
    steps: int = VALIDATION_STEPS,
) -> Validation:
    """Fly the held-out windows of `steps` control steps open loop on the fitted and the base airframe."""
    sigma = np.zeros(STATE_SIZE) if sigma_by_state is None else np.asarray(sigma_by_state, dtype=float)
    substeps = substeps_of(logs)
    windows = cut_windows(logs, steps, held_out=True)
    error = state_error(fly_windows(windows, [fitted, base], substeps)[:, :, -1], windows.logged[None, :, -1])

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(x**2, axis=-1))))

    pos, att = POSITION_NED, slice(EULER.start, EULER.stop)
    return Validation(
        windows=len(windows.start),
        duration_s=steps * logs[0].control_step_s,
        position_rms_m=rms(error[0][:, pos]),
        attitude_rms_rad=rms(error[0][:, att]),
        base_position_rms_m=rms(error[1][:, pos]),
        base_attitude_rms_rad=rms(error[1][:, att]),
        noise_position_m=float(np.sqrt(2 * np.sum(sigma[POSITION_NED] ** 2))),
        noise_attitude_rad=float(np.sqrt(2 * np.sum(sigma[att] ** 2))),
    )
