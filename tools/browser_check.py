"""Check that a Rerun recording displays: open it in the Rerun web viewer in headless Chromium, screenshot it.

What it does (`python -m tools.check_recording`, and tests/test_browser_check.py):

1. Serves the Rerun web viewer with the rerun-sdk's own CLI (`rerun --serve-web --bind 127.0.0.1`) and the
   recording(s) from a small HTTP file server on 127.0.0.1 (with the CORS header the viewer needs).
2. Opens `http://127.0.0.1:PORT/?url=<the .rrd>&renderer=webgl` in headless Chromium driven by Playwright
   (Debian's `chromium`, not a Playwright browser download; `make test` installs it where missing). WebGL,
   because the WebGPU path does not draw under Chromium's software rasteriser (SwiftShader). Every request
   off 127.0.0.1 is refused (the viewer asks for web fonts).
3. Waits for the data: polls the viewer's own state (the WebHandle's `viewer_state()`, the Viewer Control
   API's GetViewerStateResponse) until a recording is open, it has the timeline `sim_time`, and the viewer
   lists nothing as still loading. The seconds from opening the page to then are the load time.
4. Hides the blueprint and selection panels (so the views fill the page at known places), waits until two
   screenshots in a row are the same (a frame drawn), and saves one.
5. Compares the 3-D view's part of the page against the same page for the viewer's empty state: a
   recording with the same blueprint and no data (viz.rerun_log.write_blueprint_only). The check passes
   when the 3-D view is not blank (its pixels vary) and enough of them differ from the empty state.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heli_mj.files import write_atomic

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executables tried for Chromium, in order ($HELI_CHROMIUM first where set)."""

CHROMIUM_ARGS = (
    "--no-sandbox",  # CI and the set-up run as root, where Chromium's sandbox refuses to start
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    # no network but 127.0.0.1: every other host name fails in Chromium's own resolver, so neither a page (the
    # web viewer's fonts, version check and analytics) nor a background service asks a DNS server; and those
    # services off (updates, sync, safe browsing, autofill's server, domain reliability, metrics, pings)
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
    "--disable-domain-reliability",
    "--disable-client-side-phishing-detection",
    "--disable-breakpad",
    "--metrics-recording-only",
    "--no-pings",
    "--dns-prefetch-disable",
    "--disable-features=AutofillServerCommunication,OptimizationHints,MediaRouter,Translate,"
    "CertificateTransparencyComponentUpdater,DialMediaRouteProvider",
)
"""Chromium flags: software rendering (SwiftShader) for WebGL, as on a machine without a GPU, and no request
off the machine."""

THREE_D_REGION = (0.02, 0.12, 0.55, 0.85)
"""The part of the page (left, top, right, bottom as fractions) inside the 3-D view of a heli recording's
blueprint with the side panels hidden: the view spans the left 3/5 of the page, under its title bar."""

PIXEL_DIFF_LEVEL = 24
"""A pixel differs from the empty state when a colour channel differs by more than this (0-255)."""

MIN_CHANGED_FRACTION = 0.01
"""The least fraction of the 3-D view's pixels that must differ from the empty state."""

MIN_PIXEL_STD = 3.0
"""The least standard deviation of the 3-D view's grey levels (0-255): below, the view is blank."""


class BrowserCheckError(RuntimeError):
    """The browser check cannot run here, or the viewer never showed the recording (a one-line message)."""


@dataclass(frozen=True)
class Shot:
    """One recording opened in the viewer.

    Attributes:
        screenshot: the PNG written.
        load_s: seconds from opening the page to the viewer holding all the data.
        drawn_s: seconds from opening the page to the screenshot (two equal screenshots 1 s apart: the
            viewer has drawn the data and is idle).
        pixels: (h, w, 3) uint8 the screenshot.
    """

    screenshot: Path
    load_s: float
    drawn_s: float
    pixels: np.ndarray


@dataclass(frozen=True)
class CheckResult:
    """The outcome of check_recording.

    Attributes:
        screenshot: the recording's screenshot (PNG).
        empty_screenshot: the empty state's screenshot (PNG).
        load_s: the recording's load time in the viewer [s].
        drawn_s: the time until the viewer had drawn it and was idle [s].
        changed_fraction: the fraction of the 3-D view's pixels that differ from the empty state.
        pixel_std: the standard deviation of the 3-D view's grey levels in the recording's screenshot.
        rrd_bytes: the recording's size.
    """

    screenshot: Path
    empty_screenshot: Path
    load_s: float
    drawn_s: float
    changed_fraction: float
    pixel_std: float
    rrd_bytes: int

    @property
    def ok(self) -> bool:
        """The 3-D view is not blank and differs from the viewer's empty state."""
        return self.pixel_std >= MIN_PIXEL_STD and self.changed_fraction >= MIN_CHANGED_FRACTION

    def summary(self) -> str:
        """One line: size, load time and the two pixel measures."""
        return (
            f"{self.rrd_bytes / 1e6:.2f} MB, loaded in {self.load_s:.1f} s, drawn in {self.drawn_s:.1f} s; 3-D view: {100 * self.changed_fraction:.1f}% "
            f"of pixels differ from the empty state (need {100 * MIN_CHANGED_FRACTION:g}%), grey-level std "
            f"{self.pixel_std:.1f} (need {MIN_PIXEL_STD:g})"
        )  # fmt: skip


