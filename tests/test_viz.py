"""viz.rerun_log and viz.render: recordings the Rerun CLI accepts, videos of the right shape, clean failures."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest
import rerun as rr

import heli_mj
from aero import INPUT_NAMES, STATE_NAMES
from agents.controllers import make_controller
from heli_mj import Physics
from heli_mj.flight import AERO_FIELDS, FlightRecord, fly
from heli_mj.frames import FLIP
from viz import render, rerun_layout, rerun_log
from viz.mjcf_geometry import entity_of, heli_geometry

RERUN_CLI = Path(sys.executable).with_name("rerun")


def _flight(task: str, start, time_limit_s: float = 1.0, max_steps: int | None = None) -> FlightRecord:
    kwargs = {"random": 0} if start is None else {"random": 0, "start": start}
    env = heli_mj.load(task, task_kwargs=kwargs, environment_kwargs={"time_limit": time_limit_s})
    return fly(env, make_controller("lqr", env).act, max_steps=max_steps)


@pytest.fixture(scope="module")
def flights() -> list[FlightRecord]:
    """Three short LQR flights: hover in wind, the moving set-point of track, and a shorter hover."""
    return [
        _flight("hover_wind", (1.0, -1.0, 1.0)),
        _flight("track", None),
        _flight("hover", (0.0, 0.0, 1.0), max_steps=12),
    ]


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _rerun(*args: str) -> subprocess.CompletedProcess:
    assert RERUN_CLI.exists(), f"the rerun-sdk pip package should ship the CLI at {RERUN_CLI}"
    return subprocess.run([str(RERUN_CLI), *args], capture_output=True, text=True, timeout=120)


def _entity_paths(rrd: Path) -> set[str]:
    """Entity paths listed by `rerun rrd stats` ("Num chunks per entity" section: '/path: N')."""
    out = _rerun("rrd", "stats", str(rrd))
    assert out.returncode == 0, out.stderr
    return set(re.findall(r"^(/\S+): \d+\s*$", out.stdout, flags=re.MULTILINE))


# -- Rerun ----------------------------------------------------------------------------------------------------


def test_recording_verifies_and_has_every_entity(flights, tmp_path):
    rrd = rerun_log.record_flights(flights, tmp_path / "flights.rrd")
    assert rrd == tmp_path / "flights.rrd" and rrd.stat().st_size > 0
    assert _leftovers(tmp_path) == ["flights.rrd"]
    verify = _rerun("rrd", "verify", str(rrd))
    assert verify.returncode == 0, verify.stdout + verify.stderr
    paths = _entity_paths(rrd)
    for i, flight in enumerate(flights):
        p = f"/{rerun_log.flight_prefix(i)}"
        expected = {f"{p}/heli", f"{p}/path", f"{p}/setpoint", f"{p}/wind", f"{p}/reward/total"}
        expected |= {f"{p}/heli/{part}" for part in ("fuselage", "tail_boom", "fin", "skid", "strut")}
        expected |= {f"{p}/heli/main_rotor", f"{p}/heli/main_rotor/disc", f"{p}/heli/main_rotor/blade"}
        expected |= {f"{p}/heli/tail_rotor", f"{p}/heli/tail_rotor/disc", f"{p}/heli/tail_rotor/blade"}
        expected |= {f"{p}/states/{g}" for g in rerun_log.STATE_GROUPS}
        expected |= {f"{p}/controls", f"{p}/reward/terms", f"{p}/error/position_m", f"{p}/ground"}
        expected |= {f"{p}/aero/{g}" for g in rerun_log.AERO_GROUPS}
        assert flight.reward_terms, "the flight should carry reward terms"
        assert not expected - paths, f"missing entities: {sorted(expected - paths)}"
    assert {f"/summary/{k}" for k in rerun_layout.SUMMARY_SIGNALS} <= paths
    assert "/ground" not in paths  # several flights: a ground square each, no shared grid


def test_series_groups_hold_every_signal_once():
    """The grouped time-series entities cover every state, input and aero field, each exactly once."""
    grouped = [s for names in rerun_log.STATE_GROUPS.values() for s in names]
    assert sorted(grouped) == sorted(STATE_NAMES)
    aero = [f for fields in rerun_log.AERO_GROUPS.values() for f in fields]
    assert sorted(aero) == sorted(AERO_FIELDS)
    assert len(INPUT_NAMES) == 4


def test_several_flights_are_laid_out_apart():
    n = 27
    offsets = np.array([rerun_layout.cell_offset(i, n) for i in range(n)])
    assert rerun_layout.grid_columns(n) == 9 and len(np.unique(offsets[:, 1])) == 3
    gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1) + np.eye(n) * 1e9
    # no two flights' +-2 m crash bounds overlap
    assert gaps.min() >= 2 * rerun_layout.CELL_HALF_WIDTH_M + 0.5
    np.testing.assert_array_equal(rerun_layout.cell_offset(0, 1), np.zeros(3))


def test_summary_spans_flights_and_survives_a_short_one(flights):
    summary = rerun_log.summary_signals(flights)
    assert set(summary) == set(rerun_layout.SUMMARY_SIGNALS)
    times, values = summary["position_error_m"]
    errors = [np.linalg.norm(f.position_error_ned, axis=1) for f in flights]
    assert len(times) == max(len(e) for e in errors) and values.shape == (len(times), 3)
    np.testing.assert_allclose(values[0], [min(e[0] for e in errors), np.median([e[0] for e in errors]),
                                           max(e[0] for e in errors)])  # fmt: skip
    late = len(times) - 1  # only the longer flights still fly here
    still = [e[late] for e in errors if len(e) > late]
    np.testing.assert_allclose(values[late], [min(still), np.median(still), max(still)])
    assert np.all(values[:, 0] <= values[:, 1]) and np.all(values[:, 1] <= values[:, 2])


def test_single_flight_recording_stays_simple(flights, tmp_path):
    rrd = rerun_log.record_flights(flights[:1], tmp_path / "one.rrd")
    paths = _entity_paths(rrd)
    assert "/ground" in paths and "/flight_00/ground" not in paths
    assert not any(p.startswith("/summary") for p in paths)


def test_geoms_group_by_name():
    """The grouping rule of viz.mjcf_geometry: side and index words dropped, rotor parts under their rotor."""
    assert [entity_of(g) for g in ("skid_left", "strut_front_right", "fin", "main_rotor_blade_2",
                                   "main_rotor_paddle_left", "tail_rotor_disc")] == [
        "skid", "strut", "fin", "main_rotor/blade", "main_rotor/paddle", "tail_rotor/disc"]  # fmt: skip
    assert set(heli_geometry().parts) == {"fuselage", "canopy", "tail_boom", "fin", "mast", "skid", "strut",
        "main_rotor/disc", "main_rotor/blade", "main_rotor/flybar", "main_rotor/paddle", "tail_rotor/disc",
        "tail_rotor/blade"}  # fmt: skip


def test_recording_pose_matches_mujoco(flights):
    """Rerun's body transform applied to the logged geometry puts the geoms where MuJoCo draws them."""
    flight, k = flights[0], 7
    physics = Physics.from_scene()
    physics.set_state(flight.state[k])
    geo = heli_geometry()
    t = rerun_log.world_positions(flight)[k]
    x, y, z, w = rerun_log.body_quaternions_xyzw(flight)[k]
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.array([w, x, y, z]))
    rot = rot.reshape(3, 3)
    np.testing.assert_allclose(rot, physics.named.data.xmat["heli"].reshape(3, 3), atol=1e-9)
    fuselage = geo.parts["fuselage"][0]
    centre = np.asarray(fuselage.centers.as_arrow_array().to_pylist()[0])
    np.testing.assert_allclose(t + rot @ centre, physics.named.data.geom_xpos["fuselage"], atol=1e-6)
    skids = geo.parts["skid"][0]  # Rerun capsules start at their translation and run along +z
    start = np.asarray(skids.translations.as_arrow_array().to_pylist()[0])
    length = skids.lengths.as_arrow_array().to_pylist()[0]
    qx, qy, qz, qw = skids.quaternions.as_arrow_array().to_pylist()[0]
    axis_mat = np.empty(9)
    mujoco.mju_quat2Mat(axis_mat, np.array([qw, qx, qy, qz]))
    mid = start + axis_mat.reshape(3, 3)[:, 2] * length / 2
    np.testing.assert_allclose(t + rot @ mid, physics.named.data.geom_xpos["skid_left"], atol=1e-5)
    hub, axis = geo.rotors["main_rotor"]
    assert axis == 2
    np.testing.assert_allclose(t + rot @ hub, physics.named.data.site_xpos["main_rotor_hub"], atol=1e-6)


