"""Run a command and record every DNS lookup it attempts (tests/test_no_network.py).

Two watchers, both on where they can be:
- Python's: a sitecustomize on PYTHONPATH patches socket.getaddrinfo, gethostbyname(_ex) and
  create_connection in every Python process the command starts; a name other than a loopback one is
  written to the log and refused.
- the system's, for native code too (Rust's Rerun, onnxruntime's C++, Chromium): as root with `unshare`, the
  command runs in a network namespace of its own (loopback only) whose /etc/resolv.conf names a recorder on
  127.0.0.1:53 that logs each query's name and refuses it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

LOCAL_NAMES = ("localhost", "127.0.0.1", "::1", "0.0.0.0", "")
"""Names a lookup of which stays on the machine."""

SITECUSTOMIZE = r"""
import os, socket

_LOG = os.environ["NETWATCH_LOG"]
_LOCAL = {LOCAL}


def _seen(host):
    host = host.decode() if isinstance(host, bytes) else str(host if host is not None else "")
    if host in _LOCAL or host.startswith("127."):
        return
    with open(_LOG, "a") as f:
        f.write(f"python {host}\n")
    raise OSError(f"netwatch: a lookup of {host} was attempted")


def _wrap(fn, pick):
    def wrapped(*args, **kwargs):
        _seen(pick(args, kwargs))
        return fn(*args, **kwargs)
    return wrapped


socket.getaddrinfo = _wrap(socket.getaddrinfo, lambda a, k: a[0] if a else k.get("host"))
socket.gethostbyname = _wrap(socket.gethostbyname, lambda a, k: a[0])
socket.gethostbyname_ex = _wrap(socket.gethostbyname_ex, lambda a, k: a[0])
socket.create_connection = _wrap(socket.create_connection, lambda a, k: (a[0] if a else k["address"])[0])
""".replace("{LOCAL}", repr(set(LOCAL_NAMES)))

RECORDER = r"""
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 53))
log = open(sys.argv[1], "a", buffering=1)
open(sys.argv[2], "w").close()  # ready
while True:
    data, addr = s.recvfrom(4096)
    labels, i = [], 12
    while i < len(data) and data[i]:
        labels.append(data[i + 1 : i + 1 + data[i]].decode(errors="replace"))
        i += 1 + data[i]
    log.write("dns " + ".".join(labels) + "\n")
    s.sendto(data[:2] + b"\x81\x85" + data[4:6] + b"\x00" * 6 + data[12 : i + 5], addr)  # REFUSED
"""

WRAPPER = r"""
set -e
ip link set lo up
mount --bind "$NETWATCH_DIR/resolv.conf" /etc/resolv.conf
python3 "$NETWATCH_DIR/recorder.py" "$NETWATCH_LOG" "$NETWATCH_DIR/ready" &
recorder=$!
for _ in $(seq 100); do [ -e "$NETWATCH_DIR/ready" ] && break; sleep 0.05; done
set +e
"$@"
status=$?
kill $recorder
exit $status
"""


def namespace_available() -> bool:
    """Whether the system watcher can run here: root, `unshare`, `ip` and `mount`, and a namespace opens."""
    if os.geteuid() != 0 or not all(shutil.which(t) for t in ("unshare", "ip", "mount", "python3")):
        return False
    r = subprocess.run(["unshare", "--net", "--mount", "true"], capture_output=True)
    return r.returncode == 0


def watched(cmd: list[str], folder: Path, timeout: float = 600, env: dict | None = None):
    """Run cmd with DNS lookups watched; returns (the completed process, the lookups: 'python NAME' or
    'dns NAME' lines, the command's TMPDIR). folder holds the watchers' files; the TMPDIR is a fresh folder
    with a short name (Chromium's socket paths must fit 108 bytes), left for the caller to look into."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sitecustomize.py").write_text(SITECUSTOMIZE)
    log = folder / "lookups.log"
    log.write_text("")
    tmp = Path(tempfile.mkdtemp(prefix="netwatch-"))
    env = dict(env or os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(folder), env.get("PYTHONPATH", "")]))
    env.update(NETWATCH_LOG=str(log), NETWATCH_DIR=str(folder), TMPDIR=str(tmp))
    if namespace_available():
        (folder / "recorder.py").write_text(RECORDER)
        (folder / "resolv.conf").write_text("nameserver 127.0.0.1\noptions attempts:1 timeout:1\n")
        (folder / "wrapper.sh").write_text(WRAPPER)
        cmd = ["unshare", "--net", "--mount", "--fork", "sh", str(folder / "wrapper.sh"), *cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    return r, [ln for ln in log.read_text().splitlines() if ln.strip()], tmp


def python() -> str:
    """The Python that runs the project (the venv's)."""
    return sys.executable
