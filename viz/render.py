"""Off-screen video of flights: replay recorded states through the MuJoCo scene, render with EGL, write MP4.

Rendering without a display needs MuJoCo's EGL backend, which Mesa provides in software (about 11 ms a
640x480 frame with models/scene.xml's cheap visual settings, docs/DESIGN.md). mujoco picks its GL backend
once, when first imported, from MUJOCO_GL: set MUJOCO_GL=egl in the environment before starting Python (the
`heli` command does where there is no display). make_renderer turns a failing context into a RenderError
naming the fix.

Videos are H.264 (libx264, yuv420p) MP4 files written by imageio's ffmpeg plugin to a temporary file beside
the target and moved into place only when complete, so an error leaves no partial file. By default a video
plays in real time: one frame per recorded sample at fps = 1 / control step (100/3 = 33.33 fps for the 0.03 s
step; imageio-ffmpeg passes it to ffmpeg as the exact fraction 100/3).
"""

from __future__ import annotations

import errno
import importlib
import math
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from aero.state import EULER
from heli_mj.files import TEMPORARY_SUFFIX, atomic_path, disk_full_note
from heli_mj.flight import FlightRecord
from heli_mj.frames import FLIP
from heli_mj.physics import SETPOINT_SITE, Physics, named_id, setpoint_world

CAMERAS = ("chase", "fixed")
"""The cameras of models/: "chase" follows the centre of mass, "fixed" looks at the set-point from the side."""

EGL_FIX = (
    "off-screen rendering needs EGL: install Mesa's libegl1 and libgl1-mesa-dri "
    "(Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri) and set MUJOCO_GL=egl before importing mujoco"
)
_SKID_GROUP = 3  # heli.xml draws the skids as collision geoms (group 3); show them


class RenderError(RuntimeError):
    """Off-screen rendering is unavailable: no working EGL (or another GL backend was chosen)."""


# -- renderer -----------------------------------------------------------------------------------------------


def gl_backend() -> str | None:
    """The GL backend mujoco chose at import ("egl", "osmesa", "glfw", "" = default), or None if unknown."""
    for name in ("mujoco.rendering.classic.gl_context", "mujoco.gl_context"):
        try:
            backend = getattr(importlib.import_module(name), "_MUJOCO_GL", None)
        except ImportError:
            continue
        if backend is not None:
            return backend
    return None


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """Create an off-screen renderer of width x height pixels.

    Args:
        model: the MuJoCo model to render.
        width: image width [px], even, at most the model's offscreen buffer width.
        height: image height [px], even, at most the buffer height.

    Raises:
        ValueError: an odd, non-positive or too large size.
        RenderError: the GL context could not be created (no EGL, or another backend chosen at import);
            its one-line message names the fix.
    """
    check_size(width, height, model)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # EGL failures surface as ImportError, OSError, RuntimeError, FatalError, ...
        raise RenderError(_render_error_message(err)) from err


def _render_error_message(err: BaseException) -> str:
    cause = " ".join(str(err).split()) or type(err).__name__
    backend = gl_backend()
    note = ""
    if backend is not None and backend != "egl":
        note = (
            f"; mujoco was imported with MUJOCO_GL={backend or '(unset)'} and cannot switch backends in a "
            "running process: set MUJOCO_GL=egl before anything imports mujoco"
        )
    return f"{EGL_FIX} (creating the renderer failed: {type(err).__name__}: {cause[:200]}){note}"


def check_size(width: int, height: int, model: mujoco.MjModel | None = None) -> None:
    """Raise ValueError unless width x height [px] is positive, even (yuv420p) and fits the offscreen buffer."""
    if not all(isinstance(v, (int, np.integer)) and v > 0 for v in (width, height)):
        raise ValueError(f"width and height must be positive integers, got {width}x{height}")
    if width % 2 or height % 2:
        raise ValueError(f"width and height must be even for H.264 yuv420p video, got {width}x{height}")
    if model is not None:
        bw, bh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > bw or height > bh:
            raise ValueError(
                f"{width}x{height} exceeds the model's offscreen buffer {bw}x{bh} (<visual><global>)"
            )


