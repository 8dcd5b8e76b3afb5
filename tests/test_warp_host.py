"""heli_mj.warp_host, the MuJoCo Warp host, on Warp's CPU device: it flies the C host's flights on every task,
its per-world airframes are the C host's per-body ones, the torch device aero is numpy's `aero_step`, and a
device that is not present is a one-line error.

Warp's first compile of its kernels takes about a minute on a busy 2-core machine; it keeps them under
~/.cache/warp, and the fixture `warp_kernels` loads them once per test process.
"""

from __future__ import annotations

import numpy as np
import pytest

import aero
from aero.state import FLAPPING, RIGID_BODY

pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is not installed (the `accel` extra)")

from agents.controllers import open_controller
from agents.metrics import episode_metrics
from heli_mj.batched import aero_step
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.flight import fly_batched
from heli_mj.rules import CONTROL_TIMESTEP_S
from heli_mj.starts import START_POINTS_NED

pytestmark = pytest.mark.slow

TASKS = ("hover", "hover_wind", "recover", "track")
CONTROL_STEPS = 266  # hover's 8 s: 2,660 physics steps of 3 ms
DURATION_S = CONTROL_STEPS * CONTROL_TIMESTEP_S
PHYSICS_STEPS = 10 * CONTROL_STEPS
# MuJoCo Warp integrates in float32: each physics step rounds the position (about 4.5 m from the MuJoCo world's
# origin) to float32's eps 1.2e-7 of it, so after PHYSICS_STEPS steps the two hosts may sit apart by up to
# PHYSICS_STEPS * eps * 4.5 m = 1.4e-3 (SI units, every state) under a stabilising controller, which the LQR
# is. Measured (December 2026, this machine): at most 7.7e-5 (hover's vertical speed, m/s).
STATE_ATOL = PHYSICS_STEPS * float(np.finfo(np.float32).eps) * 4.5


@pytest.fixture(scope="session")
def warp_kernels() -> None:
    """MuJoCo Warp's kernels loaded once per test process (compiled once per machine: Warp keeps them under
    ~/.cache/warp, which every process shares). Session-scoped rather than module-scoped so that pytest-xdist
    may spread this module's tests over its workers (tests/conftest.py groups module-scoped ones)."""
    from heli_mj.warp_host import WarpHelicopter

    WarpHelicopter(1).step()


def _flown(task: str, host: str, **options) -> list:
    """The LQR's flights from the 27 starts of `task` on `host`, CONTROL_STEPS long unless they crash."""
    env = BatchedEnvironment(task, seeds=[0] * 27, start=START_POINTS_NED, time_limit=DURATION_S, host=host,
                             **options)  # fmt: skip
    return fly_batched(env, open_controller("lqr").build(env).act)


@pytest.mark.parametrize("task", TASKS)
def test_the_warp_host_flies_the_c_host_s_flights(warp_kernels, task):
    """Every state after 266 control steps (or at the same crash) within STATE_ATOL of the C host's, and the
    same success outcome from each of the 27 starts."""
    c_host, warp = _flown(task, "mujoco"), _flown(task, "warp")
    assert [len(f.time_s) for f in warp] == [len(f.time_s) for f in c_host]
    assert sum(len(f.time_s) == CONTROL_STEPS + 1 for f in c_host) >= 26  # the comparison is of whole flights
    np.testing.assert_allclose(
        np.array([f.state[-1] for f in warp]),
        np.array([f.state[-1] for f in c_host]),
        rtol=0,
        atol=STATE_ATOL,
    )
    outcomes = [episode_metrics(f)["success"] for f in c_host]
    assert [episode_metrics(f)["success"] for f in warp] == outcomes


def test_per_world_airframes_fly_as_the_c_host_s_per_body_airframes(warp_kernels):
    """The task's airframe spread (each episode its own mass, inertia and aero): the worlds' own model
    fields give the C host's flights at every step, which the spread moves well away from the nominal ones."""
    c_host, warp = (
        _flown("hover", "mujoco", airframe_spread=0.2),
        _flown("hover", "warp", airframe_spread=0.2),
    )
    states_c, states_warp = np.array([f.state for f in c_host]), np.array([f.state for f in warp])
    np.testing.assert_allclose(states_warp, states_c, rtol=0, atol=STATE_ATOL)  # every step of every flight
    nominal = np.array([f.state for f in _flown("hover", "mujoco")])
    assert np.abs(states_c - nominal).max() > 100 * STATE_ATOL  # the spread changes the flights


