"""Rerun recordings of flights: the helicopter in 3-D, its path, set-point and wind, and every logged signal.

World frame: MuJoCo's z-up world (NED -> world is x, -y, -z about the set-point site "setpoint" of
models/scene.xml), so a recording lines up with the rendered video. Each flight lives under its own prefix
`flight_00`, `flight_01`, ... (in the order given); a static `flight_NN/info` text names its start.

Entities of one flight (prefix `p`), all on the timeline "sim_time" (a duration, seconds):

- `p/heli`: Transform3D per sample (position and body attitude); static child geometry read from the
  MJCF by viz.mjcf_geometry (`p/heli/fuselage`, `canopy`, `tail_boom`, `fin`, `mast`, `skid`, `strut`).
- `p/heli/main_rotor`, `p/heli/tail_rotor`: Transform3D per sample spinning the rotor about its shaft, with
  static children `disc` and `blade` (and `flybar`, `paddle`). The spin is slowed for the eye: rotor speed times
  VISUAL_SPIN_FACTOR (main rotor 1.5 rev/s, tail rotor 3 rev/s), counter-clockwise seen from above for the
  main rotor, as the +z_B (FRD) reaction torque of `aero` implies.
- `p/path`: LineStrips3D of the path so far; `p/setpoint`: Points3D (moves for `track`);
  `p/wind`: Arrows3D from the helicopter, 1 m per m/s of NED wind.
- `p/states/<name>` for aero.STATE_NAMES (SI: m/s, rad/s, rad, m), `p/controls/<name>` for
  aero.INPUT_NAMES [rad] (at the start of the step they act over), `p/reward/total` and
  `p/reward/terms/<term>` (at the end of the step that earned them), `p/aero/<field>` for
  heli_mj.flight.AERO_FIELDS (N, N m, m/s), and `p/error/position_m`.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from tqdm import tqdm

from aero import INPUT_NAMES, STATE_NAMES, HeliParams
from aero.state import EULER, POSITION_NED
from heli_mj.flight import AERO_FIELDS, FlightRecord
from heli_mj.frames import FLIP, mujoco_quat_from_euler
from viz.mjcf_geometry import heli_geometry

TIMELINE = "sim_time"
"""The Rerun timeline every temporal value is logged on (a duration in seconds)."""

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
STATE_GROUPS = {
    "position": ("x", "y", "z"),
    "attitude": ("phi", "theta", "psi"),
    "velocity": ("u", "v", "w"),
    "rates": ("p", "q", "r"),
    "flapping": ("a", "b", "c", "d"),
}

PATH_STRIDE = 5
"""Samples between the points of the logged path (0.15 s at the 0.03 s control step)."""


def flight_prefix(index: int) -> str:
    """The entity prefix of the index-th flight of a recording: flight_00, flight_01, ..."""
    return f"flight_{index:02d}"


def record_flights(
    flights: Sequence[FlightRecord],
    path: str | Path,
    application_id: str = "heli-mj",
    progress: bool = False,
) -> Path:
    """Log flights into one Rerun recording, an .rrd file written atomically.

    Args:
        flights: the flights, each logged under flight_prefix(i).
        path: the .rrd to write. The data goes to a temporary file in the same folder first and replaces
            path only once it is complete, so a failure leaves no half-written .rrd.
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
    blueprint = make_blueprint(prefixes)
    rec = rr.RecordingStream(application_id)
    out = Path(path)
    tmp = _temp_path(out)
    try:
        rec.set_sinks(rr.FileSink(str(tmp)))
        rec.send_blueprint(blueprint)
        _log_world(rec)
        bar = tqdm(zip(prefixes, flights, strict=True), total=len(flights), desc="record", unit="flight",
                   disable=not progress, leave=False)  # fmt: skip
        for prefix, flight in bar:
            log_flight(rec, flight, prefix, label=len(flights) > 1)
        rec.flush(timeout_sec=30.0)
        rec.disconnect()
        os.chmod(tmp, 0o644)  # mkstemp made it private
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            rec.disconnect()
            tmp.unlink()
    return out