# -- what is needed -----------------------------------------------------------------------------------------


def chromium_executable() -> Path | None:
    """Chromium: $HELI_CHROMIUM where set, else the first of CHROMIUM_NAMES on PATH, else None."""
    given = os.environ.get("HELI_CHROMIUM")
    if given:
        return Path(given) if Path(given).is_file() else None
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return Path(found)
    return None


def rerun_cli() -> Path | None:
    """The `rerun` CLI of the rerun-sdk package beside this Python, else on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return beside
    found = shutil.which("rerun")
    return Path(found) if found else None


def launch_chromium(pw):
    """Headless Chromium (chromium_executable) with CHROMIUM_ARGS, from a Playwright instance."""
    return pw.chromium.launch(
        executable_path=str(chromium_executable()), headless=True, args=list(CHROMIUM_ARGS)
    )


def rerun_env(log_level: str) -> dict[str, str]:
    """The environment of a Rerun CLI process: its log at log_level and its analytics off (rerun 0.41's
    analytics pipeline starts only where $CI is unset, re_analytics' Pipeline::new; `rerun analytics disable`
    would change the user's own config), so that it sends nothing to tel.rerun.io."""
    return dict(os.environ, RUST_LOG=log_level, CI="1")


def check_problem() -> str | None:
    """Why the browser check cannot run here (no Chromium, no Playwright, no Rerun CLI), or None."""
    if chromium_executable() is None:
        where = f"$HELI_CHROMIUM={os.environ['HELI_CHROMIUM']} is not a file" if os.environ.get("HELI_CHROMIUM") else (
            f"none of {', '.join(CHROMIUM_NAMES)} is on PATH")  # fmt: skip
        return f"no Chromium: {where} (Debian: apt-get install chromium; `make chromium` does it as root)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "no Playwright: pip install -e '.[dev]' (the PyPI package `playwright`; no browser download needed)"
    if rerun_cli() is None:
        return f"no Rerun CLI: `rerun` is neither in {Path(sys.executable).parent} nor on PATH"
    return None


# -- the viewer's state -------------------------------------------------------------------------------------


def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def protobuf_fields(data: bytes) -> list[tuple[int, int | bytes]]:
    """The top-level (field number, value) pairs of a protobuf message: ints for varints, bytes otherwise.

    Raises:
        ValueError: not a protobuf message (an unknown wire type, or a field running past the end).
    """
    out: list[tuple[int, int | bytes]] = []
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, i = _varint(data, i)
        elif wire == 2:
            size, i = _varint(data, i)
            value = bytes(data[i : i + size])
            i += size
        elif wire == 1:
            value, i = bytes(data[i : i + 8]), i + 8
        elif wire == 5:
            value, i = bytes(data[i : i + 4]), i + 4
        else:
            raise ValueError(f"protobuf wire type {wire} is not one this reads")
        if i > len(data):
            raise ValueError("protobuf field runs past the end of the message")
        out.append((number, value))
    return out


def _encode_varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def _encode_message(number: int, payload: bytes) -> bytes:
    return _encode_varint(number << 3 | 2) + _encode_varint(len(payload)) + payload


def set_time_request(time_ns: int) -> bytes:
    """A ViewerControlRequest (rerun 0.41) that moves the active timeline's cursor to time_ns and pauses:
    6 set_time_cursor {3 time {1 value}}."""
    value = _encode_varint(1 << 3 | 0) + _encode_varint(time_ns)
    return _encode_message(6, _encode_message(3, value))


@dataclass(frozen=True)
class ViewerState:
    """What the web viewer reports of itself (the fields the check needs).

    Attributes:
        version: the viewer's version, e.g. "0.41.0".
        loading: what it lists as still loading (each a name).
        recordings: how many recordings it has open.
        timelines: the timeline names of its open recordings.
        cursor_ns: where the time cursor of the last open recording sits [ns], or None.
    """

    version: str
    loading: tuple[str, ...]
    recordings: int
    timelines: tuple[str, ...]
    cursor_ns: int | None = None


def parse_viewer_state(data: bytes) -> ViewerState:
    """Read a GetViewerStateResponse (rerun 0.41: 3 recordings {2 timelines {1 timeline {1 name}}, 3 cursor
    {3 time {1 value}}}, 6 viewer_version, 7 loading {1 name}).

    Raises:
        ValueError: not such a message.
    """
    version, loading, timelines, recordings, cursor = "", [], [], 0, None
    for number, value in protobuf_fields(data):
        if number == 6 and isinstance(value, bytes):
            version = value.decode()
        elif number == 7 and isinstance(value, bytes):
            loading.append(
                next((v.decode() for n, v in protobuf_fields(value) if n == 1 and isinstance(v, bytes)), "")
            )
        elif number == 3 and isinstance(value, bytes):
            recordings += 1
            for n, timeline in protobuf_fields(value):
                if n == 3 and isinstance(timeline, bytes):  # the time cursor {3 time {1 value}}
                    times = [v for k, v in protobuf_fields(timeline) if k == 3 and isinstance(v, bytes)]
                    cursor = (
                        next((v for k, v in protobuf_fields(times[0]) if k == 1), None) if times else None
                    )
                if n != 2 or not isinstance(timeline, bytes):
                    continue
                for m, ident in protobuf_fields(timeline):
                    if m == 1 and isinstance(ident, bytes):
                        timelines += [
                            v.decode() for k, v in protobuf_fields(ident) if k == 1 and isinstance(v, bytes)
                        ]
    return ViewerState(version=version, loading=tuple(loading), recordings=recordings, timelines=tuple(timelines), cursor_ns=cursor if isinstance(cursor, int) else None)  # fmt: skip


# -- serving ------------------------------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _FileHandler(http.server.SimpleHTTPRequestHandler):
    """Serves only the named files, with the CORS header the viewer (another origin) needs."""

    def __init__(self, *args, files: dict[str, Path], **kwargs) -> None:
        self._files = files
        super().__init__(*args, **kwargs)

    def translate_path(self, path: str) -> str:
        name = urllib.parse.unquote(urllib.parse.urlsplit(path).path).lstrip("/")
        return str(self._files.get(name, Path("/nonexistent")))

    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, format: str, *args) -> None:  # quiet
        pass


