"""Controllers, evaluation, TorchRL SAC training, benchmarks and the `heli` command line.

heli_mj is imported first: it chooses MuJoCo's GL backend (MUJOCO_GL=egl unless set) before any library
imports mujoco (torchrl and dm_control do, and pick their backend once).
"""

import heli_mj  # noqa: F401
