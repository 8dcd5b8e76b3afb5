"""The X-Cell 60 (airframes/xcell60.toml) against its published numbers and rotor theory (docs/MODEL.md,
"A second airframe: the X-Cell 60")."""

from __future__ import annotations

import math

import numpy as np
import pytest

import aero
from aero.airframe_file import read_airframe

ROOT_CUTOUT_R = 0.6 / 2.25
"""The X-Cell's root cutout as a fraction of its radius (0.6 ft of 2.25 ft)."""
TIP_LOSS = 0.97
"""A blade element's usual tip-loss factor B."""


@pytest.fixture(scope="module")
def xcell():
    return read_airframe("xcell60")


def test_published_numbers_in_si(xcell):
    p = xcell.params
    assert p.mass_kg == pytest.approx(19.5 * 0.45359237, rel=1e-6)
    slug_ft2 = 14.59390294 * 0.3048**2
    for field, published in (("ixx_kgm2", 0.2184), ("iyy_kgm2", 0.3214), ("izz_kgm2", 0.4608)):
        assert getattr(p, field) == pytest.approx(published * slug_ft2, rel=1e-5), field
    assert p.rotor_radius_m == pytest.approx(2.25 * 0.3048, rel=1e-6)
    assert p.rotor_speed_radps == pytest.approx(1500 * 2 * math.pi / 60, rel=1e-8)
    assert p.tail_speed_radps == pytest.approx(4.6 * p.rotor_speed_radps)
    assert p.tail_hub_x_m == pytest.approx(-41.5 * 0.0254, rel=1e-6)
    assert p.hub_z_m == pytest.approx(-10.91 * 0.0254, rel=1e-6)
    assert all(xcell.sources[f"params.{f}"] for f in ("mass_kg", "hub_stiffness_nmprad", "fin_area_m2"))


def test_hover_collective_is_momentum_theorys_within_root_cutout_and_tip_loss(xcell):
    p = xcell.params
    _, u_trim = aero.hover_trim(p)
    c_t = (
        p.mass_kg
        * p.gravity_mps2
        / (p.air_density_kgpm3 * math.pi * p.rotor_radius_m**2 * p.tip_speed_mps**2)
    )
    theta_0 = 6 * c_t / (p.solidity * p.lift_slope_per_rad) + 1.5 * math.sqrt(c_t / 2)
    assert p.hover_collective_rad == pytest.approx(theta_0, rel=1e-12)  # the rotor alone
    most = 1 / (TIP_LOSS**3 - ROOT_CUTOUT_R**3)  # the blade elements a cutout and tip loss take away
    assert theta_0 <= u_trim[0] <= most * theta_0, (u_trim[0], theta_0)


def test_lock_number_and_flapping_time_constant_from_the_published_blade(xcell):
    p, blade_inertia = xcell.params, xcell.reference["blade_inertia_kgm2"]
    assert blade_inertia == pytest.approx(0.0847 * 14.59390294 * 0.3048**2, rel=1e-5)
    lock = p.air_density_kgpm3 * p.lift_slope_per_rad * p.blade_chord_m * p.rotor_radius_m**4 / blade_inertia
    assert lock == pytest.approx(0.85, abs=0.01)
    tau_f = 16 / (lock * p.rotor_speed_radps)
    assert tau_f == pytest.approx(0.12, abs=0.002)
    assert p.flap_time_constant_s == pytest.approx(tau_f, rel=1e-4)
    e = xcell.reference["hinge_offset_m"]
    k_beta = 0.75 * p.blade_count * e * p.rotor_speed_radps**2 * blade_inertia / p.rotor_radius_m
    assert p.hub_stiffness_nmprad == pytest.approx(k_beta, rel=1e-4)


def test_tail_rotor_trim_thrust_times_its_arm_is_the_main_rotor_torque(xcell):
    p = xcell.params
    x_trim, u_trim = aero.hover_trim(p)
    out = aero.aero_outputs(x_trim, u_trim, np.zeros(3), p)
    assert out.tail_thrust_n * abs(p.tail_hub_x_m) == pytest.approx(out.torque_nm, rel=1e-9)
    assert out.thrust_n == pytest.approx(p.mass_kg * p.gravity_mps2, rel=0.02)  # and the fuselage download


def test_lqr_flies_the_xcell_from_every_start():
    from agents.evaluate import evaluate

    for task in ("hover", "hover_wind"):
        doc, _ = evaluate("lqr", task, seed=0, task_kwargs={"airframe": "xcell60"}, progress=False)
        assert doc["summary"]["success"] == 27, task
        assert doc["airframe"]["name"] == "xcell60"