@contextlib.contextmanager
def serve_files(files: dict[str, Path]) -> Iterator[int]:
    """Serve files (URL name -> path) over HTTP on 127.0.0.1; yields the port."""
    handler = functools.partial(_FileHandler, files=files)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield int(server.server_address[1])
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def serve_web_viewer(timeout_s: float = 60.0) -> Iterator[int]:
    """The Rerun web viewer of the rerun-sdk's CLI on 127.0.0.1 (`rerun --serve-web`); yields its HTTP port.

    Raises:
        BrowserCheckError: no Rerun CLI, or the viewer did not answer within timeout_s.
    """
    cli = rerun_cli()
    if cli is None:
        raise BrowserCheckError("no Rerun CLI beside this Python or on PATH")
    web, grpc = free_port(), free_port()
    cmd = [str(cli), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web), "--port", str(grpc)]
    env = rerun_env("warn")
    # Its own process group: .venv/bin/rerun is a Python wrapper that starts the real binary as a child,
    # and both must go when the check ends.
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None:
                err = (
                    (proc.stderr.read() if proc.stderr else b"").decode(errors="replace").strip().splitlines()
                )
                raise BrowserCheckError(
                    f"`rerun --serve-web` exited ({proc.returncode}): {err[-1] if err else ''}"
                )
            if time.monotonic() > deadline:
                raise BrowserCheckError(
                    f"the Rerun web viewer did not answer on 127.0.0.1:{web} in {timeout_s:g} s"
                )
            time.sleep(0.2)
        yield web
    finally:
        _end_group(proc)


