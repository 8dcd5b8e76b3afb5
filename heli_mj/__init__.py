"""MuJoCo host of the `aero` helicopter model and the dm_control domain `helicopter`."""

from heli_mj.physics import SCENE_XML, Physics

__all__ = ["SCENE_XML", "Physics"]
