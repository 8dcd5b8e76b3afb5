"""The helicopter's MJCF geometry as Rerun archetypes: each geom of the `heli` body of models/scene.xml
converted to a Rerun primitive (ellipsoid, box, cylinder, capsule), grouped into entities by its name.

Grouping rule (models/README.md names the geoms by it): a geom's entity is its name without trailing side and
index words (`_left`, `_right`, `_front`, `_rear`, `_1`, `_2`, ...), so `skid_left` and `skid_right` draw
`skid`; a geom whose name starts with a rotor's name (`main_rotor_`, `tail_rotor_`) belongs to that rotor and
is placed relative to its hub site (`main_rotor_blade_1` draws `main_rotor/blade`), so it spins with it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
import rerun as rr

from heli_mj.physics import BODY, SCENE_XML, named_id, setpoint_world

ROTORS = {"main_rotor": ("main_rotor_hub", 2), "tail_rotor": ("tail_rotor_hub", 1)}
"""Rotor entity -> (its hub site, the body axis it spins about: 2 is z, 1 is y)."""
_SUFFIX = re.compile(r"(_(left|right|front|rear|\d+))+$")


@dataclass(frozen=True)
class HeliGeometry:
    """The helicopter's geoms as Rerun archetypes, in the body frame (x forward, y left, z up) [m].

    Attributes:
        parts: entity (relative to .../heli) -> archetypes, rotor parts relative to their hub.
        rotors: rotor entity -> (hub position in the body (3,) [m], spin axis index in the body).
        setpoint_world: the set-point site in the world (3,) [m].
    """

    parts: dict[str, list]
    rotors: dict[str, tuple[np.ndarray, int]]
    setpoint_world: np.ndarray


def entity_of(geom: str) -> str:
    """Which entity (relative to .../heli) draws a geom of heli.xml (the module's grouping rule)."""
    entity = _SUFFIX.sub("", geom)
    for rotor in ROTORS:
        if entity.startswith(rotor + "_"):
            return f"{rotor}/{entity.removeprefix(rotor + '_')}"
    return entity


@lru_cache(maxsize=1)
def heli_geometry() -> HeliGeometry:
    """Read the helicopter's geoms, rotor hubs and the set-point from models/scene.xml (cached)."""
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    body = named_id(model, mujoco.mjtObj.mjOBJ_BODY, BODY)
    rotors = {}
    for rotor, (site, axis) in ROTORS.items():
        rotors[rotor] = (model.site_pos[named_id(model, mujoco.mjtObj.mjOBJ_SITE, site)].copy(), axis)
    groups: dict[str, list[dict]] = {}
    for g in np.flatnonzero(model.geom_bodyid == body):
        entity = entity_of(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)))
        rotor = entity.split("/")[0]
        offset = rotors[rotor][0] if rotor in rotors else np.zeros(3)
        groups.setdefault(entity, []).append(_geom_fields(model, int(g), offset))
    tail_disc = next(f for f in groups["tail_rotor/disc"])
    groups["tail_rotor/blade"] = [_tail_blade(tail_disc)]
    parts = {entity: _archetypes(fields) for entity, fields in groups.items()}
    return HeliGeometry(parts=parts, rotors=rotors, setpoint_world=setpoint_world(model))


def _geom_fields(model: mujoco.MjModel, g: int, offset: np.ndarray) -> dict:
    """One geom: type, size, position (minus offset), Rerun quaternion (x, y, z, w) and colour (RGBA 0-255)."""
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return {
        "type": int(model.geom_type[g]),
        "size": model.geom_size[g].copy(),
        "pos": model.geom_pos[g] - offset,
        "quat": model.geom_quat[g][[1, 2, 3, 0]].copy(),
        "rgba": np.round(255 * np.asarray(rgba)).astype(np.uint8),
    }


def _tail_blade(disc: dict) -> dict:
    """A tail rotor blade pair (Rerun only: heli.xml draws the tail rotor as a blurred disc)."""
    radius = disc["size"][0]
    return {
        "type": int(mujoco.mjtGeom.mjGEOM_BOX),
        "size": np.array([0.95 * radius, 0.003, 0.02]),
        "pos": disc["pos"],
        "quat": np.array([0.0, 0.0, 0.0, 1.0]),
        "rgba": np.array([38, 38, 43, 255], dtype=np.uint8),
    }


def _archetypes(fields: list[dict]) -> list:
    """Rerun archetypes (one per geom type) drawing a group of geoms, solid."""
    by_type: dict[int, list[dict]] = {}
    for f in fields:
        by_type.setdefault(f["type"], []).append(f)
    out = []
    for gtype, fs in by_type.items():
        arrays = {key: np.array([f[key] for f in fs]) for key in ("size", "pos", "quat", "rgba")}
        archetype = _archetype(gtype, **arrays)
        if archetype is not None:
            out.append(archetype)
    return out


def _archetype(gtype: int, size: np.ndarray, pos: np.ndarray, quat: np.ndarray, rgba: np.ndarray):
    """One Rerun archetype for k geoms of one MuJoCo type (None for types it does not draw: planes, meshes)."""
    common = {"quaternions": quat, "colors": rgba, "fill_mode": rr.components.FillMode.Solid}
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=size, centers=pos, **common)
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=np.repeat(size[:, :1], 3, axis=1), centers=pos, **common)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=size, centers=pos, **common)
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], centers=pos, **common)
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # MuJoCo: centred on pos along the local z; Rerun: from the translation along +z.
        axes = np.array([_rotate_xyzw(q, (0.0, 0.0, 1.0)) for q in quat])
        start = pos - axes * size[:, 1:2]
        return rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], translations=start, **common)
    return None


def _rotate_xyzw(q: np.ndarray, v: tuple[float, float, float]) -> np.ndarray:
    """Rotate v by the unit quaternion q = (x, y, z, w)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.array([q[3], q[0], q[1], q[2]]))
    return mat.reshape(3, 3) @ np.asarray(v)
