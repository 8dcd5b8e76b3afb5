"""tools.browser_check and `python -m tools.check_recording`: a recording opened in the Rerun web viewer in headless Chromium.

The browser test needs Debian's Chromium (`make test` installs it where missing, as root with apt-get) and
the dev dependency Playwright; without them it is skipped, saying which is missing.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from helpers import one_line_error, run_module

from tools import browser_check, viewer_state


def _varint(value: int) -> bytes:
    """The test's own protobuf encoding (independent of tools.viewer_state): a base-128 varint."""
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def _enc(number: int, payload: bytes) -> bytes:
    """A length-delimited field."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def test_viewer_state_is_read_from_its_protobuf():
    """A GetViewerStateResponse built by hand: one recording with timeline sim_time, its cursor, one loading,
    and fields the check does not read (1, and a recording's 1), which protobuf's parser skips."""
    timeline = _enc(1, _enc(1, b"sim_time"))
    cursor = _enc(3, _enc(1, b"sim_time") + _enc(3, bytes([1 << 3]) + _varint(1_500_000_000)))
    recording = _enc(1, b"Recording:heli-mj:abc") + _enc(2, timeline) + cursor
    state = _enc(1, b"about:recording") + _enc(3, recording) + _enc(6, b"0.41.0") + _enc(7, _enc(1, b"f.rrd"))
    parsed = viewer_state.parse_viewer_state(state)
    assert parsed.version == "0.41.0" and parsed.recordings == 1
    assert parsed.timelines == ("sim_time",) and parsed.loading == ("f.rrd",)
    assert parsed.cursor_ns == 1_500_000_000
    empty = viewer_state.parse_viewer_state(_enc(6, b"0.41.0"))
    assert empty.recordings == 0 and empty.timelines == () and empty.loading == () and empty.cursor_ns is None
    with pytest.raises(ValueError, match="not a viewer state"):
        viewer_state.parse_viewer_state(bytes([0x0F]))  # field 1, wire type 7


def test_set_time_request_encodes_the_time():
    request = viewer_state.set_time_request(2_000_000_000)
    assert request == _enc(6, _enc(3, bytes([1 << 3]) + _varint(2_000_000_000)))


def test_compare_tells_a_drawn_view_from_a_blank_one():
    rng = np.random.default_rng(0)
    empty = np.full((100, 200, 3), 240, dtype=np.uint8)
    drawn = empty.copy()
    drawn[40:60, 20:80] = rng.integers(0, 255, (20, 60, 3), dtype=np.uint8)  # inside THREE_D_REGION
    changed, std = browser_check.compare(drawn, empty)
    assert changed > browser_check.MIN_CHANGED_FRACTION and std > browser_check.MIN_PIXEL_STD
    assert browser_check.compare(empty, empty) == (0.0, 0.0)
    outside = empty.copy()
    outside[:, 150:] = 0  # the right-hand panels only: the 3-D view is unchanged
    assert browser_check.compare(outside, empty)[0] == 0.0


def test_check_recording_cli_errors_in_one_line(tmp_path):
    r = run_module("tools.check_recording", str(tmp_path / "missing.rrd"))
    assert r.returncode == 2 and "no recording" in one_line_error(r)
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"not checked: there is no Chromium")
    r = run_module(
        "tools.check_recording", str(rrd), env=dict(os.environ, HELI_CHROMIUM=str(tmp_path / "none"))
    )
    assert r.returncode == 1 and "no Chromium" in one_line_error(r)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Three LQR hover flights of 1 s (the several-flight layout), written by `heli record`'s code."""
    from agents.evaluate import evaluate
    from viz.rerun_log import record_flights

    starts = [(1.0, -1.0, 1.0), (0.0, 0.0, -1.0), (-1.0, 1.0, 0.0)]
    _, flights = evaluate("lqr", "hover", seed=0, duration_s=1.0, keep_flights=True, starts=starts)
    return record_flights(flights, tmp_path_factory.mktemp("rec") / "three.rrd")


def test_recording_displays_in_headless_chromium(recording, tmp_path):
    problem = browser_check.check_problem()
    if problem is not None:
        pytest.skip(problem)
    out = tmp_path / "three.png"
    # a quarter of the default page: SwiftShader draws every frame on the CPU (55 s against 95 s here)
    result = browser_check.check_recording(recording, out, at_time_s=0.6, timeout_s=300, size=(800, 450))
    assert result.ok, result.summary()
    assert out.is_file() and result.empty_screenshot.is_file() and result.load_s > 0
    shot = browser_check.png_pixels(out.read_bytes())
    empty = browser_check.png_pixels(result.empty_screenshot.read_bytes())
    assert shot.shape == empty.shape == (450, 800, 3)
    # the empty state really is empty: its 3-D view is (nearly) one colour, the recording's is not
    assert browser_check.compare(empty, empty)[1] < result.pixel_std


def test_web_viewer_server_leaves_no_process_behind():
    """`.venv/bin/rerun` is a wrapper that starts the real binary: both must be gone after serve_web_viewer."""
    if browser_check.rerun_cli() is None:
        pytest.skip("no Rerun CLI")
    psutil = pytest.importorskip("psutil")
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    with browser_check.serve_web_viewer() as port:
        assert port > 0
        started = {p.pid for p in psutil.Process().children(recursive=True)} - before
        assert started
    time.sleep(0.5)
    alive = [
        pid
        for pid in started
        if psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    ]
    assert not alive, f"left running: {alive}"
