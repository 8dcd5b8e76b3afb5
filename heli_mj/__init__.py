"""MuJoCo host of the `aero` helicopter model and the dm_control domain `helicopter`.

Importing this package registers the domain: `dm_control.suite.load("helicopter", "hover")` and
`torchrl.envs.DMControlEnv("helicopter", "hover")` then work, as does `heli_mj.load("hover")`.

Importing it also chooses MuJoCo's off-screen GL backend for the process, unless the environment already
did: MUJOCO_GL=egl and PYOPENGL_PLATFORM=egl (EGL renders without a display; Mesa provides it in software).
mujoco and dm_control pick their backend once, when first imported, so this has to run before either is
imported: the project's other packages import heli_mj first for this reason (viz/__init__.py), and so must
a script that imports mujoco itself and wants to render.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # the project's one place for the GL backend
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from heli_mj import helicopter
from heli_mj.helicopter import load
from heli_mj.physics import SCENE_XML, Physics

helicopter.register()

TASKS = tuple(helicopter.SUITE)

__all__ = ["SCENE_XML", "TASKS", "Physics", "load"]
