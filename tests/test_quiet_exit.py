"""A Ctrl-C while `heli` exits (issue 41, item 21) ends it at once with status 130 and prints no "Exception
ignored" traceback."""

from __future__ import annotations

import subprocess
import sys

EXITING = """
import atexit, os, signal, sys, time

def interrupted_while_exiting():
    os.kill(os.getpid(), signal.SIGINT)  # the user's Ctrl-C, while the interpreter shuts down
    time.sleep(2)

atexit.register(interrupted_while_exiting)  # runs after the command, as worker joins and cleanups do
from heli.cli import main
sys.argv = ["heli", "--version"]
sys.exit(main())
"""


def test_a_ctrl_c_during_exit_is_quiet_and_130():
    r = subprocess.run([sys.executable, "-c", EXITING], capture_output=True, text=True, timeout=120)
    assert "Exception ignored" not in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 130