def _check_camera(model: mujoco.MjModel, camera: str) -> None:
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise ValueError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")


class FlightScene:
    """One scene and renderer that draw any sample of any flight (set-point marker included).

    Args:
        width: image width [px] (even).
        height: image height [px] (even).
        camera: "chase" or "fixed".
    """

    def __init__(self, width: int, height: int, camera: str = "chase") -> None:
        self.physics = Physics.from_scene()
        model = self.physics.model.ptr
        _check_camera(model, camera)
        self.camera = camera
        self.renderer = make_renderer(model, width, height)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[_SKID_GROUP] = 1
        self._site = named_id(model, mujoco.mjtObj.mjOBJ_SITE, SETPOINT_SITE)
        self._site_pos0 = setpoint_world(model)

    def render(self, flight: FlightRecord, k: int) -> np.ndarray:
        """Render sample k of flight: (height, width, 3) uint8 RGB."""
        self.physics.model.site_pos[self._site] = self._site_pos0 + FLIP * flight.setpoint_ned[k]
        self.physics.set_state(flight.state[k])
        self.renderer.update_scene(self.physics.data.ptr, camera=self.camera, scene_option=self.option)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> FlightScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def last_finite_indices(flight: FlightRecord) -> np.ndarray:
    """(n + 1,) for each sample, the latest sample at or before it whose state is finite (a crash may end in NaN)."""
    finite = np.all(np.isfinite(flight.state), axis=1) & np.all(np.isfinite(flight.setpoint_ned), axis=1)
    if not finite[0]:
        raise ValueError("the flight's first state is not finite; nothing to render")
    idx = np.where(finite, np.arange(len(finite)), 0)
    return np.maximum.accumulate(idx)


# -- overlay ------------------------------------------------------------------------------------------------


def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow < 10.1 or no FreeType: the fixed bitmap font
        return ImageFont.load_default()


def overlay_lines(flight: FlightRecord, k: int) -> list[str]:
    """The overlay text of sample k: time [s], position error [m], Euler angles [deg]."""
    err = flight.position_error_ned[k]
    phi, theta, psi = np.degrees(flight.state[k, EULER])
    return [
        f"t {flight.time_s[k]:5.2f} s   |e| {np.linalg.norm(err):.3f} m",
        f"e NED {err[0]:+.2f} {err[1]:+.2f} {err[2]:+.2f} m",
        f"phi {phi:+5.1f}  theta {theta:+5.1f}  psi {psi:+6.1f} deg",
    ]