def test_record_needs_a_sink_and_flights(flights):
    with pytest.raises(ValueError, match="path"):
        rerun_log.record_flights(flights, None)
    with pytest.raises(ValueError, match="flight"):
        rerun_log.record_flights([], "unused.rrd")


def _fail_on_call(real, n: int, error: BaseException):
    """A wrapper of `real` that raises `error` on its n-th call (an interruption mid-write)."""
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == n:
            raise error
        return real(*args, **kwargs)

    return failing


def test_failed_recording_leaves_no_partial_file(flights, tmp_path, monkeypatch):
    out = tmp_path / "flights.rrd"
    out.write_bytes(b"previous")
    monkeypatch.setattr(
        rerun_log, "log_flight", _fail_on_call(rerun_log.log_flight, 2, RuntimeError("interrupted"))
    )
    with pytest.raises(RuntimeError, match="interrupted"):
        rerun_log.record_flights(flights, out)
    assert _leftovers(tmp_path) == ["flights.rrd"] and out.read_bytes() == b"previous"


# -- video ----------------------------------------------------------------------------------------------------


def _read(path: Path) -> np.ndarray:
    with imageio.get_reader(path) as reader:
        return np.stack(list(reader.iter_data()))


@pytest.mark.parametrize(("camera", "overlay"), [("chase", True), ("fixed", False)])
def test_render_flight_writes_the_video(flights, tmp_path, camera, overlay):
    flight = flights[0]
    out = tmp_path / "flight.mp4"
    info = render.render_flight(flight, out, camera=camera, width=160, height=120, overlay=overlay)
    n = len(flight.time_s)
    assert info["frames"] == n and (info["width"], info["height"]) == (160, 120)
    assert info["fps"] == pytest.approx(1 / flight.control_step_s)
    assert info["seconds"] == pytest.approx(n * flight.control_step_s)
    assert info["frames_per_s"] > 0
    assert _leftovers(tmp_path) == ["flight.mp4"]
    frames = _read(out)
    assert frames.shape == (n, 120, 160, 3)
    assert all(f.std() > 10 for f in frames), "blank frame"
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5, "frames do not change"