def test_the_device_aero_is_numpy_s_aero_step_in_float32(warp_kernels):
    """agents.sac.device_aero (torch on the host's device) on 64 random states, controls and winds: every
    output within float32's resolution of the largest of numpy's float64 `aero_step`."""
    pytest.importorskip("torch")
    from scipy.spatial.transform import Rotation

    from agents.sac.device_aero import device_aero
    from heli_mj.warp_host import WarpHelicopter

    n, rng = 64, np.random.default_rng(7)
    heli = WarpHelicopter(n)
    x_trim, u_trim = aero.hover_trim()
    states = np.tile(x_trim, (n, 1))
    states[:, RIGID_BODY] += 0.5 * rng.standard_normal((n, 12))
    states[:, FLAPPING] += 0.03 * rng.standard_normal((n, 4))
    heli.set_state(None, states)
    heli.set_controls(u_trim + 0.1 * rng.standard_normal((n, 4)))
    heli.set_wind_ned(2.0 * rng.standard_normal((n, 3)))
    xmat = heli.aero_inputs()[0]  # the view of MuJoCo Warp's xmat: the rotation of each world's qpos
    assert np.allclose(
        xmat.reshape(n, 3, 3), Rotation.from_quat(heli._qpos[:, [4, 5, 6, 3]]).as_matrix(), atol=1e-6
    )
    want = aero_step(*heli.aero_inputs(), heli.params, heli.timestep)
    got = device_aero(heli)(*heli.aero_inputs())
    for g, w in zip(got, want, strict=True):
        assert g.dtype == np.float32 and g.shape == w.shape
        scale = np.abs(w).max()
        np.testing.assert_allclose(g, w, rtol=0, atol=16 * float(np.finfo(np.float32).eps) * scale)
        assert not np.allclose(g, w, rtol=0, atol=1e-12 * scale)  # float32 indeed, not numpy's float64


def test_a_device_that_is_not_present_is_a_one_line_error():
    from heli_mj.warp_host import WarpHelicopter

    with pytest.raises(ValueError, match=r"^device 'cuda:0' is not present here \(Warp sees: cpu\)$"):
        WarpHelicopter(2, device="cuda:0")
    with pytest.raises(ValueError, match="host must be one of mujoco, warp"):
        BatchedEnvironment("hover", n=1, host="gpu")


def test_the_benchmark_times_the_warp_host_beside_the_numpy_host(warp_kernels, tmp_path, capsys):
    """`python -m benchmarks sim --host warp`: both hosts' rates and aero shares at each N; a missing device and
    --device without --host warp are one line and exit 2."""
    import json

    from helpers import tool

    out = tmp_path / "warp.json"
    rc, err, _ = tool(capsys, "benchmarks.__main__", "sim", "--host", "warp", "--sizes", "1,2", "--repeats", "1",
                      "--min-time", "0.001", "--no-progress", "--json", str(out))  # fmt: skip
    assert rc == 0, err
    doc = json.loads(out.read_text())
    assert doc["device"] == "cpu"
    for key in ("warp_control_steps_per_s", "numpy_host_control_steps_per_s", "warp_aero_share"):
        assert set(doc[key]) == {"1", "2"} and all(v > 0 for v in doc[key].values()), key
    assert all(0 < v < 1 for v in doc["warp_aero_share"].values())
    rc, err, _ = tool(
        capsys, "benchmarks.__main__", "sim", "--host", "warp", "--device", "cuda:0", "--sizes", "1"
    )
    assert (rc, err) == (
        2,
        ["python -m benchmarks sim: error: --device: device 'cuda:0' is not present here (Warp sees: cpu)"],
    )
    rc, err, _ = tool(capsys, "benchmarks.__main__", "sim", "--device", "cuda")
    assert rc == 2 and len(err) == 1 and "--host warp" in err[0]


def test_the_torchrl_env_flies_on_the_warp_host(warp_kernels):
    """`BatchedHelicopterEnv(..., host="warp")`: the TorchRL env over the Warp host steps as over the C host (the
    observations after 5 steps of the same actions within STATE_ATOL)."""
    torch = pytest.importorskip("torch")
    from agents.sac.torchrl_env import BatchedHelicopterEnv

    rollouts = {}
    for host in ("mujoco", "warp"):
        env = BatchedHelicopterEnv("hover", seeds=0, n=3, host=host)
        torch.manual_seed(0)
        rollouts[host] = env.rollout(5, break_when_any_done=False)
    assert type(env.batched.physics).__name__ == "WarpHelicopter"
    for key in ("position_error", "velocity_body", "euler", "angular_velocity", "flapping"):
        got, want = rollouts["warp"]["next", key], rollouts["mujoco"]["next", key]
        assert got.shape[:2] == (3, 5)
        torch.testing.assert_close(got, want, rtol=0, atol=STATE_ATOL)
