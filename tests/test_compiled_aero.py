"""agents.sac.compiled_aero, BatchedHelicopter's aero compiled by torch: it flies numpy's trajectories, is
compiled once and loaded by a second process, and leaves the host on numpy where it cannot be used."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import aero
from aero.state import FLAPPING, RIGID_BODY
from agents.sac import aot
from agents.sac import compiled_aero as ca
from agents.sac.compiled_aero import AERO_RTOL, compiled_aero
from heli_mj.airframe import DEFAULT_SPREAD, draw_airframe
from heli_mj.batched import BatchedHelicopter, aero_step

N = 5
HAS_CXX = shutil.which(os.environ.get("CXX", "g++")) is not None


def _start(heli: BatchedHelicopter, seed: int = 3) -> None:
    """Perturbed hover states, controls and winds (as test_batched's equivalence test)."""
    x_trim, u_trim = aero.hover_trim()
    rng = np.random.default_rng(seed)
    states = np.tile(x_trim, (heli.n, 1))
    states[:, RIGID_BODY] += 0.3 * rng.standard_normal((heli.n, 12))
    states[:, FLAPPING] += 0.02 * rng.standard_normal((heli.n, 4))
    heli.set_state(None, states)
    heli.set_controls(u_trim + 0.05 * rng.standard_normal((heli.n, 4)))
    heli.set_wind_ned(rng.standard_normal((heli.n, 3)))


def _flown(compiled: bool, steps: int = 200) -> BatchedHelicopter:
    heli = BatchedHelicopter(N, aero_kernel=compiled_aero if compiled else None)
    _start(heli)
    heli.step(steps)
    return heli


@pytest.mark.skipif(not HAS_CXX, reason="no C++ compiler (make test installs g++)")
def test_the_compiled_aero_flies_numpy_s_trajectory_and_a_second_process_loads_it(
    tmp_path, monkeypatch, capsys
):
    """The suite's one compile of the aero: 200 physics steps within 1e-9 of numpy's (here they were
    bit-identical), the file saved once, and a fresh process loads it without compiling."""
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path))
    compiled = _flown(True)
    plain = _flown(False)
    assert compiled._kernel is not None and compiled._kernel[1] is not None
    assert "compiling the batched aero" in capsys.readouterr().err
    (saved,) = (tmp_path / "compiled").iterdir()
    assert saved.name.startswith("aero_step-")
    np.testing.assert_allclose(compiled.state(), plain.state(), rtol=0, atol=1e-9)
    assert not np.allclose(compiled.state(), _flown(False, steps=190).state(), atol=1e-6)

    code = (
        "import numpy as np, test_compiled_aero as t; h = t._flown(True); "
        "print('compiled', h._kernel[1] is not None); np.save('state.npy', h.state())"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(__file__), *sys.path])}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path, env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.splitlines()[-1] == "compiled True"
    assert "heli-mj:" not in r.stderr, r.stderr  # loaded: no compile, no refusal
    np.testing.assert_array_equal(np.load(tmp_path / "state.npy"), compiled.state())


def test_a_failed_compile_steps_numpy_and_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path))

    def fail(fn, args, **inductor):
        raise RuntimeError("g++ not found\nthe rest of a compiler's log")

    monkeypatch.setattr(aot, "compile_function", fail)
    heli = _flown(True, steps=20)
    err = capsys.readouterr().err.splitlines()
    assert (
        err[-1] == "heli-mj: torch.compile of the batched aero failed (g++ not found); stepping it with numpy"
    )
    assert heli._kernel[1] is None and not (tmp_path / "compiled").exists()
    np.testing.assert_array_equal(heli.state(), _flown(False, steps=20).state())


def test_a_wrong_compile_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path))

    def wrong(fn, args, **inductor):  # one output off by 10 x the tolerance
        def off(*a):
            qfrc, flap = fn(*a)
            return qfrc * (1 + 10 * AERO_RTOL), flap

        return off

    monkeypatch.setattr(aot, "compile_function", wrong)
    heli = _flown(True, steps=5)
    assert capsys.readouterr().err.splitlines()[-1] == (
        "heli-mj: the compiled batched aero differs from the plain one; stepping it with numpy"
    )
    assert heli._kernel[1] is None


def test_per_helicopter_airframes_step_numpy_without_compiling(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path))
    calls = []
    monkeypatch.setattr(aot, "compile_function", lambda *a, **k: calls.append(a))
    heli = BatchedHelicopter(N, aero_kernel=compiled_aero)
    rng = np.random.RandomState(0)
    heli.set_airframes(None, [draw_airframe(rng, DEFAULT_SPREAD, aero.HeliParams()) for _ in range(N)])
    _start(heli)
    heli.step(3)
    assert calls == [] and heli._kernel == (heli.params, None)


def test_aero_step_is_joint_force_on_mujoco_s_rows():
    """aero_step (what is compiled) against the numpy path BatchedHelicopter steps: the same wrench and
    flapping, to the bit."""
    heli = BatchedHelicopter(N)
    _start(heli)
    heli.step(7)
    qfrc, flap = aero_step(
        heli._xmat, heli._qvel, heli._flap, heli._wind, heli._ctrl, heli.params, heli.timestep
    )
    flap_before = heli._flap.copy()
    heli._apply_aero()
    np.testing.assert_array_equal(qfrc, heli._qfrc)
    np.testing.assert_array_equal(flap, heli._flap)
    assert not np.array_equal(flap, flap_before)


def test_the_file_name_follows_the_source_the_parameters_and_the_shapes(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path))
    names = []

    def remember(path, *a, **k):
        names.append(path.name)

    monkeypatch.setattr(aot, "load_or_compile", remember)
    for n, params in ((N, aero.HeliParams()), (N + 1, aero.HeliParams()), (N, aero.HeliParams(mass_kg=9.0))):
        h = BatchedHelicopter(n, params)
        compiled_aero(h)
    sources = ca.aero_sources()
    assert {p.name for p in sources} >= {"wrench.py", "flapping.py", "physics.py", "batched.py"}
    monkeypatch.setattr(ca, "aero_sources", lambda: sources[:-1])  # an edit of a traced file
    compiled_aero(h)
    assert len(set(names)) == 4