def test_tiled_video_has_one_tile_per_flight(flights, tmp_path):
    out = tmp_path / "tiled.mp4"
    info = render.render_flights_tiled(flights, out, tile_width=96, tile_height=64, columns=2)
    assert (info["rows"], info["columns"]) == (2, 2)
    assert (info["width"], info["height"]) == (2 * 96, 2 * 64)
    n = max(len(f.time_s) for f in flights)
    frames = _read(out)
    assert frames.shape == (n, 2 * 64, 2 * 96, 3) and info["frames"] == n
    assert frames[:, :64, :96].std() > 10 and frames[:, 64:, :96].std() > 10  # tiles 0 and 2
    assert frames[:, 64:, 96:].max() < 40  # no fourth flight: black
    short = frames[len(flights[2].time_s) :, 64:, :96].astype(int)  # the short flight holds its last frame
    assert np.abs(short - short[0]).mean() < 2


def test_setpoint_marker_follows_the_reference(flights):
    flight = flights[1]  # track
    k = len(flight.time_s) - 1
    assert np.linalg.norm(flight.setpoint_ned[k] - flight.setpoint_ned[0]) > 0.01
    with render.FlightScene(64, 48) as scene:
        scene.render(flight, k)
        site = scene.physics.named.data.site_xpos["setpoint"].copy()
    scene_physics = Physics.from_scene()  # held: dm_control's named index keeps only a weak reference to it
    site0 = scene_physics.named.model.site_pos["setpoint"]
    np.testing.assert_allclose(site, site0 + FLIP * flight.setpoint_ned[k], atol=1e-9)