def draw_text(image: np.ndarray, lines: Sequence[str], font_px: int, color=(255, 255, 255)) -> np.ndarray:
    """Draw lines of text on a dark box in the top-left corner (only that corner goes through Pillow).

    Args:
        image: (h, w, 3) uint8, changed in place and returned.
        lines: the text, one entry a line.
        font_px: font size [px].
        color: RGB of the text.
    """
    font = _font(font_px)
    pad, step = max(2, font_px // 4), int(font_px * 1.25)
    box_w = min(image.shape[1], int(max(font.getlength(s) for s in lines)) + 2 * pad)
    box_h = min(image.shape[0], step * len(lines) + 2 * pad)
    corner = Image.fromarray(image[:box_h, :box_w])
    dark = Image.new("RGB", corner.size, (0, 0, 0))
    corner = Image.blend(corner, dark, 0.55)
    draw = ImageDraw.Draw(corner)
    for i, s in enumerate(lines):
        draw.text((pad, pad + i * step), s, fill=color, font=font)
    image[:box_h, :box_w] = np.asarray(corner)
    return image


def start_label(start_ned: np.ndarray) -> str:
    """A start offset as 'start +1 -1 +1' (NED, m)."""
    return "start " + " ".join(f"{v:+.0f}" if float(v).is_integer() else f"{v:+.1f}" for v in start_ned)


# -- video --------------------------------------------------------------------------------------------------


MAX_FPS = 1000.0
"""The highest frame rate a video may be written at [frames/s]: ffmpeg takes the rate as a bounded rational
(1e300 fails inside the writer, which would be reported as a failed write)."""


def check_fps(fps: float, name: str = "fps") -> float:
    """fps as a float in (0, MAX_FPS], else a ValueError naming it."""
    fps = float(fps)
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ValueError(f"{name} must be a frame rate in (0, {MAX_FPS:g}] frames/s, got {fps:g}")
    return fps


def default_fps(flight: FlightRecord, fps: float | None) -> float:
    """fps (checked: check_fps), or 1 / control step (real time: 33.33 for 0.03 s) when None."""
    return check_fps(1.0 / flight.control_step_s if fps is None else fps)


@contextmanager
def atomic_video(out_path: str | Path, fps: float) -> Iterator:
    """An imageio ffmpeg writer (libx264, yuv420p) to a temporary .mp4 beside out_path (heli_mj.files.
    atomic_path), moved there once complete and read back.

    On any error (KeyboardInterrupt included) the temporary file is removed and out_path is left as it was.
    """
    out = Path(out_path)
    with atomic_path(out, suffix=f"{TEMPORARY_SUFFIX}{out.suffix}") as tmp:
        writer = imageio.get_writer(
            tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
            macro_block_size=2, ffmpeg_log_level="quiet",
        )  # fmt: skip
        try:
            yield writer
        except OSError as e:  # ffmpeg quit (a full disk): imageio says so in many lines
            why = f"ffmpeg stopped ({str(e).splitlines()[0]}){disk_full_note(out)}"
            raise OSError(errno.EIO, why, str(out)) from None
        finally:
            writer.close()
        _check_video(tmp, out)


def _check_video(tmp: Path, out: Path) -> None:
    """Read the finished video's header back: ffmpeg does not report a failed write of its index (the moov
    atom, written last) to imageio, which would leave an unplayable file.

    Raises:
        OSError: the video cannot be read back.
    """
    import imageio_ffmpeg

    try:
        frames = imageio_ffmpeg.read_frames(str(tmp))
        next(frames)
        frames.close()
    except (OSError, RuntimeError, StopIteration):
        raise OSError(
            errno.EIO, f"ffmpeg could not finish the video{disk_full_note(out)}", str(out)
        ) from None


def render_flight(
    flight: FlightRecord,
    out_path: str | Path,
    camera: str = "chase",
    width: int = 640,
    height: int = 480,
    fps: float | None = None,
    overlay: bool = True,
    progress: bool = False,
) -> dict:
    """Replay a flight through the MuJoCo scene and write it as an MP4, one frame per recorded sample.

    Args:
        flight: the flight (its n + 1 states give n + 1 frames; non-finite states repeat the last good one).
        out_path: the .mp4 to write (atomically).
        camera: "chase" (follows the helicopter) or "fixed" (side view of the set-point).
        width: frame width [px], even, at most 1280.
        height: frame height [px], even, at most 960.
        fps: frames per second of the video; None: 1 / control step (real time).
        overlay: draw time, position error and Euler angles in the top-left corner.
        progress: show a progress bar (tqdm, stderr) over the frames.

    Returns:
        {"path", "frames", "width", "height", "fps", "seconds" (video length), "frames_per_s" (frames
        rendered, overlaid and encoded per wall-clock second), "render_frames_per_s" (MuJoCo rendering alone)}.

    Raises:
        ValueError: odd or too large size, unknown camera, bad fps.
        RenderError: no working off-screen GL (EGL).
    """
    check_size(width, height)
    fps = default_fps(flight, fps)
    font_px = max(10, height // 32)
    src = last_finite_indices(flight)
    render_s = 0.0
    with FlightScene(width, height, camera) as scene, atomic_video(out_path, fps) as writer:
        t0 = time.perf_counter()
        for k in tqdm(range(len(src)), desc="render", unit="frame", disable=not progress, leave=False):
            t1 = time.perf_counter()
            frame = scene.render(flight, int(src[k]))
            render_s += time.perf_counter() - t1
            if overlay:
                frame = draw_text(frame, overlay_lines(flight, int(src[k])), font_px)
            writer.append_data(frame)
        elapsed = time.perf_counter() - t0
    return _summary(out_path, len(src), width, height, fps, elapsed, render_s)


def _summary(path, frames: int, width: int, height: int, fps: float, elapsed: float, render_s: float) -> dict:
    return {
        "path": Path(path),
        "frames": frames,
        "width": width,
        "height": height,
        "fps": fps,
        "seconds": frames / fps,
        "frames_per_s": frames / elapsed if elapsed > 0 else float("inf"),
        "render_frames_per_s": frames / render_s if render_s > 0 else float("inf"),
    }


def render_flights_tiled(
    flights: Sequence[FlightRecord],
    out_path: str | Path,
    tile_width: int = 320,
    tile_height: int = 240,
    columns: int = 9,
    camera: str = "chase",
    fps: float | None = None,
    progress: bool = False,
) -> dict:
    """Render several flights (e.g. the 27 starts) side by side as one MP4, one tile per flight.

    Tiles fill rows of `columns` left to right in the order given (27 flights: 3 rows x 9 columns); each is
    labelled with its start and position error. A flight shorter than the longest holds its last frame.
    One renderer draws every tile.

    Args:
        flights: the flights.
        out_path: the .mp4 to write (atomically).
        tile_width: tile width [px], even.
        tile_height: tile height [px], even.
        columns: tiles per row.
        camera: "chase" or "fixed".
        fps: frames per second; None: 1 / control step of the first flight (real time).
        progress: show a progress bar (tqdm, stderr) over the tiled frames.

    Returns:
        As render_flight, with "width" = columns * tile_width and "height" = rows * tile_height, plus
        "rows" and "columns"; "frames_per_s" counts tiled frames.

    Raises:
        ValueError: no flights, odd tile size, columns < 1, unknown camera, bad fps.
        RenderError: no working off-screen GL (EGL).
    """
    if not flights:
        raise ValueError("render_flights_tiled needs at least one flight")
    if columns < 1:
        raise ValueError(f"columns must be at least 1, got {columns}")
    check_size(tile_width, tile_height)
    columns = min(columns, len(flights))
    rows = math.ceil(len(flights) / columns)
    fps = default_fps(flights[0], fps)
    sources = [last_finite_indices(f) for f in flights]
    n_frames = max(len(s) for s in sources)
    font_px = max(10, tile_height // 18)
    canvas = np.zeros((rows * tile_height, columns * tile_width, 3), dtype=np.uint8)
    last: dict[int, np.ndarray] = {}  # finished flights: their final tile
    render_s = 0.0
    with FlightScene(tile_width, tile_height, camera) as scene, atomic_video(out_path, fps) as writer:
        t0 = time.perf_counter()
        for k in tqdm(range(n_frames), desc="render", unit="frame", disable=not progress, leave=False):
            for i, (flight, src) in enumerate(zip(flights, sources, strict=True)):
                if i in last:
                    tile = last[i]
                else:
                    j = int(src[min(k, len(src) - 1)])
                    t1 = time.perf_counter()
                    tile = scene.render(flight, j)
                    render_s += time.perf_counter() - t1
                    tile = draw_text(tile, _tile_lines(flight, j), font_px, _tile_color(flight, k, len(src)))
                    if k >= len(src) - 1:
                        last[i] = tile
                r, c = divmod(i, columns)
                canvas[r * tile_height : (r + 1) * tile_height, c * tile_width : (c + 1) * tile_width] = tile
            writer.append_data(canvas)
        elapsed = time.perf_counter() - t0
    out = _summary(out_path, n_frames, columns * tile_width, rows * tile_height, fps, elapsed, render_s)
    return {**out, "rows": rows, "columns": columns}


def _tile_lines(flight: FlightRecord, k: int) -> list[str]:
    err = float(np.linalg.norm(flight.position_error_ned[k]))
    return [start_label(flight.start_ned), f"|e| {err:.2f} m"]


def _tile_color(flight: FlightRecord, k: int, n: int) -> tuple[int, int, int]:
    """White while flying; red once a crashed flight has ended."""
    return (255, 90, 80) if flight.crashed and k >= n - 1 else (255, 255, 255)
