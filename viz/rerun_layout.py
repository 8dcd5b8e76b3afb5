"""The layout of a heli Rerun recording: entity names, the grid that lays several flights apart, the
framing of the overview's 3-D eye from the layout's bounding box, and the blueprint (viz/rerun_log.py logs the
data, viz/rerun_viewer.py opens a viewer).

Several flights: each `flight_NN` is moved by a static Transform3D onto a grid of cells CELL_SPACING_M apart
(grid_columns(n) columns, 9 x 3 for the 27 starts). The blueprint's tab "all flights" shows every flight in one
3-D view whose eye is set from the layout's bounding box (overview_eye: every cell inside the field of view,
flights_in_view counts them), and the summary across flights; one tab per flight shows it alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from viz.mjcf_geometry import heli_geometry

TIMELINE = "sim_time"
"""The Rerun timeline every temporal value is logged on (a duration in seconds)."""

STATE_GROUPS = {
    "position": ("x", "y", "z"),
    "attitude": ("phi", "theta", "psi"),
    "velocity": ("u", "v", "w"),
    "rates": ("p", "q", "r"),
    "flapping": ("a", "b", "c", "d"),
}
"""Time-series entity `states/<group>` -> the states it holds (one series each, in this order)."""
AERO_GROUPS = {
    "rotor_loads": ("thrust_n", "tail_thrust_n", "torque_nm"),
    "inflow": ("induced_velocity_mps", "tail_induced_velocity_mps"),
}
"""Time-series entity `aero/<group>` -> the heli_mj.flight.AERO_FIELDS it holds."""

CELL_SPACING_M = 5.0
"""Distance between the cells of flights laid out apart [m]: the +-2 m crash bounds of each and 1 m between."""

CELL_HALF_WIDTH_M = 2.0
"""Half the side of the ground square drawn under each flight of several [m] (the crash bounds)."""

SUMMARY_SIGNALS = {
    "position_error_m": "|position error| [m]",
    "heading_error_deg": "|heading error| [deg]",
    "reward": "reward per step",
}
"""`summary/<signal>` of a recording of several flights: its min, median and max across the flights."""


def flight_prefix(index: int) -> str:
    """The entity prefix of the index-th flight of a recording: flight_00, flight_01, ..."""
    return f"flight_{index:02d}"


def grid_columns(n: int) -> int:
    """Columns of the grid that lays out n flights apart: about three times as wide as deep (9 for 27)."""
    return max(1, min(n, math.ceil(math.sqrt(3 * n))))


def cell_offset(index: int, n: int) -> np.ndarray:
    """Where the index-th of n flights is drawn, relative to the world (3,) [m]: along +x by column, -y by row.

    A single flight is not moved (zeros).
    """
    if n <= 1:
        return np.zeros(3)
    cols = grid_columns(n)
    row, col = divmod(index, cols)
    return np.array([col * CELL_SPACING_M, -row * CELL_SPACING_M, 0.0])


# -- framing ------------------------------------------------------------------------------------------------

EYE_UP = (0.0, 0.0, 1.0)
"""The eye's up-axis: the world's z (up)."""
VIEW_DIRECTION = np.array([0.0, 0.74, -0.67]) / np.linalg.norm([0.0, 0.74, -0.67])
"""Where the overview's eye looks (world, unit): from the front (-y) and above, about 42 deg down."""
VIEW_FOV_Y_DEG = 45.0
"""The vertical field of view framed for [deg]. Rerun's eye is wider (about 55 deg): framing for less leaves a
margin round the layout."""
VIEW_ASPECT = 1.2
"""Width / height of the overview's 3-D view framed for: three fifths of a 16:9 page beside the summary,
under its title and above the time panel, is about 1.3 (tools/pixels.py THREE_D_REGION at 1600 x 900)."""
FRAME_MARGIN = 0.92
"""The share of the field of view the layout's bounding box may fill (the rest is a margin)."""


def layout_bounds(n: int) -> np.ndarray:
    """(2, 3) the world bounding box [m] of n flights laid out apart: every cell's ground square and crash
    bounds (+-CELL_HALF_WIDTH_M about its set-point; from the ground up to 2 m above the set-point)."""
    sp = heli_geometry().setpoint_world
    offsets = np.array([cell_offset(i, n) for i in range(n)])
    low = offsets.min(axis=0) + sp - CELL_HALF_WIDTH_M
    high = offsets.max(axis=0) + sp + CELL_HALF_WIDTH_M
    low[2] = 0.0
    return np.stack([low, high])


