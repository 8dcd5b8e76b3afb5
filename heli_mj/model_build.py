"""The MuJoCo model of an airframe: models/heli.xml (and scene.xml) edited with `mujoco.MjSpec`.

An airframe file (aero/airframe_file.py) is the one home of its numbers; the MJCF is the template that
holds what no airframe changes (options, materials, cameras, lights, actuators, skids). `apply_airframe`
writes the airframe into a spec that holds the `heli` body: gravity, its mass and principal inertia, the hub sites,
the rotor discs and blades (radius, chord, blade root, height), the tail boom and fin (to the tail hub),
the fuselage (size and position) and the `hover` keyframe (the airframe's trim). Everything else of the
template is kept. For the Evolution-EX the compiled model is models/scene.xml's (tests/test_model_build.py).
"""

from __future__ import annotations

import functools
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
from dm_control.mujoco import wrapper

from aero.airframe_file import Airframe, read_default
from aero.state import EULER
from heli_mj.frames import mujoco_quat_from_euler

MODELS_DIR = Path(str(files("heli_mj.models")))
"""models/ of the repository: the package data `heli_mj.models` (pyproject.toml maps the folder)."""
SCENE_XML = MODELS_DIR / "scene.xml"
HELI_XML = MODELS_DIR / "heli.xml"
BODY = "heli"
"""The helicopter's free body in models/heli.xml."""
HOVER_KEY = "hover"
"""The keyframe that holds the hover trim (models/heli.xml)."""
FLYBAR_BELOW_DISC_M = 0.05
"""The flybar and its paddles are drawn this far below the main rotor disc (models/heli.xml) [m]."""
FIN_AHEAD_OF_TAIL_M = 0.1
"""The fin is drawn this far ahead of the tail hub (models/heli.xml) [m]."""


def apply_airframe(spec: mujoco.MjSpec, airframe: Airframe) -> mujoco.MjSpec:
    """Write the airframe's gravity, mass, inertia, hub positions, rotor, tail and fuselage geometry and hover trim
    into a spec holding models/heli.xml's elements (the helicopter alone, or the scene); returns the spec."""
    p, g = airframe.params, airframe.geometry
    spec.option.gravity = [0.0, 0.0, -p.gravity_mps2]  # MuJoCo applies gravity; aero does not
    body = spec.body(BODY)
    body.mass = p.mass_kg
    body.inertia = [p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2]
    hub_up, tail_x = -p.hub_z_m, p.tail_hub_x_m  # MuJoCo body frame: z up
    spec.site("main_rotor_hub").pos = [0.0, 0.0, hub_up]
    spec.site("tail_rotor_hub").pos = [tail_x, 0.0, 0.0]
    disc_z = hub_up + g["mast_above_hub_m"]
    spec.geom("main_rotor_disc").size = [p.rotor_radius_m, 0.004, 0.0]
    spec.geom("main_rotor_disc").pos = [0.0, 0.0, disc_z]
    root, radius = g["blade_root_m"], p.rotor_radius_m
    for name, side in (("main_rotor_blade_1", 1.0), ("main_rotor_blade_2", -1.0)):
        blade = spec.geom(name)
        blade.size = [(radius - root) / 2, p.blade_chord_m / 2, blade.size[2]]
        blade.pos = [side * (radius + root) / 2, 0.0, disc_z]
    mast = spec.geom("mast")
    mast.fromto = [*mast.fromto[:5], disc_z]
    bar_z = disc_z - FLYBAR_BELOW_DISC_M
    flybar = spec.geom("main_rotor_flybar")
    flybar.fromto = [flybar.fromto[0], flybar.fromto[1], bar_z, flybar.fromto[3], flybar.fromto[4], bar_z]
    for name in ("main_rotor_paddle_left", "main_rotor_paddle_right"):
        spec.geom(name).pos = [*spec.geom(name).pos[:2], bar_z]
    tail = spec.geom("tail_rotor_disc")
    tail.size = [p.tail_radius_m, tail.size[1], 0.0]
    tail.pos = [tail_x, -g["tail_rotor_side_m"], 0.0]
    boom = spec.geom("tail_boom")
    boom.fromto = [*boom.fromto[:3], tail_x, 0.0, 0.0]
    fin = spec.geom("fin")
    fin.pos = [tail_x + FIN_AHEAD_OF_TAIL_M, *fin.pos[1:]]
    fuselage = spec.geom("fuselage")
    fuselage.size = list(g["fuselage_half_size_m"])
    fuselage.pos = [g["fuselage_x_m"], *fuselage.pos[1:]]
    _hover_key(spec, airframe)
    return spec


def _hover_key(spec: mujoco.MjSpec, airframe: Airframe) -> None:
    """The `hover` keyframe at the airframe's trim: its roll and pitch (NED, as a MuJoCo quaternion) and
    its controls, at the key's own position."""
    from heli_mj.tasks import hover_trim  # tasks imports this module's users; imported when first needed

    x_trim, u_trim = hover_trim(airframe.params)
    key = spec.key(HOVER_KEY)
    qpos = list(key.qpos)
    qpos[3:7] = mujoco_quat_from_euler(x_trim[EULER]).tolist()
    key.qpos = qpos
    key.ctrl = [float(v) for v in u_trim]


def resolve(airframe: Airframe | None) -> Airframe:
    """The airframe, or the default one (DEFAULT_AIRFRAME) for None."""
    return read_default() if airframe is None else airframe


def heli_spec(airframe: Airframe | None = None) -> mujoco.MjSpec:
    """models/heli.xml (the helicopter alone) with the airframe written in, uncompiled."""
    return apply_airframe(mujoco.MjSpec.from_file(str(HELI_XML)), resolve(airframe))


@functools.lru_cache(maxsize=16)
def _scene_model(airframe: Airframe) -> mujoco.MjModel:
    return apply_airframe(mujoco.MjSpec.from_file(str(SCENE_XML)), airframe).compile()


def scene_model(airframe: Airframe | None = None) -> mujoco.MjModel:
    """models/scene.xml with the airframe's helicopter, compiled (once per airframe; a fresh copy)."""
    model = _scene_model(resolve(airframe))
    return _copy(model)


def _copy(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.copy(model)


def scene_physics_model(airframe: Airframe | None = None) -> wrapper.MjModel:
    """scene_model as dm_control's wrapper (for `Physics.from_model`)."""
    return wrapper.MjModel(scene_model(airframe))


def body_of(model: mujoco.MjModel) -> tuple[float, np.ndarray]:
    """(mass [kg], principal inertia (3,) [kg m^2]) of the helicopter body of a compiled model."""
    body = model.body(BODY).id
    return float(model.body_mass[body]), model.body_inertia[body].copy()


__all__ = [
    "BODY",
    "HELI_XML",
    "MODELS_DIR",
    "SCENE_XML",
    "apply_airframe",
    "body_of",
    "heli_spec",
    "resolve",
    "scene_model",
    "scene_physics_model",
]