def _temp_path(path: Path) -> Path:
    """A fresh temporary file beside path (same file system, so os.replace is atomic)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    return Path(name)


# -- viewer -------------------------------------------------------------------------------------------------


def viewer_executable() -> Path | None:
    """The Rerun viewer: `rerun` on PATH, else the one the rerun-sdk package installed beside this Python."""
    found = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    return Path(found).absolute() if found else None


def viewer_problem() -> str | None:
    """Why a Rerun viewer cannot be opened here (no viewer executable, or no display), or None."""
    if viewer_executable() is None:
        return f"no Rerun viewer: `rerun` is neither on PATH nor in {Path(sys.executable).parent}"
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display: $DISPLAY and $WAYLAND_DISPLAY are unset"
    return None


def open_command(path: str | Path) -> str:
    """A shell command that opens the recording in the Rerun viewer from any folder (absolute paths)."""
    viewer = viewer_executable() or Path("rerun")
    return f"{shlex.quote(str(viewer))} {shlex.quote(str(Path(path).absolute()))}"


def open_viewer(path: str | Path) -> subprocess.Popen:
    """Start the Rerun viewer on the recording, detached from this process.

    Raises:
        RuntimeError: viewer_problem() names a reason the viewer cannot run here.
    """
    problem = viewer_problem()
    if problem is not None:
        raise RuntimeError(problem)
    return subprocess.Popen(
        [str(viewer_executable()), str(Path(path).absolute())],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip


# -- blueprint ----------------------------------------------------------------------------------------------


def make_blueprint(prefixes: Sequence[str]) -> rrb.Blueprint:
    """The layout: the 3-D view on the left; states, controls, reward and aero time series on the right.

    Every time-series view shows its signal for all flights of the recording.

    Args:
        prefixes: the entity prefix of each flight.
    """

    def series(name: str, entities: Sequence[str]) -> rrb.TimeSeriesView:
        contents = [f"+ /{p}/{e}" for p in prefixes for e in entities]
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents)

    states = rrb.Tabs(
        *(series(group, [f"states/{s}" for s in names]) for group, names in STATE_GROUPS.items()),
        series("position error", ["error/position_m"]),
        name="states",
    )
    controls = series("controls [rad]", [f"controls/{c}" for c in INPUT_NAMES])
    reward = rrb.Tabs(series("reward", ["reward/total"]), series("reward terms", ["reward/terms/**"]))
    aero = rrb.Tabs(
        series("rotor loads", ["aero/thrust_n", "aero/tail_thrust_n", "aero/torque_nm"]),
        series("inflow", ["aero/induced_velocity_mps", "aero/tail_induced_velocity_mps"]),
    )
    scene = rrb.Spatial3DView(name="3-D (z up)", origin="/")
    right = rrb.Vertical(states, rrb.Horizontal(controls, reward), aero, row_shares=[2, 1, 1])
    return rrb.Blueprint(rrb.Horizontal(scene, right, column_shares=[3, 2]), collapse_panels=False)


# -- one flight ---------------------------------------------------------------------------------------------


def _log_world(rec: rr.RecordingStream) -> None:
    """Static world: z-up axes and a ground grid at z = 0."""
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    ticks = np.arange(-5.0, 5.01, 1.0)
    lines = [[(t, -5.0, 0.0), (t, 5.0, 0.0)] for t in ticks] + [
        [(-5.0, t, 0.0), (5.0, t, 0.0)] for t in ticks
    ]
    rec.log("ground", rr.LineStrips3D(lines, colors=(90, 120, 80), radii=0.005), static=True)


def log_flight(rec: rr.RecordingStream, flight: FlightRecord, prefix: str, label: bool = False) -> None:
    """Log one flight under prefix (see the module docstring for the entities).

    Args:
        rec: the recording.
        flight: the flight.
        prefix: its entity prefix, e.g. "flight_00".
        label: name each series with the flight's start too (for recordings of several flights).
    """
    tag = _start_text(flight.start_ned)
    info = (
        f"task {flight.task}, start NED {tag} m, crashed {flight.crashed}, return {flight.reward.sum():.1f}"
    )
    rec.log(f"{prefix}/info", rr.TextDocument(info), static=True)
    _log_body(rec, flight, prefix)
    _log_scene(rec, flight, prefix)
    _log_series(rec, flight, prefix, tag if label else "")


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


def _log_scene(rec: rr.RecordingStream, flight: FlightRecord, prefix: str) -> None:
    """The path so far, the set-point and the wind arrow, per sample."""
    times = _times(flight.time_s)
    pos = world_positions(flight).astype(np.float32)
    # The path so far, thinned to every PATH_STRIDE-th sample plus the current one: a full strip per sample
    # would grow with the square of the flight length.
    strips = [np.vstack([pos[:k:PATH_STRIDE], pos[k : k + 1]]) for k in range(len(pos))]
    rec.log(f"{prefix}/path", rr.LineStrips3D([], colors=(30, 90, 200), radii=0.01), static=True)
    rec.send_columns(f"{prefix}/path", indexes=times, columns=rr.LineStrips3D.columns(strips=strips))
    setpoint = heli_geometry().setpoint_world + FLIP * flight.setpoint_ned
    rec.log(f"{prefix}/setpoint", rr.Points3D([], colors=(30, 220, 60), radii=0.05), static=True)
    rec.send_columns(f"{prefix}/setpoint", indexes=times, columns=rr.Points3D.columns(positions=setpoint))
    rec.log(f"{prefix}/wind", rr.Arrows3D(vectors=[], colors=(120, 200, 255), radii=0.01), static=True)
    cols = rr.Arrows3D.columns(vectors=FLIP * flight.wind_ned, origins=pos)
    rec.send_columns(f"{prefix}/wind", indexes=times, columns=cols)


def _log_series(rec: rr.RecordingStream, flight: FlightRecord, prefix: str, tag: str) -> None:
    """Every scalar signal as one Scalars column each."""
    n = len(flight.controls)
    at_state, at_control, at_reward = flight.time_s, flight.time_s[:n], flight.time_s[1 : n + 1]
    signals: list[tuple[str, str, np.ndarray, np.ndarray]] = []
    for i, (name, unit) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)):
        signals.append((f"states/{name}", f"{name} [{unit}]", at_state, flight.state[:, i]))
    for i, name in enumerate(INPUT_NAMES):
        signals.append((f"controls/{name}", f"{name} [rad]", at_control, flight.controls[:, i]))
    signals.append(("reward/total", "reward", at_reward, flight.reward))
    for term, values in flight.reward_terms.items():
        signals.append((f"reward/terms/{term}", term, at_reward, values))
    for field in AERO_FIELDS:
        if field in flight.aero:
            signals.append((f"aero/{field}", f"{field} [{AERO_UNITS[field]}]", at_state, flight.aero[field]))
    error = np.linalg.norm(flight.position_error_ned, axis=1)
    signals.append(("error/position_m", "|position error| [m]", at_state, error))
    for entity, name, times, values in signals:
        path = f"{prefix}/{entity}"
        rec.log(path, rr.SeriesLines(names=f"{name} {tag}".strip()), static=True)
        rec.send_columns(path, indexes=_times(times), columns=rr.Scalars.columns(scalars=values))