def _camera_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    forward = VIEW_DIRECTION
    right = np.cross(forward, EYE_UP)
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def overview_eye(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(eye position, look target) [m] of the overview of n flights: looking along VIEW_DIRECTION at the
    centre of layout_bounds(n), from the nearest point at which all eight corners of the box lie within
    FRAME_MARGIN of the field of view (VIEW_FOV_Y_DEG, VIEW_ASPECT)."""
    box = layout_bounds(n)
    target = box.mean(axis=0)
    forward, right, up = _camera_axes()
    tan_y = FRAME_MARGIN * math.tan(math.radians(VIEW_FOV_Y_DEG) / 2)
    tan_x = VIEW_ASPECT * tan_y
    corners = np.array([[box[i][0], box[j][1], box[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    rel = corners - target
    # corner p is inside when |p.right| <= tan_x * depth and |p.up| <= tan_y * depth, depth = distance + p.forward
    need = np.maximum(np.abs(rel @ right) / tan_x, np.abs(rel @ up) / tan_y) - rel @ forward
    return target - forward * float(need.max()), target


def in_view(
    points: np.ndarray,
    eye: np.ndarray,
    target: np.ndarray,
    fov_y_deg: float = VIEW_FOV_Y_DEG,
    aspect: float = VIEW_ASPECT,
) -> np.ndarray:
    """(k,) whether each world point (k, 3) [m] lies inside the view of an eye at `eye` looking at `target`
    (up EYE_UP) with that vertical field of view and aspect."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, EYE_UP)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points, dtype=float) - eye
    depth = rel @ forward
    tan_y = math.tan(math.radians(fov_y_deg) / 2)
    return (depth > 0) & (np.abs(rel @ up) <= tan_y * depth) & (np.abs(rel @ right) <= aspect * tan_y * depth)


def flights_in_view(n: int) -> int:
    """How many of n flights' set-point markers (and their crash-bounds boxes' corners) the overview's eye
    sees: n when the layout is framed."""
    eye, target = overview_eye(n)
    sp = heli_geometry().setpoint_world
    seen = 0
    for i in range(n):
        centre = cell_offset(i, n) + sp
        h = CELL_HALF_WIDTH_M
        box = [centre + np.array([x, y, z]) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
        seen += bool(in_view(np.array([centre, *box]), eye, target).all())
    return seen


# -- blueprint ----------------------------------------------------------------------------------------------


def make_blueprint(prefixes: Sequence[str], labels: Sequence[str] | None = None) -> rrb.Blueprint:
    """The layout. One flight: the 3-D view on the left; its states, controls, reward and aero on the right.

    Several flights: a tab "all flights" (every flight laid out apart in 3-D, and the summary across
    flights), then one tab per flight laid out as a single flight is, showing that flight alone.

    Args:
        prefixes: the entity prefix of each flight.
        labels: a short name of each flight for its tab (its start), or None.
    """
    time_panel = rrb.TimePanel(timeline=TIMELINE, play_state="paused")
    if len(prefixes) == 1:
        return rrb.Blueprint(_flight_layout(prefixes[0], "/"), time_panel, collapse_panels=False)
    labels = list(labels) if labels is not None else [""] * len(prefixes)
    tabs = [_overview_layout(len(prefixes))]
    for prefix, label in zip(prefixes, labels, strict=True):
        tabs.append(_flight_tab(prefix, name=f"{prefix[-2:]} {label}".strip()))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), time_panel, collapse_panels=False)


def _flight_tab(prefix: str, name: str) -> rrb.Horizontal:
    """One of several flights: it alone in 3-D, and its position, attitude, controls and reward.

    Fewer panels than a single flight's layout: every view costs the recording a few kB and the viewer
    time, and there is one tab per flight.
    """
    p = f"/{prefix}"
    series = rrb.Grid(
        _series("position [m]", [f"{p}/states/position"]),
        _series("attitude [rad]", [f"{p}/states/attitude"]),
        _series("controls [rad]", [f"{p}/controls"]),
        _series("reward", [f"{p}/reward/total"]),
        grid_columns=1,
    )
    scene = rrb.Spatial3DView(name=f"flight {name} (z up)", origin=p)
    return rrb.Horizontal(scene, series, column_shares=[3, 2], name=name)


def _series(name: str, entities: Sequence[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin="/", contents=[f"+ {e}" for e in entities])


def _flight_layout(prefix: str, origin: str) -> rrb.Horizontal:
    """One flight: its 3-D view (rooted at origin) left; its time series right, a few lines per panel."""
    p = f"/{prefix}"
    states = rrb.Tabs(
        *(_series(group, [f"{p}/states/{group}"]) for group in STATE_GROUPS),
        _series("position error", [f"{p}/error/position_m"]),
        name="states",
    )
    controls = _series("controls [rad]", [f"{p}/controls"])
    reward = rrb.Tabs(
        _series("reward", [f"{p}/reward/total"]), _series("reward terms", [f"{p}/reward/terms"])
    )
    aero = rrb.Tabs(*(_series(group.replace("_", " "), [f"{p}/aero/{group}"]) for group in AERO_GROUPS))
    scene = rrb.Spatial3DView(name="3-D (z up)", origin=origin)
    right = rrb.Vertical(states, rrb.Horizontal(controls, reward), aero, row_shares=[2, 1, 1])
    return rrb.Horizontal(scene, right, column_shares=[3, 2])


def _overview_layout(n: int) -> rrb.Horizontal:
    """Every flight laid out apart in one 3-D view, the eye framed on the layout's bounding box (overview_eye);
    the summary to its right."""
    eye, target = overview_eye(n)
    scene = rrb.Spatial3DView(
        name=f"all {n} flights, {CELL_SPACING_M:g} m apart (z up)",
        origin="/",
        eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=EYE_UP),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    summary = rrb.Vertical(
        *(_series(f"{title}: min, median, max over flights", [f"/summary/{key}"]) for key, title in SUMMARY_SIGNALS.items()),
        name="across flights",
    )  # fmt: skip
    return rrb.Horizontal(scene, summary, column_shares=[3, 2], name="all flights")
