"""Pictures of flights: Rerun recordings, off-screen EGL video, matplotlib figures (MUJOCO_GL: heli_mj/__init__.py)."""
