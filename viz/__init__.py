"""Pictures of flights: Rerun recordings, off-screen EGL video, matplotlib figures.

heli_mj is imported first so that it sets MUJOCO_GL=egl before viz.render imports mujoco (heli_mj/__init__.py).
"""

import heli_mj  # noqa: F401
