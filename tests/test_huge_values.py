"""Huge values are one line naming the flag, before any work (issue 41, items 15 and 16): a recording time
or viewer timeout of 1e300 for the browser check, a frame rate of 1e300 for `heli render` (it was blamed
on the video's write)."""

from __future__ import annotations

import pytest
from helpers import heli, tool

from viz.render import MAX_FPS, check_fps


@pytest.mark.parametrize("flag", ["--time", "--timeout"])
def test_check_recording_refuses_a_huge_time_in_one_line(capsys, tmp_path, flag):
    rc, err, _ = tool(capsys, "tools.check_recording", str(tmp_path / "x.rrd"), flag, "1e300")
    assert (
        rc == 2
        and len(err) == 1
        and err[0].startswith(f"python -m tools.check_recording: error: argument {flag}: ")
    )
    assert "1e300" in err[0]


def test_render_refuses_a_huge_frame_rate_before_flying(capsys, tmp_path):
    out = tmp_path / "x.mp4"
    rc, err, _ = heli(
        capsys, "render", "--fps", "1e300", "--start", "1,0,0", "--duration", "1", "--out", str(out)
    )
    assert (rc, err) == (
        2,
        [f"heli render: error: --fps must be a frame rate in (0, {MAX_FPS:g}] frames/s, got 1e+300"],
    )
    assert not out.exists()
    with pytest.raises(ValueError, match="fps must be a frame rate"):
        check_fps(float("inf"))


@pytest.mark.parametrize("start", ["1e300,0,0", "0,-2,0", "0,0,2.5"])
def test_a_start_outside_the_crash_box_is_one_line(capsys, tmp_path, start):
    out = tmp_path / "x.rrd"
    rc, err, _ = heli(capsys, "record", "--start", start, "--out", str(out))
    assert rc == 2 and len(err) == 1 and "each within +-2 m of the set-point" in err[0] and start in err[0]
    assert not out.exists()
