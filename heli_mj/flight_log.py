"""Flight logs: one CSV row per control step, SI units and frames in the column names (docs/identification.md).

A log holds what a flight computer records: the time, the 16 states of docs/MODEL.md as measured (or true, for
a simulator log with perfect sensors), the four commands as applied from that row's time to the next row's
(the last row has none), and the wind where it is known. `#` lines above the header record what made it:
the format's version, the airframe, the sensor model, the task, the controller and the seed.

`write_log` writes a FlightRecord (`heli eval --log DIR`, one file per episode); `read_log` reads any log
back and refuses a bad one in one line (`LogError`: a missing column, a value that is not finite, time that
does not increase, a value outside its physical range, which is how a column in the wrong unit shows).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from heli_mj.files import write_atomic
from heli_mj.flight import FlightRecord
from heli_mj.sensors import make_sensors

FORMAT = "heli-mj flight log 1"
"""The first line of every log: the format and its version."""

STATE_COLUMNS = (
    "u_b_mps", "v_b_mps", "w_b_mps",
    "p_b_radps", "q_b_radps", "r_b_radps",
    "phi_rad", "theta_rad", "psi_rad",
    "x_ned_m", "y_ned_m", "z_ned_m",
    "a_flap_rad", "b_flap_rad", "c_bar_rad", "d_bar_rad",
)  # fmt: skip
"""The 16 states in docs/MODEL.md's order: body (FRD) velocity and rates, Euler angles, NED position from the
set-point, the main rotor's flapping (a, b) and the stabilizer bar's (c, d)."""
CONTROL_COLUMNS = ("col_rad", "lat_rad", "lon_rad", "ped_rad")
"""The applied controls U = (d_col, d_lat, d_lon, d_ped), held from this row's time to the next row's."""
WIND_COLUMNS = ("wind_n_mps", "wind_e_mps", "wind_d_mps")
"""The wind in NED, where the log knows it (a simulator's); a real log may leave these columns out."""
COLUMNS = ("time_s", *STATE_COLUMNS, *CONTROL_COLUMNS, *WIND_COLUMNS)
REQUIRED = ("time_s", *STATE_COLUMNS, *CONTROL_COLUMNS)

PHYSICAL_LIMITS = {
    "_mps": 100.0,  # a small helicopter's speed [m/s] (the tasks crash above this)
    "_radps": 100.0,  # body rate [rad/s]
    "phi_rad": math.pi,
    "theta_rad": math.pi,
    "psi_rad": 4 * math.pi,  # heading may wind up past one turn
    "_flap_rad": 1.0,  # flapping and bar angles [rad] (57 deg: far past any blade's travel)
    "_bar_rad": 1.0,
    "_ned_m": 1e4,  # position from the set-point [m]
}
"""The largest magnitude each column may hold, by name or by unit suffix: a value beyond it is a column in
another unit (degrees in a rad column, km/h in an m/s one) or a corrupt log."""
CONTROL_LIMIT_RAD = 1.0
"""The largest control magnitude [rad]: every helicopter's blade pitch travel is well inside 57 deg."""


class LogError(ValueError):
    """A flight log that cannot be read or fitted; the message is one line naming the file and the cause."""


@dataclass
class FlightLog:
    """One log: n + 1 samples and the n controls between them.

    Attributes:
        time_s: (n + 1,) [s], increasing.
        state: (n + 1, 16) the states of STATE_COLUMNS (measured) [SI].
        controls: (n, 4) the applied controls U [rad]; controls[k] act from time_s[k] to time_s[k + 1].
        wind_ned: (n + 1, 3) [m/s], or None where the log has no wind columns.
        meta: the `# key: value` lines (format, airframe, sensors, task, controller, seed, ...).
    """

    time_s: np.ndarray
    state: np.ndarray
    controls: np.ndarray
    wind_ned: np.ndarray | None = None
    meta: dict[str, str] = field(default_factory=dict)

    @property
    def control_step_s(self) -> float:
        """The median sample interval [s]."""
        return float(np.median(np.diff(self.time_s)))


def _limit(column: str) -> float:
    if column in CONTROL_COLUMNS:
        return CONTROL_LIMIT_RAD
    if column in PHYSICAL_LIMITS:
        return PHYSICAL_LIMITS[column]
    return next(v for k, v in PHYSICAL_LIMITS.items() if k.startswith("_") and column.endswith(k))


def _cell(value: float) -> str:
    return repr(float(value))  # the shortest text that reads back as the same float


def log_text(flight: FlightRecord, meta: dict[str, object]) -> str:
    """The CSV text of a flight (FlightRecord's true states; see `measured` for a sensor's view)."""
    out = io.StringIO()
    out.write(f"# {FORMAT}\n")
    for key, value in meta.items():
        out.write(f"# {key}: {' '.join(str(value).split())}\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    n = len(flight.controls)
    for k in range(n + 1):
        controls = [_cell(v) for v in flight.controls[k]] if k < n else [""] * 4
        writer.writerow(
            [
                _cell(flight.time_s[k]),
                *(_cell(v) for v in flight.state[k]),
                *controls,
                *(_cell(v) for v in flight.wind_ned[k]),
            ]
        )
    return out.getvalue()


def write_log(path: str | Path, flight: FlightRecord, meta: dict[str, object]) -> None:
    """Write a flight as a log at path, atomically (heli_mj.files)."""
    write_atomic(path, log_text(flight, meta).encode())


def _header(lines: list[str], path: Path) -> tuple[dict[str, str], int]:
    meta, k = {}, 0
    while k < len(lines) and lines[k].startswith("#"):
        text = lines[k][1:].strip()
        if k == 0:
            if not text.startswith("heli-mj flight log"):
                raise LogError(f"{path}: not a heli-mj flight log (its first line must be '# {FORMAT}')")
            meta["format"] = text
        elif ":" in text:
            key, value = text.split(":", 1)
            meta[key.strip()] = value.strip()
        k += 1
    if k == 0:
        raise LogError(f"{path}: not a heli-mj flight log (its first line must be '# {FORMAT}')")
    return meta, k


def _columns(rows: list[list[str]], path: Path) -> tuple[list[str], np.ndarray]:
    if not rows:
        raise LogError(f"{path}: no header row")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise LogError(f"{path}: missing column{'s' * (len(missing) > 1)} {', '.join(missing)}")
    body = rows[1:]
    if len(body) < 2:
        raise LogError(f"{path}: {len(body)} sample row(s); a log needs at least 2")
    values = np.full((len(body), len(header)), np.nan)
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise LogError(f"{path}: row {i + 1} has {len(row)} cells, the header {len(header)}")
        for j, cell in enumerate(row):
            if cell.strip():
                try:
                    values[i, j] = float(cell)
                except ValueError:
                    raise LogError(f"{path}: row {i + 1}, {header[j]}: {cell!r} is not a number") from None
    return header, values


def _checked(path: Path, name: str, column: np.ndarray, first_row: int = 1) -> np.ndarray:
    bad = np.flatnonzero(~np.isfinite(column))
    if bad.size:
        raise LogError(f"{path}: {name} is not a finite number at row {bad[0] + first_row}")
    limit = _limit(name) if name != "time_s" else math.inf
    over = np.flatnonzero(np.abs(column) > limit)
    if over.size:
        k = over[0]
        raise LogError(
            f"{path}: {name} = {column[k]:.6g} at row {k + first_row} is outside its physical range "
            f"(|{name}| <= {limit:g}; a column in another unit?)"
        )
    return column


def read_log(path: str | Path) -> FlightLog:
    """Read a log and check it.

    Raises:
        LogError: the file cannot be read, or a column is missing, not finite, out of its physical range,
            or time does not increase (one line naming the file, the column and the row).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise LogError(f"cannot read flight log {path}: {getattr(e, 'strerror', None) or e}") from None
    lines = text.splitlines()
    meta, k = _header(lines, path)
    header, values = _columns(list(csv.reader(lines[k:])), path)
    col = {name: values[:, header.index(name)] for name in header if name in COLUMNS}
    time_s = _checked(path, "time_s", col["time_s"])
    steps = np.flatnonzero(np.diff(time_s) <= 0)
    if steps.size:
        raise LogError(f"{path}: time_s does not increase at row {steps[0] + 2}")
    state = np.stack([_checked(path, c, col[c]) for c in STATE_COLUMNS], axis=-1)
    controls = np.stack([_checked(path, c, col[c][:-1]) for c in CONTROL_COLUMNS], axis=-1)
    wind = None
    if all(c in col for c in WIND_COLUMNS):
        wind = np.stack([_checked(path, c, col[c]) for c in WIND_COLUMNS], axis=-1)
    return FlightLog(time_s=time_s, state=state, controls=controls, wind_ned=wind, meta=meta)


def measured(flight: FlightRecord, sigma_by_state: np.ndarray, delay_steps: int, seed: int) -> FlightRecord:
    """The flight as its sensors saw it: Gaussian noise of sigma_by_state (16,) [each state's unit] on every
    sample, drawn from `seed`, and the samples delayed by delay_steps control steps (the first sample held),
    the controls and the time as they were (the flight computer knows what it commanded)."""
    rng = np.random.default_rng(seed)
    state = flight.state + rng.standard_normal(flight.state.shape) * np.asarray(sigma_by_state, dtype=float)
    if delay_steps:
        state = np.concatenate([np.repeat(state[:1], delay_steps, axis=0), state[:-delay_steps]])
    copy = FlightRecord(**{**flight.__dict__, "state": state})
    return copy


MEASURED_STATES = {
    "velocity_body": slice(0, 3),
    "angular_velocity": slice(3, 6),
    "euler": slice(6, 9),
    "position_error": slice(9, 12),
    "flapping": slice(12, 16),
}
"""The states (docs/MODEL.md's order) each measured observation entry of heli_mj.sensors covers."""


def state_sigma(sensors) -> tuple[np.ndarray, int]:
    """A sensor model's (noise sigma per state (16,) [each state's unit], delay [control steps]); zeros and 0
    for perfect sensors. `sensors` is what the task option takes (a name, a SensorModel)."""
    model = make_sensors(sensors)
    sigma = np.zeros(16)
    for entry, value in dict(getattr(model, "sigma", {})).items():
        sigma[MEASURED_STATES[entry]] = float(value)
    return sigma, int(getattr(model, "delay_steps", 0))
