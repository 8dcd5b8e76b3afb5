"""The MuJoCo model built from an airframe (heli_mj/model_build.py): the Evolution-EX's is models/scene.xml's,
an edited value changes MuJoCo's body, and whatever way an airframe is given, action zero holds a hover."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

import aero
import heli_mj
from aero.airframe_file import AIRFRAMES_DIR, read_airframe, shipped_airframes
from heli_mj.batched_env import BatchedEnvironment
from heli_mj.model_build import body_of, scene_model
from heli_mj.physics import SCENE_XML

HOLD_STEPS = 34
"""Just over 1 s of control steps (0.03 s each)."""
HOLD_M, HOLD_RAD = 1e-3, 1e-3
"""How far action zero may drift from the trim in that second: the trim's residual is 1e-9 m/s^2, MuJoCo's
explicit Euler adds its own; a body 2.5 kg off its aero (today's `params` bug) climbs 0.72 m."""


def test_the_evolution_ex_model_is_the_template_scene():
    template, built = mujoco.MjModel.from_xml_path(str(SCENE_XML)), scene_model()
    differ = {}
    for name in dir(template):
        value = getattr(template, name, None)
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            other = getattr(built, name)
            assert other.shape == value.shape, name
            if not np.array_equal(value, other):
                differ[name] = float(np.max(np.abs(value.astype(float) - other.astype(float))))
    # the fin's x is computed (-1.22 + 0.1); the keyframe holds the exact trim, the template its 6 digits
    assert set(differ) <= {"geom_pos", "key_qpos", "key_ctrl"}, differ
    assert differ.get("geom_pos", 0.0) < 1e-15 and differ["key_qpos"] < 1e-6 and differ["key_ctrl"] < 1e-6


def test_an_edited_value_changes_the_mujoco_body(tmp_path):
    text = (AIRFRAMES_DIR / "evolution_ex.toml").read_text()
    text = text.replace("mass_kg = { value = 11.5,", "mass_kg = { value = 12.25,")
    text = text.replace("izz_kgm2 = { value = 1.9,", "izz_kgm2 = { value = 1.7,")
    text = text.replace("rotor_radius_m = { value = 0.95,", "rotor_radius_m = { value = 1.05,")
    text = text.replace("hub_z_m = { value = -0.32,", "hub_z_m = { value = -0.4,")
    (tmp_path / "mine.toml").write_text(text)
    env = heli_mj.load("hover", task_kwargs={"airframe": str(tmp_path / "mine.toml")})
    model = env.physics.model.ptr
    mass, inertia = body_of(model)
    assert mass == 12.25 and inertia.tolist() == [0.3, 1.6, 1.7]
    assert model.geom("main_rotor_disc").size[0] == 1.05
    assert model.site("main_rotor_hub").pos.tolist() == [0.0, 0.0, 0.4]
    assert env.physics.params.rotor_radius_m == 1.05 and env.physics.params.mass_kg == 12.25
    batched = BatchedEnvironment("hover", seeds=0, n=2, airframe=str(tmp_path / "mine.toml"))
    assert batched.physics.model.body_mass[1:].tolist() == [12.25, 12.25]
    np.testing.assert_array_equal(batched.physics.model.body_inertia[1], [0.3, 1.6, 1.7])


def _ways():
    heavy = dataclasses.replace(aero.HeliParams(), mass_kg=14.0)
    ways = {name: {"airframe": name} for name in shipped_airframes()}
    ways["a file's path"] = {"airframe": str(AIRFRAMES_DIR / "evolution_ex.toml")}
    ways["an Airframe"] = {"airframe": read_airframe("evolution_ex")}
    ways["params=HeliParams(mass_kg=14)"] = {"params": heavy}
    ways["airframe=HeliParams(mass 14, Izz 1.8)"] = {"airframe": dataclasses.replace(heavy, izz_kgm2=1.8)}
    return ways


@pytest.mark.parametrize("options", _ways().values(), ids=list(_ways()))
def test_action_zero_holds_a_hover_on_every_airframe_both_hosts(options):
    env = heli_mj.load("hover", task_kwargs={"start": np.zeros(3), "random": 0, **options})
    env.reset()
    for _ in range(HOLD_STEPS):
        env.step(np.zeros(4))
    x_trim = env.task.definition.x_trim
    drift = env.physics.state() - x_trim
    assert np.abs(drift[9:12]).max() < HOLD_M and np.abs(drift[6:9]).max() < HOLD_RAD, drift
    mass, inertia = body_of(env.physics.model.ptr)
    params = env.physics.params
    assert env.physics.model.opt.gravity[2] == -params.gravity_mps2
    assert mass == params.mass_kg and inertia.tolist() == list(params.inertia_diag_kgm2)
    batched = BatchedEnvironment("hover", seeds=0, n=2, start=np.zeros(3), **options)
    batched.reset()
    for _ in range(HOLD_STEPS):
        batched.step(np.zeros((2, 4)))
    np.testing.assert_allclose(batched.physics.state(), np.tile(env.physics.state(), (2, 1)), atol=1e-9)
    assert batched.physics.model.body_mass[1] == mass


def test_the_old_spread_option_and_both_bases_are_one_line_errors():
    with pytest.raises(
        ValueError,
        match=r"airframe 0\.2: a number is the per-episode spread, now the option `airframe_spread`",
    ):
        heli_mj.load("hover", task_kwargs={"airframe": 0.2})
    with pytest.raises(ValueError, match="not both"):
        heli_mj.load("hover", task_kwargs={"airframe": "evolution_ex", "params": aero.HeliParams()})
    with pytest.raises(ValueError, match="airframe 'nope': no such file, and not a shipped airframe"):
        heli_mj.load("hover", task_kwargs={"airframe": "nope"})
