"""An airframe's mass on the MuJoCo hosts: a helicopter of another mass accelerates as F/m - g under its wrench,
on the single host and the batched one (MuJoCo's body_subtreemass follows body_mass)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import aero
import heli_mj
from heli_mj.batched import BatchedHelicopter

GRAVITY_MPS2 = 9.81  # models/heli.xml
HEAVY = dataclasses.replace(aero.HeliParams(), mass_kg=1.2 * aero.HeliParams().mass_kg)


def _vertical_acceleration_error(
    qfrc_z_n: float, qvel_z_before: float, qvel_z_after: float, dt_s: float
) -> float:
    """|MuJoCo's vertical acceleration - (F_z / m - g)| of the heavy airframe [m/s^2]."""
    return abs((qvel_z_after - qvel_z_before) / dt_s - (qfrc_z_n / HEAVY.mass_kg - GRAVITY_MPS2))


def test_the_batched_host_accelerates_a_heavier_airframe_as_its_mass_says():
    x_trim, u_trim = aero.hover_trim()
    heli = BatchedHelicopter(2)
    heli.set_airframes(None, [None, HEAVY])
    heli.set_state(None, x_trim)
    heli.set_controls(u_trim)
    before = heli._qvel[1, 2]
    heli.step(1)
    assert _vertical_acceleration_error(heli._qfrc[1, 2], before, heli._qvel[1, 2], heli.timestep) < 1e-9


@pytest.mark.parametrize("task", ["hover"])
def test_the_single_host_accelerates_a_heavier_airframe_as_its_mass_says(task):
    physics = heli_mj.load(task).physics
    physics.set_airframe(HEAVY)
    physics.set_state(aero.hover_trim()[0])
    body = physics.model.body("heli").id
    dof = physics.model.jnt_dofadr[physics.model.body_jntadr[body]]
    before = float(physics.data.qvel[dof + 2])
    physics.step(1)
    dt_s = physics.model.opt.timestep
    error = _vertical_acceleration_error(
        physics.data.qfrc_applied[dof + 2], before, physics.data.qvel[dof + 2], dt_s
    )
    assert error < 1e-9
    assert np.isclose(physics.model.body_subtreemass[body], HEAVY.mass_kg)
