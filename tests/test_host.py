"""The MuJoCo host flies the reference model: trajectories, frames, the MJCF and its warnings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import aero
from aero.state import EULER, POSITION_NED, STATE_INDEX
from heli_mj import Physics
from heli_mj.physics import SCENE_XML, named_id, setpoint_world

PERTURBED_CASES = {
    "forward_speed": ([("u", 0.5), ("x", 0.3)], [0.0, 0.0, 0.0, 0.0]),
    "rates_and_tilt": ([("p", 0.2), ("q", -0.15), ("phi", 0.05), ("theta", 0.05)], [0.0, 0.0, 0.0, 0.0]),
    "flapping_and_climb": ([("w", -0.4), ("a", 0.01), ("b", -0.01), ("c", 0.02)], [0.01, 0.0, 0.0, 0.0]),
    "cyclic_and_pedal": ([("v", 0.3), ("psi", 0.5)], [0.0, 0.005, -0.005, 0.01]),
    "wind": ([("u", 0.2)], [0.0, 0.0, 0.0, 0.0]),
}


@pytest.mark.parametrize("case", sorted(PERTURBED_CASES))
def test_host_matches_rk45_reference(trim, case):
    x, u = trim
    changes, du = PERTURBED_CASES[case]
    x0 = x.copy()
    for name, v in changes:
        x0[STATE_INDEX[name]] += v
    wind = np.array([1.0, -0.5, 0.2]) if case == "wind" else None
    times = np.linspace(0.3, 2.001, 6)  # 2.001 s = 667 physics steps of 3 ms
    _, xr = aero.simulate_reference(x0, u + du, 2.001, times_s=times, wind_ned=wind)
    physics = Physics.from_scene()
    physics.set_state(x0)
    physics.set_controls(u + du)
    if wind is not None:
        physics.set_wind_ned(wind)
    moved = 0.0
    for t, ref in zip(times, xr, strict=True):
        physics.step(round(t / 0.003) - round(physics.data.time / 0.003))
        xh = physics.state()
        assert np.max(np.abs(xh[POSITION_NED] - ref[POSITION_NED])) < 0.01, (case, t)  # 1 cm
        assert np.max(np.abs(xh[EULER] - ref[EULER])) < 0.01, (case, t)  # 0.01 rad
        moved = max(moved, np.max(np.abs(ref[POSITION_NED] - x0[POSITION_NED])))
    assert moved > 0.05  # the case really manoeuvres


def test_state_round_trip_and_frames(trim):
    rng = np.random.default_rng(3)
    physics = Physics.from_scene()
    x = trim[0] + 0.3 * rng.standard_normal(16)
    physics.set_state(x)
    np.testing.assert_allclose(physics.state(), x, atol=1e-12)
    # NED z down is MuJoCo z up: a helicopter 1 m below the set-point (z = +1) sits 1 m lower in MuJoCo.
    x = trim[0].copy()
    x[STATE_INDEX["z"]] = 1.0
    physics.set_state(x)
    body = physics.model.name2id("heli", "body")
    site = physics.model.name2id("setpoint", "site")
    assert physics.data.xpos[body][2] == pytest.approx(physics.model.site_pos[site][2] - 1.0)
    # Hovering in wind: the host's air-relative velocity equals the model's.
    physics.set_wind_ned([2.0, -1.0, 0.5])
    np.testing.assert_allclose(physics.wind_ned(), [2.0, -1.0, 0.5])
    out = physics.aero_outputs()
    ref = aero.aero_outputs(physics.state(), physics.controls(), physics.wind_ned())
    assert out.thrust_n == pytest.approx(ref.thrust_n)


def test_hover_keyframe_is_the_trim(trim):
    physics = Physics.from_scene()
    physics.reset(keyframe_id=physics.model.name2id("hover", "key"))
    np.testing.assert_allclose(physics.state(), trim[0], atol=1e-5)
    np.testing.assert_allclose(physics.controls(), trim[1], atol=1e-6)
    physics.step(1000)  # 3 s of trim: drifts less than 1 cm
    assert np.max(np.abs(physics.position_ned())) < 0.01


def test_trim_hover_holds_in_host(trim, fly_host):
    _, xh = fly_host(*trim, 2.0)
    assert np.max(np.abs(xh - trim[0])) < 1e-3


def test_xml_mass_and_inertia_equal_aero_params():
    physics = Physics.from_scene()
    p = aero.HeliParams()
    body = physics.model.name2id("heli", "body")
    assert physics.model.body_mass[body] == pytest.approx(p.mass_kg)
    np.testing.assert_allclose(physics.model.body_inertia[body], p.inertia_diag_kgm2)
    np.testing.assert_allclose(physics.model.body_ipos[body], 0.0)  # aero moments are about the CG
    np.testing.assert_allclose(physics.model.opt.gravity, [0, 0, -p.gravity_mps2])
    assert physics.model.opt.density == 0 and physics.model.opt.viscosity == 0
    tail = physics.model.name2id("tail_rotor_hub", "site")
    hub = physics.model.name2id("main_rotor_hub", "site")
    np.testing.assert_allclose(physics.model.site_pos[tail], [p.tail_hub_x_m, 0, 0])
    np.testing.assert_allclose(physics.model.site_pos[hub], [0, 0, -p.hub_z_m])


def test_every_element_is_named():
    model = Physics.from_scene().model.ptr
    kinds = {
        "body": (model.nbody, mujoco.mjtObj.mjOBJ_BODY),
        "geom": (model.ngeom, mujoco.mjtObj.mjOBJ_GEOM),
        "site": (model.nsite, mujoco.mjtObj.mjOBJ_SITE),
        "camera": (model.ncam, mujoco.mjtObj.mjOBJ_CAMERA),
        "actuator": (model.nu, mujoco.mjtObj.mjOBJ_ACTUATOR),
    }
    for kind, (n, obj) in kinds.items():
        for i in range(1 if kind == "body" else 0, n):  # body 0 is the world
            assert mujoco.mj_id2name(model, obj, i), f"{kind} {i} has no name"
    assert {"chase", "fixed"} <= {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)
    }


def test_random_controls_raise_no_warning_and_stay_finite(trim):
    rng = np.random.default_rng(7)
    physics = Physics.from_scene()
    physics.set_state(trim[0])
    spans = np.array([0.05, 0.05, 0.05, 0.1])
    for _ in range(200):  # 200 control steps of 10 physics steps: 6 s
        physics.set_controls(trim[1] + spans * rng.uniform(-1, 1, 4))
        physics.step(10)  # raises dm_control's PhysicsError on any MuJoCo warning
        assert np.all(np.isfinite(physics.state()))
    assert not np.any(physics.data.warning.number)
    assert physics.data.time == pytest.approx(6.0)


def test_non_euler_integrator_is_refused():
    with pytest.raises(ValueError, match="Euler"):
        Physics.from_xml_string(
            '<mujoco><option integrator="RK4"/><size nuserdata="7"/><worldbody><site name="setpoint"/>'
            '<body name="heli"><freejoint/><geom size="0.1"/></body></worldbody></mujoco>'
        )


def test_set_state_rejects_bad_state():
    physics = Physics.from_scene()
    with pytest.raises(ValueError, match="16"):
        physics.set_state(np.zeros(12))
    with pytest.raises(ValueError, match="16 finite"):
        physics.set_state(np.full(16, np.nan))


def test_named_lookups_fail_loudly():
    """A missing name is a KeyError naming it, not mj_name2id's -1 (which indexes the last element)."""
    model = Physics.from_scene().model.ptr
    np.testing.assert_array_equal(setpoint_world(model), [0.0, 0.0, 5.0])
    with pytest.raises(KeyError, match="no site named 'nope'"):
        named_id(model, mujoco.mjtObj.mjOBJ_SITE, "nope")
    heli_alone = mujoco.MjModel.from_xml_path(str(SCENE_XML.with_name("heli.xml")))
    with pytest.raises(KeyError, match="setpoint"):  # the world's, in scene.xml (Menagerie's split)
        setpoint_world(heli_alone)


