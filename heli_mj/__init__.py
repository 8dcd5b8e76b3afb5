"""MuJoCo host of the `aero` helicopter model and the dm_control domain `helicopter`.

Importing this package registers the domain: `dm_control.suite.load("helicopter", "hover")` and
`torchrl.envs.DMControlEnv("helicopter", "hover")` then work, as does `heli_mj.load("hover")`.
"""

from heli_mj import helicopter
from heli_mj.helicopter import load
from heli_mj.physics import SCENE_XML, Physics

helicopter.register()

TASKS = tuple(helicopter.SUITE)

__all__ = ["SCENE_XML", "TASKS", "Physics", "load"]
