"""Viewing defaults a user would pick: the free camera `heli view` opens on shows the helicopter, one start's
video from the fixed camera, training curves with a rolling mean and each evaluation's success, names (not
paths) in titles, and one naming scheme for figures that never overwrites."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from test_viewer import fuselage_pixels

import heli_mj
from agents.names import display_name
from heli_mj.starts import START_POINTS_NED
from viz.figures import figure_path, rolling_mean


@pytest.mark.parametrize("start", [(0, 0, -1), (1, 1, -1), (1, -1, -1), (-1, -1, 1), (0, 0, 0)])
def test_the_free_camera_heli_view_opens_on_shows_the_helicopter(start):
    """dm_control's viewer opens on MuJoCo's default free camera zoomed to the scene (mjv_defaultFreeCamera, then
    the model's statistic centre at its zoom factor times the extent): every start's helicopter is inside its
    picture with a margin (from the old centre 0 0 4 the high starts touched the top edge, row < 3 %)."""
    from dm_control.viewer.viewer import _FULL_SCENE_ZOOM_FACTOR

    env = heli_mj.load("hover", task_kwargs={"start": start})
    env.reset()
    physics = env.physics
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(physics.model.ptr, camera)
    camera.lookat[:], camera.distance = (
        physics.model.stat.center,
        _FULL_SCENE_ZOOM_FACTOR * physics.model.stat.extent,
    )
    with mujoco.Renderer(physics.model.ptr, 480, 640) as renderer:
        renderer.update_scene(physics.data.ptr, camera=camera)
        image = renderer.render()
    assert fuselage_pixels(image) > 300, start
    r, g, b = (image[..., i].astype(int) for i in range(3))
    rows = np.nonzero((r > 80) & (r > 2 * g) & (r > 2 * b))[0] / image.shape[0]
    assert 0.1 < rows.min() and rows.max() < 0.9, (start, rows.min(), rows.max())


def test_one_starts_video_defaults_to_the_fixed_camera(monkeypatch, tmp_path, capsys):
    from helpers import heli

    import viz.render

    cameras = []

    def fake(flights, out, camera, **kwargs):
        cameras.append(camera)
        return {"path": out, "frames": 1, "width": 2, "height": 2, "fps": 1.0, "frames_per_s": 1.0}

    monkeypatch.setattr(
        viz.render, "render_flight", lambda flight, out, camera, **kw: fake([flight], out, camera)
    )
    monkeypatch.setattr(viz.render, "render_flights_tiled", fake)
    for start in (["--start", "0,0,1"], []):
        rc, lines, _ = heli(capsys, "render", "--duration", "0.1", "--out", str(tmp_path / "v.mp4"), *start)
        assert rc == 0, lines
    assert cameras == ["fixed", "chase"]  # one start: the fixed camera shows the motion; the tiles chase


def test_rolling_mean_has_a_point_per_iteration():
    values, weights = np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([1.0, 1.0, 2.0, 1.0, 1.0])
    np.testing.assert_allclose(rolling_mean(values, weights, 2), [1.0, 1.5, 8 / 3, 10 / 3, 4.5])
    assert len(rolling_mean(np.arange(30.0), np.ones(30), 10)) == 30  # not 3 block means


@pytest.mark.parametrize("spec, name", [("lqr", "lqr"), ("sac:policies/heli_sac.pt", "heli_sac"),
                                        ("sac:/home/u/runs/minute_seed3/policy_best.pt", "minute_seed3-policy_best"),
                                        ("onnx:/tmp/x/hover.onnx", "hover"),
                                        ("python:examples/sb3_sac.py:controller", "sb3_sac-controller")])  # fmt: skip
def test_titles_name_policies_not_paths(spec, name):
    assert display_name(spec) == name


def test_figure_names_are_one_scheme_and_do_not_overwrite(tmp_path):
    names = {figure_path(tmp_path, kind, "lqr", "hover", start) for kind in ("states", "controls")
             for start in START_POINTS_NED}  # fmt: skip
    assert len(names) == 54
    assert figure_path(tmp_path, "states", "lqr", "hover", (0, 0, 1)).name == "states_lqr_hover_0_0_1.png"


def test_heli_plot_names_figures_by_controller_task_and_start(tmp_path, run_heli):
    for start in ("0,0,1", "1,-1,0"):
        r = run_heli("plot", "--duration", "0.5", "--start", start, "--out", str(tmp_path))
        assert r.returncode == 0, r.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "controls_lqr_hover_0_0_1.png", "controls_lqr_hover_1_-1_0.png",
        "states_lqr_hover_0_0_1.png", "states_lqr_hover_1_-1_0.png"]  # fmt: skip
    run = tmp_path / "minute_seed0"
    run.mkdir()
    (run / "returns.csv").write_text("iteration,frames,episodes,mean_return,std_return,min_return,max_return\n"
                                     + "".join(f"{i},{100 * i},1,{i},1,{i},{i}\n" for i in range(1, 20)))  # fmt: skip
    (run / "evals.jsonl").write_text("".join(json.dumps({"frames": 500 * k, "summary": {"success": 9 * k,
                                                                   "total": 27}}) + "\n" for k in (1, 2, 3)))  # fmt: skip
    r = run_heli("plot", "--run", str(run), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "curve_minute_seed0.png").stat().st_size > 1000