def test_joint_force_is_the_wrench_at_the_cg(trim):
    """The aero wrench written as the free joint's generalized force (qfrc_applied: world force, body
    moment) accelerates the body exactly as the same wrench applied at the CG in the world frame
    (xfrc_applied, through MuJoCo's own Jacobian) does; a moment left in the world frame would not."""
    rng = np.random.default_rng(5)
    physics = Physics.from_scene()
    x = trim[0] + 0.4 * rng.standard_normal(16)  # tilted and turning, so the frames differ
    physics.set_state(x)
    physics.set_controls(trim[1] + 0.05 * rng.standard_normal(4))
    physics.set_wind_ned(np.array([2.0, -1.0, 0.5]))
    m, d = physics.model.ptr, physics.data.ptr
    physics._apply_aero()
    joint = d.qfrc_applied.copy()
    assert np.all(np.abs(joint) > 1e-6)
    mujoco.mj_forward(m, d)
    qacc_joint = d.qacc.copy()
    body = named_id(m, mujoco.mjtObj.mjOBJ_BODY, "heli")
    rot = d.xmat[body].reshape(3, 3)
    d.qfrc_applied[:] = 0.0
    d.xfrc_applied[body] = np.concatenate([joint[:3], rot @ joint[3:]])
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(qacc_joint, d.qacc, rtol=1e-12, atol=1e-12)
    d.xfrc_applied[body] = joint  # the moment taken as a world-frame one: another motion
    mujoco.mj_forward(m, d)
    assert np.max(np.abs(qacc_joint - d.qacc)) > 1e-3


