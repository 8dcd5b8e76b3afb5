"""`heli record`, `heli render`, `heli plot` and `heli demo` as a user runs them."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

RERUN = str(Path(sys.executable).with_name("rerun"))


def test_record_one_start(tmp_path, run_heli):
    out = tmp_path / "f.rrd"
    r = run_heli("record", "--controller", "lqr", "--start", "0,0,1", "--duration", "0.6", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"rerun {out}" in r.stdout
    check = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr


def test_record_spawn_without_a_display_says_so_and_writes_the_rrd(tmp_path, run_heli):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = run_heli("record", "--controller", "trim", "--start", "0,0,1", "--duration", "0.3",
                 "--out", "sub/f.rrd", "--spawn", cwd=tmp_path, env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr.strip().splitlines() == [
        "heli record: --spawn: no display: $DISPLAY and $WAYLAND_DISPLAY are unset; the recording is written, "
        "not shown"
    ]
    assert (tmp_path / "sub" / "f.rrd").stat().st_size > 0
    viewer, rrd = shlex.split(r.stdout.split("open it with: ")[1])  # the hint, run from another folder
    assert Path(viewer).is_absolute() and rrd == str(tmp_path / "sub" / "f.rrd")
    check = subprocess.run(
        [viewer, "rrd", "verify", rrd], capture_output=True, text=True, timeout=120, cwd="/"
    )
    assert check.returncode == 0, check.stderr


def test_record_spawn_without_a_viewer_says_so(tmp_path, monkeypatch, capsys):
    from heli import cli
    from viz import rerun_viewer

    monkeypatch.setattr(rerun_viewer.shutil, "which", lambda *a, **k: None)
    out = tmp_path / "f.rrd"
    code = cli.main(["record", "--controller", "trim", "--start", "0,0,1", "--duration", "0.1", "--out",
                     str(out), "--spawn"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0 and len(err) == 1 and "--spawn: no Rerun viewer: `rerun` is neither on PATH" in err[0]
    assert out.stat().st_size > 0


def test_render_one_start(tmp_path, run_heli):
    out = tmp_path / "f.mp4"
    r = run_heli("render", "--start", "1,0,0", "--duration", "0.3", "--width", "320", "--height", "240",
                 "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape[1:3] == (240, 320) and len(frames) == 11  # 10 steps of 0.03 s + the first sample
    assert frames.std() > 5


def test_plot_flight_and_training_curve(tmp_path, run_heli):
    r = run_heli("plot", "--duration", "1", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("states_lqr_hover_0_0_1.png", "controls_lqr_hover_0_0_1.png"):
        image = iio.imread(tmp_path / name)
        assert image.shape[0] > 300 and image[..., :3].std() > 10  # not blank
    run = tmp_path / "run"
    run.mkdir()
    (run / "returns.csv").write_text(
        "iteration,frames,episodes,mean_return,std_return,min_return,max_return\n"
        + "".join(
            f"{i},{250 * i},2,{100 + 10 * i},{5 + i},{90 + 10 * i},{110 + 10 * i}\n" for i in range(1, 30)
        )
    )
    r = run_heli("plot", "--run", str(run), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    assert iio.imread(tmp_path / "curve_run.png")[..., :3].std() > 10


@pytest.mark.parametrize(
    "args, message",
    [
        (["record", "--out", "x.txt"], ".rrd"),
        (["render", "--out", "x.mp4", "--width", "641"], "even"),
        (["render", "--out", "x.avi"], ".mp4"),
        (["record", "--out", "x.rrd", "--start", "1,2"], "x,y,z"),
        (["plot", "--run", "/no/such/run"], "returns.csv"),
        (["record", "--out", "x.rrd", "--controller", "sac:/missing.pt"], "no checkpoint"),
    ],
)
def test_viz_cli_bad_input(tmp_path, args, message, run_heli):
    args = [str(tmp_path / a) if a.startswith("x.") else a for a in args]
    r = run_heli(*args)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert message in r.stderr
    assert not any(tmp_path.iterdir())  # nothing half-written
