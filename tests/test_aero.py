"""Analytic tests of the aero package: trim, eigenvalues, momentum theory, batching, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import aero
from aero.state import EULER, RIGID_BODY, STATE_INDEX

NON_POSITION = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14, 15]
MODEL_MD_EIGENVALUES = np.array(
    [-20.07, -13.87, -8.21 + 28.54j, -8.21 - 28.54j, -4.80 + 9.44j, -4.80 - 9.44j, -1.23, -0.54,
     -0.106 + 0.437j, -0.106 - 0.437j, -0.012 + 0.469j, -0.012 - 0.469j, 0.0]
)  # fmt: skip


def test_hover_trim_matches_model_md(trim):
    x, u = trim
    expected_u = [0.119266, 0.0, 0.0, -0.142737]
    np.testing.assert_allclose(u, expected_u, atol=1e-5)
    np.testing.assert_allclose(x[STATE_INDEX["phi"]], -0.048584, atol=1e-5)
    others = np.delete(x, 6)
    np.testing.assert_allclose(others, 0.0, atol=1e-5)
    assert np.max(np.abs(aero.state_derivative(x, u))) < 1e-9


def test_hover_rotor_quantities_match_model_md(trim):
    out = aero.aero_outputs(*trim)
    assert out.thrust_n == pytest.approx(117.755, abs=1e-3)
    assert out.torque_nm == pytest.approx(6.684, abs=1e-3)
    assert out.tail_thrust_n == pytest.approx(5.479, abs=1e-3)
    assert out.induced_velocity_mps == pytest.approx(4.239, abs=1e-3)
    assert out.tail_induced_velocity_mps == pytest.approx(-4.721, abs=1e-3)
    p = aero.HeliParams()
    assert p.hover_torque_nm == pytest.approx(6.5021, abs=1e-4)
    assert p.hover_collective_rad == pytest.approx(0.116643, abs=1e-6)
    assert p.tail_hover_induced_velocity_mps == pytest.approx(-5.8357, abs=1e-4)
    assert p.hover_induced_velocity_mps == pytest.approx(4.2393, abs=1e-4)


def _match_eigenvalues(found: np.ndarray, expected: np.ndarray) -> float:
    """Largest distance after greedy nearest matching."""
    found = list(found)
    worst = 0.0
    for e in expected:
        i = int(np.argmin([abs(f - e) for f in found]))
        worst = max(worst, abs(found.pop(i) - e))
    return worst


def test_linearised_eigenvalues_match_model_md(trim):
    a, b = aero.linearize(*trim)
    assert a.shape == (16, 16) and b.shape == (16, 4)
    eig = np.linalg.eigvals(a[np.ix_(NON_POSITION, NON_POSITION)])
    # 1e-3, widened to half a unit of the last digit docs/MODEL.md prints (-0.54, -1.23: 2 decimals).
    decimals = np.array([2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3])
    tol = np.maximum(1e-3, 0.5 * 10.0**-decimals) + 1e-9
    for e, t in zip(MODEL_MD_EIGENVALUES, tol, strict=True):
        assert min(abs(eig - e)) <= t, (e, np.sort_complex(eig))
    assert _match_eigenvalues(eig, MODEL_MD_EIGENVALUES) <= 5e-3 + 1e-9


def test_linearize_batches_and_is_the_jacobian(trim):
    x, u = trim
    a, _b = aero.linearize(np.stack([x, x]), u)
    a1, _b1 = aero.linearize(x, u)
    assert a.shape == (2, 16, 16)
    np.testing.assert_allclose(a[1], a1)
    # A small perturbation is predicted by A to first order.
    dx = 1e-4 * np.random.default_rng(0).standard_normal(16)
    pred = a1 @ dx
    got = aero.state_derivative(x + dx, u) - aero.state_derivative(x, u)
    np.testing.assert_allclose(got, pred, atol=1e-6)


def test_fit_inflow_makes_hover_heave_unstable():
    """docs/MODEL.md: the regression fit (3.61) gives a heave eigenvalue near +0.10 1/s."""
    params = aero.HeliParams(inflow="fit")
    a, _ = aero.linearize(*aero.hover_trim(params), params=params)
    eig = np.linalg.eigvals(a[np.ix_(NON_POSITION, NON_POSITION)])
    assert max(eig.real) == pytest.approx(0.10, abs=0.02)


def test_exact_inflow_continuous_at_breakpoints():
    # The jump across each breakpoint shrinks to 0 with the gap (at -2 like sqrt(gap): the brake branch).
    for va in (0.0, -2.0):
        jumps = [
            abs(aero.inflow_ratio_exact(va - e) - aero.inflow_ratio_exact(va + e))
            for e in (1e-4, 1e-8, 1e-12)
        ]
        assert jumps[0] > jumps[1] > jumps[2] or jumps[2] < 1e-11
        assert jumps[2] < 1e-5
    np.testing.assert_allclose(aero.inflow_ratio_exact(np.array([0.0, -2.0])), [1.0, 1.0])


def test_exact_inflow_is_momentum_theory_in_climb_and_windmill():
    climb = np.linspace(0.0, 5.0, 51)
    v = aero.inflow_ratio_exact(climb)
    np.testing.assert_allclose(v * (v + climb), 1.0, atol=1e-12)  # T = 2 rho A (V_c + v_i) v_i
    brake = np.linspace(-6.0, -2.0, 41)
    v = aero.inflow_ratio_exact(brake)
    np.testing.assert_allclose(v * (v + brake), -1.0, atol=1e-9)
    # The dimensional induced velocity in hover: V_i = V_h.
    p = aero.HeliParams()
    assert aero.induced_velocity(p.hover_induced_velocity_mps, 0.0, 0.0) == pytest.approx(
        np.sqrt(p.mass_kg * p.gravity_mps2 / (2 * p.air_density_kgpm3 * np.pi * p.rotor_radius_m**2))
    )


def test_scalar_and_batched_wrench_agree(trim):
    rng = np.random.default_rng(1)
    xs = trim[0] + 0.2 * rng.standard_normal((5, 16))
    us = trim[1] + 0.05 * rng.standard_normal((5, 4))
    batched = aero.state_derivative(xs, us, wind_ned=rng.standard_normal((5, 3)))
    assert batched.shape == (5, 16)
    winds = rng.standard_normal((5, 3))
    batched = aero.state_derivative(xs, us, winds)
    for i in range(5):
        np.testing.assert_allclose(aero.state_derivative(xs[i], us[i], winds[i]), batched[i], rtol=1e-12)
    out_arr = aero.aero_outputs(xs, us)
    out_py = [aero.aero_outputs(xs[i].tolist(), us[i].tolist()) for i in range(5)]
    for field in aero.AeroOutput._fields:
        np.testing.assert_allclose(getattr(out_arr, field), [float(getattr(o, field)) for o in out_py])
    # Leading axes broadcast: one input for a (2, 5) batch of states.
    assert aero.state_derivative(np.stack([xs, xs]), us[0]).shape == (2, 5, 16)


def test_wind_is_relative_air_velocity(trim):
    """Flying at V through still air is the same aero as hovering in a wind of -V (apart from kinematics)."""
    x, u = trim
    moving = x.copy()
    moving[0] = 2.0
    a = aero.aero_outputs(moving, u)
    rot = aero.rotation_body_to_ned(x[EULER])
    b = aero.aero_outputs(x, u, wind_ned=rot @ np.array([-2.0, 0.0, 0.0]))
    for field in aero.AeroOutput._fields:
        assert getattr(a, field) == pytest.approx(getattr(b, field), abs=1e-12)


def test_empennage_opposes_the_flow(trim):
    x, u = trim
    params = dataclasses.replace(aero.HeliParams(), fin_area_m2=0.05, stab_area_m2=0.05)
    base = aero.aero_outputs(x, u, params=aero.HeliParams())
    on = aero.aero_outputs(x, u, params=params)
    assert on.fz_n > base.fz_n  # the stabilizer in the downwash is pushed down (+z)
    side = x.copy()
    side[1] = 3.0  # sideslip to the right
    base = aero.aero_outputs(side, u)
    on = aero.aero_outputs(side, u, params=params)
    assert on.fy_n < base.fy_n  # the fin resists the sideslip
    assert on.mz_nm > base.mz_nm  # and weathercocks: fin behind the CG turns the nose right, into the flow


def test_fuselage_drag_opposes_motion(trim):
    x, u = trim
    for axis, field in ((0, "fx_n"), (1, "fy_n")):
        fast = x.copy()
        fast[axis] = 5.0
        assert getattr(aero.aero_outputs(fast, u), field) < getattr(aero.aero_outputs(x, u), field)


def test_thesis_inertia_is_rejected():
    with pytest.raises(ValueError, match="triangle"):
        aero.HeliParams(izz_kgm2=2.0)
    with pytest.raises(ValueError, match="inflow"):
        aero.HeliParams(inflow="guess")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(trim, bad):
    x, u = trim
    xb = x.copy()
    xb[3] = bad
    with pytest.raises(ValueError, match="non-finite"):
        aero.state_derivative(xb, u)
    ub = u.copy()
    ub[0] = bad
    with pytest.raises(ValueError, match="non-finite"):
        aero.state_derivative(x, ub)
    with pytest.raises(ValueError, match="non-finite"):
        aero.linearize(xb, u)
    with pytest.raises(ValueError, match="non-finite"):
        aero.state_derivative(x, u, wind_ned=[0.0, bad, 0.0])


def test_wrong_shape_names_the_expected_shape(trim):
    x, u = trim
    with pytest.raises(ValueError, match=r"\(\.\.\., 16\)"):
        aero.state_derivative(x[RIGID_BODY], u)
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        aero.state_derivative(x, u[:3])
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        aero.state_derivative(x, u, wind_ned=[1.0, 2.0])
    with pytest.raises(ValueError, match="broadcast"):
        aero.state_derivative(np.zeros((3, 16)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"\(16,\)"):
        aero.simulate_reference(np.zeros((2, 16)), u, 0.1)


OFFSETS = {"collective_offset_rad": 0.01, "lateral_offset_rad": -0.02, "longitudinal_offset_rad": 0.015}


def test_blade_pitch_offsets_are_applied_inside_aero(trim):
    """An airframe's rigging offsets are what the rotor flies: every aero output (the reference ODE's too)
    is that of the nominal helicopter commanded U + offsets. The host added them before aero saw U, so
    aero.aero_outputs reported a thrust the host did not apply."""
    x, u = trim
    rigged = dataclasses.replace(aero.HeliParams(), **OFFSETS)
    shifted = u + np.array([OFFSETS["collective_offset_rad"], OFFSETS["lateral_offset_rad"],
                            OFFSETS["longitudinal_offset_rad"], 0.0])  # fmt: skip
    assert aero.aero_outputs(x, u, params=rigged) == aero.aero_outputs(x, shifted)
    np.testing.assert_array_equal(
        aero.state_derivative(x, u, params=rigged), aero.state_derivative(x, shifted)
    )
    assert aero.aero_outputs(x, u, params=rigged).thrust_n != aero.aero_outputs(x, u).thrust_n