def test_a_cg_off_the_body_origin_is_refused():
    from heli_mj.physics import check_cg_at_origin

    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.body("heli").ipos = [0.05, 0.0, 0.0]
    model = spec.compile()
    with pytest.raises(ValueError, match="inertial pos"):
        check_cg_at_origin(model, named_id(model, mujoco.mjtObj.mjOBJ_BODY, "heli"))
    nominal = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    check_cg_at_origin(nominal, named_id(nominal, mujoco.mjtObj.mjOBJ_BODY, "heli"))  # the shipped model


def test_the_disabled_damper_pass_has_nothing_to_do():
    """models/heli.xml switches MuJoCo's damper pass off for speed: right only while no degree of freedom
    has damping (the free joint's is 0), for the single model and the batched one alike."""
    from heli_mj.batched import build_model

    for model in (mujoco.MjModel.from_xml_path(str(SCENE_XML)), build_model(3)):
        assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_DAMPER
        assert not np.any(model.dof_damping)


def _accelerations(model, data, qfrc: np.ndarray) -> np.ndarray:
    """MuJoCo's qacc for this generalized force on every dof (gravity off), at the current state."""
    data.qvel[:] = 0.0
    data.qfrc_applied[:] = qfrc
    gravity = model.opt.gravity.copy()
    model.opt.gravity[:] = 0.0
    mujoco.mj_forward(model, data)
    model.opt.gravity[:] = gravity
    return data.qacc.copy()


def test_an_airframe_s_mass_and_inertia_are_what_mujoco_flies():
    """A mass and inertia written at run time move MuJoCo's accelerations (it reads the constants it derives
    at compile time, dof_M0 among them: before the fix a 2x inertia changed nothing), single and batched."""
    from heli_mj.batched import BatchedHelicopter

    heavy = aero.HeliParams(mass_kg=14.0, ixx_kgm2=0.45, iyy_kgm2=1.7, izz_kgm2=2.0)
    physics = Physics.from_scene()
    physics.set_airframe(heavy)
    qacc = _accelerations(physics.model.ptr, physics.data.ptr, np.array([0, 0, 7.0, 0.9, 1.7, 2.0]))
    np.testing.assert_allclose(qacc, [0, 0, 0.5, 2.0, 1.0, 1.0], rtol=1e-9, atol=1e-12)
    host = BatchedHelicopter(2)
    host.set_airframes([1], [heavy])
    force = np.tile([0, 0, 7.0, 0.9, 1.7, 2.0], 2)
    qacc = _accelerations(host.model, host.data, force).reshape(2, 6)
    np.testing.assert_allclose(qacc[1], [0, 0, 0.5, 2.0, 1.0, 1.0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(qacc[0], [0, 0, 7 / 11.5, 3.0, 1.7 / 1.6, 2.0 / 1.9], rtol=1e-9, atol=1e-12)


def test_the_free_body_constants_are_mj_setconst_s():
    """set_free_body_inertia derives what MuJoCo's own mj_setConst does, for every field mj_setConst changes."""
    from heli_mj.batched import BatchedHelicopter

    host = BatchedHelicopter(3)
    host.set_airframes([0, 2], [aero.HeliParams(mass_kg=9.0), aero.HeliParams(ixx_kgm2=0.4, izz_kgm2=1.95)])
    fields = ("dof_M0", "body_subtreemass", "body_invweight0", "dof_invweight0", "body_mass", "body_inertia")
    ours = {f: getattr(host.model, f).copy() for f in fields}
    mujoco.mj_setConst(host.model, host.data)
    for f in fields:
        np.testing.assert_allclose(ours[f], getattr(host.model, f), rtol=1e-12, err_msg=f)
