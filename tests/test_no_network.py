"""No command reaches the network (issue 41, item 11): `heli export`, `heli eval`, `heli record` and the
browser check's launch run with their DNS lookups watched (tests/netwatch.py: Python's socket calls always,
every process's queries in a network namespace where root can open one) and attempt none; onnxruntime
leaves no telemetry database nor debug file behind."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest
from helpers import HELI, ROOT
from netwatch import namespace_available, watched

from tools import browser_check

POLICY = ROOT / "policies" / "hover_sac.pt"

LAUNCH = """
import sys
from playwright.sync_api import sync_playwright
from tools import browser_check as bc
with bc.serve_web_viewer() as viewer, sync_playwright() as pw:
    browser = bc.launch_chromium(pw)
    page = browser.new_page()
    page.goto(f"http://127.0.0.1:{viewer}/")
    page.wait_for_timeout(float(sys.argv[1]) * 1000)
    browser.close()
print("launched")
"""
"""The browser check's launch: the Rerun web viewer served, Chromium started with its flags, the viewer's
page open for a while (Chromium's background services ask for their hosts within seconds)."""


def _env(folder: Path) -> dict:
    return dict(os.environ, XDG_CACHE_HOME=str(folder / "cache"), HELI_MJ_CACHE=str(folder / "heli-cache"))


def test_the_watcher_sees_a_lookup(tmp_path):
    code = "import socket\ntry:\n    socket.getaddrinfo('example.com', 80)\nexcept OSError:\n    pass"
    _, lookups, _ = watched([sys.executable, "-c", code], tmp_path / "py")
    assert "python example.com" in lookups
    if namespace_available():
        _, lookups, _ = watched(["getent", "hosts", "example.org"], tmp_path / "native")
        assert "dns example.org" in lookups


def test_export_eval_and_record_look_nothing_up_and_leave_no_onnxruntime_files(tmp_path):
    onnx = tmp_path / "policy.onnx"
    commands = {
        "export": [HELI, "export", "--controller", f"sac:{POLICY}", "--out", str(onnx)],
        "eval": [HELI, "eval", "--controller", f"onnx:{onnx}", "--duration", "0.5", "--no-progress"],
        "record": [HELI, "record", "--controller", f"onnx:{onnx}", "--start", "1,0,0", "--duration", "0.5",
                   "--out", str(tmp_path / "flight.rrd"), "--no-progress"],
    }  # fmt: skip
    for name, cmd in commands.items():
        folder = tmp_path / name
        r, lookups, tmp = watched(cmd, folder, timeout=600, env=_env(folder))
        left = [p.name for p in tmp.iterdir()]
        shutil.rmtree(tmp)
        assert r.returncode == 0, (name, r.stderr[-2000:])
        assert lookups == [], name
        assert left == [], name  # no mat-debug-PID.log
        assert not (folder / "cache" / "Microsoft").exists(), name  # no telemetry queue or device id


def test_chromium_starts_with_its_background_services_off():
    for flag in ("--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--disable-default-apps", "--disable-domain-reliability",
                 "--disable-client-side-phishing-detection", "--no-pings"):  # fmt: skip
        assert flag in browser_check.CHROMIUM_ARGS
    assert browser_check.rerun_env("off")["CI"] == "1"  # rerun's analytics pipeline off


@pytest.mark.skipif(browser_check.check_problem() is not None, reason="no Chromium, Playwright or Rerun CLI")
@pytest.mark.skipif(not namespace_available(), reason="Chromium's and Rerun's lookups are native: needs root")
def test_the_browser_check_s_launch_looks_nothing_up(tmp_path):
    r, lookups, tmp = watched([sys.executable, "-c", LAUNCH, "20"], tmp_path, timeout=500, env=_env(tmp_path))
    shutil.rmtree(tmp, ignore_errors=True)
    assert r.returncode == 0 and "launched" in r.stdout, r.stderr[-2000:]
    assert lookups == []