@pytest.mark.parametrize(("width", "height"), [(161, 120), (160, 121), (0, 120)])
def test_bad_size_raises_value_error(flights, tmp_path, width, height):
    with pytest.raises(ValueError, match="width and height"):
        render.render_flight(flights[0], tmp_path / "x.mp4", width=width, height=height)
    with pytest.raises(ValueError, match="width and height"):
        render.render_flights_tiled(flights, tmp_path / "x.mp4", tile_width=width, tile_height=height)
    assert _leftovers(tmp_path) == []


def test_unknown_camera_raises_value_error(flights, tmp_path):
    with pytest.raises(ValueError, match="camera"):
        render.render_flight(flights[0], tmp_path / "x.mp4", camera="nose", width=64, height=48)
    assert _leftovers(tmp_path) == []


def test_egl_failure_raises_render_error_with_the_fix(flights, tmp_path, monkeypatch):
    def no_egl(*args, **kwargs):
        raise RuntimeError("eglInitialize() failed\nwith EGL_NOT_INITIALIZED")

    monkeypatch.setattr(mujoco, "Renderer", no_egl)
    with pytest.raises(render.RenderError) as err:
        render.render_flight(flights[0], tmp_path / "x.mp4", width=64, height=48)
    message = str(err.value)
    assert "\n" not in message
    assert "libegl1" in message and "MUJOCO_GL=egl" in message and "eglInitialize" in message
    assert _leftovers(tmp_path) == []


def test_failed_render_leaves_no_partial_file(flights, tmp_path, monkeypatch):
    out = tmp_path / "flight.mp4"
    out.write_bytes(b"previous")
    monkeypatch.setattr(render, "draw_text", _fail_on_call(render.draw_text, 5, KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        render.render_flight(flights[0], out, width=64, height=48)
    assert _leftovers(tmp_path) == ["flight.mp4"] and out.read_bytes() == b"previous"


def test_non_finite_samples_repeat_the_last_good_state(flights):
    state = flights[0].state.copy()
    state[-2:] = np.nan  # a crash can end a flight in a non-finite state
    flight = dataclasses.replace(flights[0], state=state)
    n = len(state)
    np.testing.assert_array_equal(render.last_finite_indices(flight), [*range(n - 2), n - 3, n - 3])


def test_static_style_does_not_hide_the_path_setpoint_and_wind(flights, monkeypatch, tmp_path):
    """Their static logs carry only style: a static positions/strips/vectors component (even an empty one)
    takes precedence over the per-sample one in Rerun, and the viewer would draw nothing."""
    static: dict[str, list] = {}
    real_log = rr.RecordingStream.log

    def spy(self, path, *archetypes, **kwargs):
        if kwargs.get("static"):
            static.setdefault(str(path), []).extend(archetypes)
        return real_log(self, path, *archetypes, **kwargs)

    monkeypatch.setattr(rr.RecordingStream, "log", spy)
    rec = rr.RecordingStream("test")
    rec.set_sinks(rr.FileSink(str(tmp_path / "spy.rrd")))
    rerun_log.log_flight(rec, flights[0], "flight_00", label=True)
    for entity, field in (("path", "strips"), ("setpoint", "positions"), ("wind", "vectors")):
        [style] = static[f"flight_00/{entity}"]
        assert getattr(style, field) is None, f"{entity}: static {field} would hide the per-sample ones"
        assert style.colors is not None
    assert static["flight_00/setpoint"][0].labels is not None
