"""The 27-flight Rerun recording framed from its own layout: the overview's 3-D eye is set from the layout's
bounding box, so that every flight's marker is inside the view (viz.rerun_layout), and
`python -m tools.check_recording --framing-only` says 27 of 27."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import run_module

from heli_mj.starts import START_POINTS_NED
from viz import rerun_layout
from viz.mjcf_geometry import heli_geometry


def test_every_flight_of_27_is_inside_the_overview():
    assert rerun_layout.flights_in_view(27) == 27
    eye, target = rerun_layout.overview_eye(27)
    box = rerun_layout.layout_bounds(27)
    corners = np.array([[box[i][0], box[j][1], box[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    assert rerun_layout.in_view(corners, eye, target).all()  # the whole layout, ground squares included
    np.testing.assert_allclose(target, box.mean(axis=0))


def test_the_old_fixed_eye_left_flights_out():
    """The eye before (centre + (0, -0.55, 0.5) x the layout's width) saw fewer than 27 markers."""
    n, cols = 27, rerun_layout.grid_columns(27)
    rows, spacing = math.ceil(n / cols), rerun_layout.CELL_SPACING_M
    centre = np.array([(cols - 1) * spacing / 2, -(rows - 1) * spacing / 2, 2.5])
    eye = centre + np.array([0.0, -0.55, 0.5]) * cols * spacing
    markers = np.array([rerun_layout.cell_offset(i, n) + heli_geometry().setpoint_world for i in range(n)])
    assert rerun_layout.in_view(markers, eye, centre).sum() < 27


def test_in_view_tells_inside_from_outside():
    eye, target = np.zeros(3), np.array([0.0, 10.0, 0.0])
    points = np.array([[0, 10, 0], [0, -10, 0], [20, 10, 0], [0, 10, 20], [3, 10, 3]])
    assert rerun_layout.in_view(points, eye, target).tolist() == [True, False, False, False, True]


@pytest.mark.parametrize("n", [2, 3, 9, 27, 54])
def test_any_count_of_flights_is_framed(n):
    assert rerun_layout.flights_in_view(n) == n


def test_check_recording_counts_27_of_27(tmp_path):
    from tools.serving import rerun_cli

    if rerun_cli() is None:
        pytest.skip("no Rerun CLI beside this Python or on PATH")
    from agents.evaluate import evaluate
    from viz.rerun_log import record_flights

    _, flights = evaluate("trim", "hover", duration_s=0.1, keep_flights=True, progress=False)
    assert len(flights) == len(START_POINTS_NED) == 27
    rrd = record_flights(flights, tmp_path / "f.rrd")
    r = run_module("tools.check_recording", str(rrd), "--framing-only")
    assert r.returncode == 0 and "27 of 27 flights' markers inside the 3-D view" in r.stdout, r.stderr
