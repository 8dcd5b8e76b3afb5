"""What the browser check serves on 127.0.0.1, and the processes it starts: the Rerun web viewer of the
rerun-sdk's own CLI (`rerun --serve-web`) in its own process group, and a small HTTP server of the recordings
with the CORS header the viewer needs (tools/browser_check.py drives the browser)."""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path


class BrowserCheckError(RuntimeError):
    """The browser check cannot run here, or the viewer never showed the recording (a one-line message)."""


def rerun_env(log_level: str) -> dict[str, str]:
    """The environment of a Rerun CLI process: its log at log_level and its analytics off (rerun 0.41's
    analytics pipeline starts only where $CI is unset, re_analytics' Pipeline::new; `rerun analytics disable`
    would change the user's own config), so that it sends nothing to tel.rerun.io."""
    return dict(os.environ, RUST_LOG=log_level, CI="1")


def rerun_cli() -> Path | None:
    """The `rerun` CLI of the rerun-sdk package beside this Python, else on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return beside
    found = shutil.which("rerun")
    return Path(found) if found else None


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
