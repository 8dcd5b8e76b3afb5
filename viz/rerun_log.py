"""Rerun recordings of flights: the helicopter in 3-D, its path, set-point and wind, and every logged signal.

World frame: MuJoCo's z-up world (NED -> world is x, -y, -z about the set-point site "setpoint" of
models/scene.xml), so a recording lines up with the rendered video. Each flight lives under its own prefix
`flight_00`, `flight_01`, ... (in the order given); a static `flight_NN/info` text names its start.

One flight: the layout of the 3-D view beside its time series, over a ground grid `ground` (as before).
Several flights: each `flight_NN` gets a static Transform3D that lays the flights out apart on a grid of
cells CELL_SPACING_M apart (grid_columns(n) columns, 9 x 3 for the 27 starts), each over its own ground
square `flight_NN/ground` of the +-2 m crash bounds, its set-point labelled with its start. The blueprint
then has one tab "all flights" (every flight in 3-D, and `summary/...`: minimum, median and maximum across
flights of the position error, heading error and reward) and one tab per flight with that flight alone in
3-D beside its own time series (three or four lines a panel, as for a single flight).

Entities of one flight (prefix `p`), all on the timeline "sim_time" (a duration, seconds):

- `p/heli`: Transform3D per sample (position and body attitude); static child geometry read from the
  MJCF by viz.mjcf_geometry (`p/heli/fuselage`, `canopy`, `tail_boom`, `fin`, `mast`, `skid`, `strut`).
- `p/heli/main_rotor`, `p/heli/tail_rotor`: Transform3D per sample spinning the rotor about its shaft, with
  static children `disc` and `blade` (and `flybar`, `paddle`). The spin is slowed for the eye: rotor speed times
  VISUAL_SPIN_FACTOR (main rotor 1.5 rev/s, tail rotor 3 rev/s), counter-clockwise seen from above for the
  main rotor, as the +z_B (FRD) reaction torque of `aero` implies.
- `p/path`: LineStrips3D of the path so far; `p/setpoint`: Points3D (moves for `track`);
  `p/wind`: Arrows3D from the helicopter, 1 m per m/s of NED wind.
- Time series, one entity per group with one series per signal (names in its SeriesLines):
  `p/states/<group>` for the groups of STATE_GROUPS (SI: m/s, rad/s, rad, m), `p/controls` for
  aero.INPUT_NAMES [rad] (at the start of the step they act over), `p/reward/total` and `p/reward/terms`
  (at the end of the step that earned them), `p/aero/<group>` for the groups of AERO_GROUPS (N, N m,
  m/s), and `p/error/position_m`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
from tqdm import tqdm

from aero import INPUT_NAMES, STATE_NAMES, HeliParams
from aero.state import EULER, POSITION_NED
from heli_mj.files import atomic_file, write_atomic
from heli_mj.flight import FlightRecord
from heli_mj.frames import FLIP, mujoco_quat_from_euler
from viz.mjcf_geometry import heli_geometry
from viz.rerun_layout import (
    AERO_GROUPS,
    CELL_HALF_WIDTH_M,
    STATE_GROUPS,
    TIMELINE,
    cell_offset,
    flight_prefix,
    make_blueprint,
)

VISUAL_SPIN_FACTOR = {"main_rotor": 1.0 / 12.0, "tail_rotor": 1.0 / 36.0}
"""Displayed / real rotor speed. At the 33 Hz sampling the real 18 rev/s (main) and 110 rev/s (tail) would
alias; slowed, the main rotor turns 1.5 rev/s and the tail rotor 3 rev/s (a sixth of a turn per 0.03 s
sample at most, so its two blades never seem to turn backwards)."""

STATE_UNITS = ("m/s",) * 3 + ("rad/s",) * 3 + ("rad",) * 3 + ("m",) * 3 + ("rad",) * 4
AERO_UNITS = {
    "thrust_n": "N",
    "torque_nm": "N m",
    "tail_thrust_n": "N",
    "induced_velocity_mps": "m/s",
    "tail_induced_velocity_mps": "m/s",
}
PATH_STRIDE = 5
"""Samples between the points of the logged path (0.15 s at the 0.03 s control step)."""

PATH_COLOR = (255, 150, 20)
SETPOINT_COLOR = (40, 230, 80)
WIND_COLOR = (60, 170, 255)


def record_flights(
    flights: Sequence[FlightRecord],
    path: str | Path,
    application_id: str = "heli-mj",
    progress: bool = False,
) -> Path:
    """Log flights into one Rerun recording, an .rrd file written atomically.

    Args:
        flights: the flights, each logged under flight_prefix(i); several are laid out apart (cell_offset).
        path: the .rrd to write. Rerun encodes into memory (docs/results.md gives the 27 flights' size) and
            heli_mj.files.atomic_file writes the bytes: path is replaced only once complete, so a failure (a full
            disk) leaves no half-written .rrd and the previous one intact. One stream drained once: `rerun rrd
            verify` refuses streams written one after another.
        application_id: the Rerun application id.
        progress: show a progress bar (tqdm, stderr) over the flights.

    Returns:
        The written path.

    Raises:
        ValueError: no path or no flights.
    """
    if path is None:
        raise ValueError("record_flights needs a path to write")
    if not flights:
        raise ValueError("record_flights needs at least one flight")
    prefixes = [flight_prefix(i) for i in range(len(flights))]
    labels = [_start_text(f.start_ned) for f in flights]
    blueprint = make_blueprint(prefixes, labels)
    rec = rr.RecordingStream(application_id)
    memory = rec.memory_recording()  # Rerun encodes into memory; heli_mj.files.atomic_file writes the bytes
    several = len(flights) > 1
    try:
        with atomic_file(path) as f:
            rec.send_blueprint(blueprint)
            _log_world(rec, several)
            bar = tqdm(zip(prefixes, flights, strict=True), total=len(flights), desc="record", unit="flight",
                       disable=not progress, leave=False)  # fmt: skip
            for i, (prefix, flight) in enumerate(bar):
                if several:
                    rec.log(prefix, rr.Transform3D(translation=cell_offset(i, len(flights))), static=True)
                log_flight(rec, flight, prefix, label=several)
            if several:
                log_summary(rec, flights)
            rec.flush()
            f.write(memory.drain_as_bytes())
    finally:
        rec.disconnect()
    return Path(path)


def write_blueprint_only(n_flights: int, path: str | Path, application_id: str = "heli-mj") -> Path:
    """An .rrd with the blueprint of a recording of n_flights flights and no data: the viewer's empty state.

    The browser check (tools.browser_check) compares a recording's screenshot against this one's.
    """
    if n_flights < 1:
        raise ValueError("write_blueprint_only needs at least one flight")
    prefixes = [flight_prefix(i) for i in range(n_flights)]
    rec = rr.RecordingStream(application_id)
    memory = rec.memory_recording()
    rec.send_blueprint(make_blueprint(prefixes, [""] * n_flights))
    rec.flush()
    write_atomic(path, memory.drain_as_bytes())
    rec.disconnect()
    return Path(path)


# -- one flight ---------------------------------------------------------------------------------------------


def _log_world(rec: rr.RecordingStream, several: bool = False) -> None:
    """Static world: z-up axes, and (for a single flight) a ground grid at z = 0."""
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if not several:
        rec.log("ground", _ground_grid(5.0), static=True)


def _ground_grid(half_width: float, centre: tuple[float, float] = (0.0, 0.0)) -> rr.LineStrips3D:
    """A square ground grid at z = 0, 1 m between its lines."""
    cx, cy = centre
    ticks = np.arange(-half_width, half_width + 0.01, 1.0)
    lines = [[(cx + t, cy - half_width, 0.0), (cx + t, cy + half_width, 0.0)] for t in ticks] + [
        [(cx - half_width, cy + t, 0.0), (cx + half_width, cy + t, 0.0)] for t in ticks
    ]
    return rr.LineStrips3D(lines, colors=(90, 120, 80), radii=0.005)


def log_flight(rec: rr.RecordingStream, flight: FlightRecord, prefix: str, label: bool = False) -> None:
    """Log one flight under prefix (see the module docstring for the entities).

    Args:
        rec: the recording.
        flight: the flight.
        prefix: its entity prefix, e.g. "flight_00".
        label: one of several flights: label its set-point with its start, and draw its own ground square.
    """
    tag = _start_text(flight.start_ned)
    info = (
        f"task {flight.task}, start NED {tag} m, crashed {flight.crashed}, return {flight.reward.sum():.1f}"
    )
    rec.log(f"{prefix}/info", rr.TextDocument(info), static=True)
    if label:
        sp = heli_geometry().setpoint_world
        rec.log(f"{prefix}/ground", _ground_grid(CELL_HALF_WIDTH_M, (sp[0], sp[1])), static=True)
    _log_body(rec, flight, prefix)
    _log_scene(rec, flight, prefix, tag if label else None)
    _log_series(rec, flight, prefix)


def _start_text(start_ned: np.ndarray) -> str:
    """A start offset as '+1 -1 +1' (m; one decimal where needed)."""
    return " ".join(f"{v:+.0f}" if float(v).is_integer() else f"{v:+.1f}" for v in start_ned)


def _times(time_s: np.ndarray) -> list[rr.TimeColumn]:
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(time_s, dtype=float))]


def world_positions(flight: FlightRecord) -> np.ndarray:
    """(n + 1, 3) the CG in the z-up world [m] (as MuJoCo places it)."""
    return heli_geometry().setpoint_world + FLIP * flight.state[:, POSITION_NED]


def body_quaternions_xyzw(flight: FlightRecord) -> np.ndarray:
    """(n + 1, 4) body attitude in the z-up world as Rerun quaternions (x, y, z, w)."""
    wxyz = mujoco_quat_from_euler(flight.state[:, EULER])
    return wxyz[:, [1, 2, 3, 0]]


def _log_body(rec: rr.RecordingStream, flight: FlightRecord, prefix: str) -> None:
    """The helicopter body: pose per sample, static geometry, and the two spinning rotors."""
    geo = heli_geometry()
    heli = f"{prefix}/heli"
    times = _times(flight.time_s)
    cols = rr.Transform3D.columns(
        translation=world_positions(flight), quaternion=body_quaternions_xyzw(flight)
    )
    rec.send_columns(heli, indexes=times, columns=cols)
    for entity, archetypes in geo.parts.items():
        rec.log(f"{heli}/{entity}", *archetypes, static=True)
    params = HeliParams()
    speeds = {"main_rotor": params.rotor_speed_radps, "tail_rotor": params.tail_speed_radps}
    for rotor, (hub, axis) in geo.rotors.items():
        angle = speeds[rotor] * VISUAL_SPIN_FACTOR[rotor] * flight.time_s
        quat = np.zeros((len(angle), 4))
        quat[:, axis] = np.sin(angle / 2)
        quat[:, 3] = np.cos(angle / 2)
        hub_col = np.broadcast_to(hub, (len(angle), 3))
        cols = rr.Transform3D.columns(translation=hub_col, quaternion=quat)
        rec.send_columns(f"{heli}/{rotor}", indexes=times, columns=cols)


def _log_scene(rec: rr.RecordingStream, flight: FlightRecord, prefix: str, label: str | None = None) -> None:
    """The path so far, the set-point (labelled with label where given) and the wind arrow, per sample."""
    times = _times(flight.time_s)
    pos = world_positions(flight).astype(np.float32)
    # The path so far, thinned to every PATH_STRIDE-th sample plus the current one: a full strip per sample
    # would grow with the square of the flight length.
    strips = [np.vstack([pos[:k:PATH_STRIDE], pos[k : k + 1]]) for k in range(len(pos))]
    # Static style only (from_fields): a static *empty* strips/positions/vectors component would take
    # precedence over the temporal one, and nothing would be drawn.
    rec.log(f"{prefix}/path", rr.LineStrips3D.from_fields(colors=PATH_COLOR, radii=0.025), static=True)
    rec.send_columns(f"{prefix}/path", indexes=times, columns=rr.LineStrips3D.columns(strips=strips))
    setpoint = (heli_geometry().setpoint_world + FLIP * flight.setpoint_ned).astype(np.float32)
    labels = None if label is None else [label]
    style = rr.Points3D.from_fields(colors=SETPOINT_COLOR, radii=0.06, labels=labels,
                                    show_labels=True if label is not None else None)  # fmt: skip
    rec.log(f"{prefix}/setpoint", style, static=True)
    rec.send_columns(f"{prefix}/setpoint", indexes=times, columns=rr.Points3D.columns(positions=setpoint))
    rec.log(f"{prefix}/wind", rr.Arrows3D.from_fields(colors=WIND_COLOR, radii=0.02), static=True)
    cols = rr.Arrows3D.columns(vectors=(FLIP * flight.wind_ned).astype(np.float32), origins=pos)
    rec.send_columns(f"{prefix}/wind", indexes=times, columns=cols)


def _log_series(rec: rr.RecordingStream, flight: FlightRecord, prefix: str) -> None:
    """The scalar signals, one entity per group (module docstring) holding one series per signal."""
    n = len(flight.controls)
    at_state, at_control, at_reward = flight.time_s, flight.time_s[:n], flight.time_s[1 : n + 1]
    index = {name: i for i, name in enumerate(STATE_NAMES)}
    units = dict(zip(STATE_NAMES, STATE_UNITS, strict=True))
    groups: list[tuple[str, list[str], np.ndarray, np.ndarray]] = []
    for group, names in STATE_GROUPS.items():
        cols = [index[s] for s in names]
        groups.append(
            (f"states/{group}", [f"{s} [{units[s]}]" for s in names], at_state, flight.state[:, cols])
        )
    groups.append(("controls", [f"{c} [rad]" for c in INPUT_NAMES], at_control, flight.controls))
    groups.append(("reward/total", ["reward"], at_reward, flight.reward[:, None]))
    if flight.reward_terms:
        terms = list(flight.reward_terms)
        values = np.stack([flight.reward_terms[t] for t in terms], axis=1)
        groups.append(("reward/terms", terms, at_reward, values))
    for group, fields in AERO_GROUPS.items():
        present = [f for f in fields if f in flight.aero]
        if present:
            values = np.stack([flight.aero[f] for f in present], axis=1)
            groups.append((f"aero/{group}", [f"{f} [{AERO_UNITS[f]}]" for f in present], at_state, values))
    error = np.linalg.norm(flight.position_error_ned, axis=1)
    groups.append(("error/position_m", ["|position error| [m]"], at_state, error[:, None]))
    for entity, names, times, values in groups:
        _send_series(rec, f"{prefix}/{entity}", names, times, values)


def _send_series(
    rec: rr.RecordingStream, path: str, names: Sequence[str], times: np.ndarray, values: np.ndarray
) -> None:
    """One entity of len(names) series: static names, and a (len(times), len(names)) Scalars column."""
    rec.log(path, rr.SeriesLines(names=list(names)), static=True)
    rec.send_columns(
        path, indexes=_times(times), columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float))
    )


def summary_signals(flights: Sequence[FlightRecord]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per-sample signals across flights: SUMMARY_SIGNALS key -> (times (m,) [s], (m, 3) min, median, max).

    Sample k summarises the flights still flying at k (a crashed flight ends early); times are those of the
    longest flight.
    """
    longest = max(flights, key=lambda f: len(f.time_s))

    def stats(rows: list[np.ndarray], m: int) -> np.ndarray:
        padded = np.full((len(rows), m), np.nan)
        for i, r in enumerate(rows):
            padded[i, : len(r)] = r
        return np.stack([np.nanmin(padded, 0), np.nanmedian(padded, 0), np.nanmax(padded, 0)], axis=1)

    m_state = len(longest.time_s)
    m_step = len(longest.controls)
    psi = STATE_NAMES.index("psi")
    return {
        "position_error_m": (
            longest.time_s,
            stats([np.linalg.norm(f.position_error_ned, axis=1) for f in flights], m_state),
        ),
        "heading_error_deg": (
            longest.time_s,
            stats([np.degrees(np.abs(f.state[:, psi])) for f in flights], m_state),
        ),
        "reward": (longest.time_s[1 : m_step + 1], stats([f.reward for f in flights], m_step)),
    }


def log_summary(rec: rr.RecordingStream, flights: Sequence[FlightRecord]) -> None:
    """`summary/<signal>`: min, median and max across the flights of each of SUMMARY_SIGNALS."""
    for key, (times, values) in summary_signals(flights).items():
        _send_series(rec, f"summary/{key}", ["min", "median", "max"], times, values)
