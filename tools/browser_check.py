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

By job: this module drives the browser; tools/serving.py serves the viewer and the files and ends the
processes it starts; tools/viewer_state.py reads and writes the viewer's protobuf messages (the `protobuf`
package); tools/pixels.py holds the pixel statistics.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heli_mj.files import write_atomic
from tools.pixels import MIN_CHANGED_FRACTION, MIN_PIXEL_STD, THREE_D_REGION, compare, png_pixels
from tools.serving import BrowserCheckError, rerun_cli, rerun_env, serve_files, serve_web_viewer
from tools.viewer_state import parse_viewer_state, set_time_request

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


def launch_chromium(pw):
    """Headless Chromium (chromium_executable) with CHROMIUM_ARGS, from a Playwright instance."""
    return pw.chromium.launch(
        executable_path=str(chromium_executable()), headless=True, args=list(CHROMIUM_ARGS)
    )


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


# -- the browser --------------------------------------------------------------------------------------------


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
        return Shot(screenshot=screenshot, load_s=load_s, drawn_s=drawn_s, pixels=png_pixels(png))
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
