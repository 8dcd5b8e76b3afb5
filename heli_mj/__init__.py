"""MuJoCo host of the `aero` helicopter model and the dm_control domain `helicopter`.

Importing this package registers the domain: `dm_control.suite.load("helicopter", "hover")` and
`torchrl.envs.DMControlEnv("helicopter", "hover")` then work, as does `heli_mj.load("hover")`.

Importing it changes nothing else in the process. Rendering follows MuJoCo's own convention: mujoco and
dm_control pick their GL backend once, at their first import, from the environment variable MUJOCO_GL. On
a machine without a display, set `MUJOCO_GL=egl` before starting Python (EGL renders off-screen; Mesa
provides it in software); then the import order of mujoco, dm_control and heli_mj does not matter. The
`heli` command does this itself where there is no display (heli/cli.py).
"""

from heli_mj import helicopter
from heli_mj.helicopter import load
from heli_mj.physics import SCENE_XML, Physics

helicopter.register()

TASKS = tuple(helicopter.SUITE)

__all__ = ["SCENE_XML", "TASKS", "Physics", "load"]