def _end_group(proc: subprocess.Popen) -> None:
    """Stop a process started with start_new_session=True and every process of its group."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # the real binary, where the wrapper went first


# -- the browser --------------------------------------------------------------------------------------------


def _png_pixels(png: bytes) -> np.ndarray:
    import imageio.v3 as iio

    return np.asarray(iio.imread(io.BytesIO(png)))[..., :3]


def open_in_viewer(
    browser,
    viewer_port: int,
    rrd_url: str,
    screenshot: Path,
    *,
    timeline: str | None = "sim_time",
    size: tuple[int, int] = (1600, 900),
    timeout_s: float = 600.0,
    at_time_s: float | None = None,
) -> Shot:
    """Open rrd_url in the web viewer in a fresh page of browser, wait for its data, and screenshot it.

    Args:
        browser: a Playwright Browser.
        viewer_port: the web viewer's port on 127.0.0.1.
        rrd_url: the recording's URL (on 127.0.0.1).
        screenshot: the PNG to write.
        timeline: wait until a recording with this timeline is open (None: any recording, e.g. one holding
            only a blueprint).
        size: the page's width and height in CSS pixels.
        timeout_s: the most seconds to wait for the viewer (start, data, a stable frame).
        at_time_s: once loaded, move the time cursor there [s] (paused), and wait until the viewer says so.

    Raises:
        BrowserCheckError: the viewer crashed, or did not show the data in time.
    """
    query = urllib.parse.urlencode({"url": rrd_url, "renderer": "webgl", "hide_welcome_screen": ""})
    context = browser.new_context(viewport={"width": size[0], "height": size[1]})
    try:
        page = context.new_page()
        page.route("**/*", _local_only)
        start = time.monotonic()
        deadline = start + timeout_s
        page.goto(f"http://127.0.0.1:{viewer_port}/?{query}", timeout=timeout_s * 1000)
        page.wait_for_function("window._handle !== undefined", timeout=timeout_s * 1000, polling=250)
        state = None
        while True:
            if page.evaluate("window._handle.has_panicked()"):
                raise BrowserCheckError(
                    f"the Rerun viewer crashed: {page.evaluate('window._handle.panic_message()')}"
                )
            state = parse_viewer_state(bytes(page.evaluate("Array.from(window._handle.viewer_state())")))
            opened = state.recordings > 0 and (timeline is None or timeline in state.timelines)
            if opened and not state.loading:
                break
            if time.monotonic() > deadline:
                raise BrowserCheckError(
                    f"the viewer did not load {rrd_url} in {timeout_s:g} s (still loading: {list(state.loading)}, "
                    f"timelines: {list(state.timelines)})"
                )
            renice_children()
            time.sleep(0.25)
        load_s = time.monotonic() - start
        if at_time_s is not None:
            _set_time(page, round(at_time_s * 1e9), deadline)
        for panel in ("blueprint", "selection"):
            page.evaluate(f"window._handle.override_panel_state('{panel}', 'hidden')")
        page.evaluate("window._handle.override_panel_state('time', 'collapsed')")
        previous = None
        while True:  # two equal screenshots in a row: a frame is drawn and nothing moves
            renice_children()
            time.sleep(1.0)
            png = page.screenshot()
            if previous is not None and png == previous:
                break
            previous = png
            if time.monotonic() > deadline:
                break  # still changing (something plays): take it as it is
        write_atomic(screenshot, png)  # never a truncated PNG under the real name (a full disk)
        drawn_s = time.monotonic() - start
        return Shot(screenshot=screenshot, load_s=load_s, drawn_s=drawn_s, pixels=_png_pixels(png))
    finally:
        context.close()


def _set_time(page, time_ns: int, deadline: float) -> None:
    """Move the time cursor to time_ns through the Viewer Control API and wait until the state reports it."""
    request = list(set_time_request(time_ns))
    page.evaluate("async (r) => { await window._handle.viewer_control(new Uint8Array(r)); }", request)
    while True:
        state = parse_viewer_state(bytes(page.evaluate("Array.from(window._handle.viewer_state())")))
        if state.cursor_ns == time_ns:
            return
        if time.monotonic() > deadline:
            raise BrowserCheckError(
                f"the viewer did not move its time cursor to {time_ns} ns (at {state.cursor_ns})"
            )
        time.sleep(0.25)


def renice_children() -> None:
    """Give this process's children (Chromium's processes) no better a priority than this one's.

    Chromium running as root raises its own GPU and browser processes' priority; on a shared machine
    a check run under `nice` should stay there.
    """
    try:
        import psutil
    except ImportError:
        return
    own = os.getpriority(os.PRIO_PROCESS, 0)
    for child in psutil.Process().children(recursive=True):
        with contextlib.suppress(psutil.Error, OSError):
            if child.nice() < own:
                child.nice(own)


def _local_only(route) -> None:
    """Let requests to 127.0.0.1 through; refuse every other (no traffic off this machine)."""
    host = urllib.parse.urlsplit(route.request.url).hostname
    if host == "127.0.0.1":
        route.continue_()
    else:
        route.abort()


def region_pixels(pixels: np.ndarray, region: Sequence[float] = THREE_D_REGION) -> np.ndarray:
    """The part of a screenshot inside region (left, top, right, bottom as fractions)."""
    h, w = pixels.shape[:2]
    left, top, right, bottom = region
    return pixels[int(top * h) : int(bottom * h), int(left * w) : int(right * w)]


def compare(
    pixels: np.ndarray, empty: np.ndarray, region: Sequence[float] = THREE_D_REGION
) -> tuple[float, float]:
    """(fraction of region's pixels that differ from empty, std of region's grey levels in pixels)."""
    a = region_pixels(pixels, region).astype(np.int16)
    b = region_pixels(empty, region).astype(np.int16)
    if a.shape != b.shape:
        raise ValueError(f"screenshots of different sizes: {a.shape} and {b.shape}")
    changed = float(np.mean(np.any(np.abs(a - b) > PIXEL_DIFF_LEVEL, axis=-1)))
    return changed, float(a.mean(axis=-1).std())


def rrd_flight_count(rrd: Path) -> int:
    """How many flights (flight_NN entities) a heli recording holds, from `rerun rrd stats`.

    Raises:
        BrowserCheckError: the CLI cannot read it, or it holds no flight.
    """
    cli = rerun_cli()
    if cli is None:
        raise BrowserCheckError("no Rerun CLI beside this Python or on PATH")
    r = subprocess.run([str(cli), "rrd", "stats", str(rrd)], capture_output=True, text=True, timeout=300,
                       env=rerun_env("off"))  # fmt: skip
    if r.returncode != 0:
        raise BrowserCheckError(f"{rrd} is not a recording the Rerun CLI can read")
    found = {int(m) for m in re.findall(r"^/flight_(\d+)/", r.stdout, flags=re.MULTILINE)}
    if not found:
        raise BrowserCheckError(f"{rrd} holds no heli flight (no /flight_NN entity)")
    return max(found) + 1


def check_recording(
    rrd: str | Path,
    screenshot: str | Path,
    *,
    empty_rrd: str | Path | None = None,
    size: tuple[int, int] = (1600, 900),
    timeout_s: float = 600.0,
    region: Sequence[float] = THREE_D_REGION,
    at_time_s: float | None = None,
) -> CheckResult:
    """Open a heli recording in the Rerun web viewer in headless Chromium and check that its 3-D view shows.

    Args:
        rrd: the recording (`heli record`).
        screenshot: where to write its screenshot (PNG); the empty state's goes beside it as NAME.empty.png.
        empty_rrd: the viewer's empty state to compare against; default: the blueprint of a recording with
            as many flights, without data (viz.rerun_log.write_blueprint_only), written beside screenshot.
        size: the page's width and height in CSS pixels.
        timeout_s: the most seconds to wait for each page.
        region: the part of the page inside the 3-D view (fractions: left, top, right, bottom).
        at_time_s: move the recording's time cursor there before the screenshot [s]; None: where the viewer
            opens it (the blueprint pauses it at the start).

    Returns:
        The result; result.ok says whether the check passed.

    Raises:
        BrowserCheckError: the check cannot run here (check_problem()), or the viewer never showed the data.
    """
    problem = check_problem()
    if problem is not None:
        raise BrowserCheckError(problem)
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright

    rrd, screenshot = Path(rrd), Path(screenshot)
    if not rrd.is_file():
        raise BrowserCheckError(f"no recording {rrd}")
    empty_png = screenshot.with_suffix(".empty.png")
    if empty_rrd is None:
        from viz.rerun_log import write_blueprint_only

        empty_rrd = write_blueprint_only(rrd_flight_count(rrd), screenshot.with_suffix(".empty.rrd"))
    files = {"recording.rrd": rrd, "empty.rrd": Path(empty_rrd)}
    try:
        with serve_web_viewer() as viewer, serve_files(files) as port, sync_playwright() as pw:
            browser = launch_chromium(pw)
            try:
                url = f"http://127.0.0.1:{port}/"
                empty = open_in_viewer(browser, viewer, url + "empty.rrd", empty_png, timeline=None, size=size,
                                       timeout_s=timeout_s)  # fmt: skip
                shot = open_in_viewer(browser, viewer, url + "recording.rrd", screenshot, size=size,
                                      timeout_s=timeout_s, at_time_s=at_time_s)  # fmt: skip
            finally:
                browser.close()
    except PlaywrightError as e:
        raise BrowserCheckError(f"Chromium: {str(e).splitlines()[0]}") from None
    changed, std = compare(shot.pixels, empty.pixels, region)
    return CheckResult(screenshot=screenshot, empty_screenshot=empty_png, load_s=shot.load_s,
                       drawn_s=shot.drawn_s, changed_fraction=changed, pixel_std=std, rrd_bytes=rrd.stat().st_size)  # fmt: skip
