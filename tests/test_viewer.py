"""`heli view` in a real window: dm_control's viewer under Xvfb, screenshot from Xvfb's own framebuffer; the GL
backend is the command's choice, not a side effect of `import heli_mj`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import HELI

XVFB = shutil.which("Xvfb")
SCREEN = (1024, 768)
_GL_VARS = ("MUJOCO_GL", "PYOPENGL_PLATFORM")


def read_xwd(path: Path) -> np.ndarray:
    """An Xvfb screen (-fbdir: an XWD file, 32 bits a pixel) as a (height, width, 3) uint8 RGB image."""
    raw = path.read_bytes()
    header = np.frombuffer(raw[:100], dtype=">u4")
    header_size, width, height = int(header[0]), int(header[4]), int(header[5])
    byte_order, bits_per_pixel, bytes_per_line, ncolors = (int(header[i]) for i in (7, 11, 12, 19))
    assert bits_per_pixel == 32, bits_per_pixel
    start = header_size + 12 * ncolors
    rows = np.frombuffer(raw[start : start + bytes_per_line * height], dtype=np.uint8)
    pixels = rows.reshape(height, bytes_per_line)[:, : 4 * width].reshape(height, width, 4)
    return pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., [1, 2, 3]]  # LSB first: B, G, R, x


def fuselage_pixels(image: np.ndarray) -> int:
    """Pixels of the fuselage's red (models/heli.xml, material "self": 0.85 0.18 0.12), which nothing else in
    the scene (sky, ground, set-point) has."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return int(np.sum((r > 80) & (r > 2 * g) & (r > 2 * b)))


@pytest.fixture()
def xvfb(tmp_path):
    """A virtual X screen: (DISPLAY, its framebuffer file)."""
    if XVFB is None:
        pytest.skip("no Xvfb (make xvfb installs Debian's xvfb)")
    server = subprocess.Popen(
        [XVFB, "-displayfd", "1", "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24", "-fbdir", str(tmp_path),
         "-nolisten", "tcp"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    display = f":{server.stdout.readline().strip()}"
    yield display, tmp_path / "Xvfb_screen0"
    server.terminate()
    server.wait(timeout=10)


def test_heli_view_draws_the_helicopter_in_a_window(xvfb, tmp_path):
    display, framebuffer = xvfb
    assert fuselage_pixels(read_xwd(framebuffer)) == 0  # the empty screen
    env = {k: v for k, v in os.environ.items() if k not in _GL_VARS} | {"DISPLAY": display}
    view = subprocess.Popen([HELI, "view", "--controller", "lqr", "--task", "hover"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        red, deadline = 0, time.monotonic() + 120
        while time.monotonic() < deadline and view.poll() is None and red < 2000:
            time.sleep(1.0)
            image = read_xwd(framebuffer)
            red = fuselage_pixels(image)
        assert view.poll() is None, view.communicate()[1][-2000:]  # still running: the window is open
    finally:
        view.terminate()
        view.communicate(timeout=30)
    # the fuselage covers a few thousand pixels of the 1024 x 768 window from the viewer's first camera
    assert red >= 2000, f"{red} fuselage pixels on the screen"
    assert image.reshape(-1, 3).std(axis=0).min() > 10  # a scene (sky, ground), not a flat colour


def test_heli_view_without_a_display_is_one_line(run_heli):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = run_heli("view", env=env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("heli view: error: it opens a window and there is no display"), r.stderr
    assert r.stderr.count("\n") == 1


def test_heli_view_with_egl_is_one_line(run_heli):
    r = run_heli("view", env=os.environ | {"DISPLAY": ":0", "MUJOCO_GL": "egl"})
    assert r.returncode == 2
    assert "needs MUJOCO_GL=glfw (or unset), and it is 'egl'" in r.stderr and r.stderr.count("\n") == 1


def _python(code: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)


def test_import_heli_mj_changes_no_environment_variable():
    env = {k: v for k, v in os.environ.items() if k not in _GL_VARS}
    r = _python(
        "import os; before = dict(os.environ); import heli_mj; print(dict(os.environ) == before)", env
    )
    assert r.stdout.strip() == "True", r.stderr[-2000:]


@pytest.mark.parametrize("first", ["dm_control.suite", "heli_mj"])
def test_rendering_headless_in_either_import_order(first):
    """MuJoCo's convention, MUJOCO_GL=egl, renders without a display whichever of dm_control and heli_mj is
    imported first (an import of heli_mj used to switch PyOpenGL to EGL under dm_control's GLFW)."""
    second = "heli_mj" if first == "dm_control.suite" else "dm_control.suite"
    code = (
        f"import {first}; import {second}; from dm_control import suite; import heli_mj\n"
        "env = suite.load('helicopter', 'hover'); env.reset()\n"
        "frame = env.physics.render(height=120, width=160, camera_id='chase')\n"
        "print(frame.shape, int(frame.std() > 5))"
    )
    env = {k: v for k, v in os.environ.items() if k not in (*_GL_VARS, "DISPLAY")} | {"MUJOCO_GL": "egl"}
    r = _python(code, env)
    assert r.stdout.strip() == "(120, 160, 3) 1", r.stderr[-2000:]
