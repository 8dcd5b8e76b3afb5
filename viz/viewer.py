"""`heli view`: dm_control's interactive viewer flying a controller, in a window (GLFW).

The viewer steps the environment in real time and asks the policy for each action. It opens paused: space
starts and pauses, backspace restarts the episode, F1 lists the keys (dm_control.viewer). A window needs a
display and MuJoCo's GLFW backend: MUJOCO_GL unset or "glfw" when mujoco is first imported.
"""

from __future__ import annotations

import os
import sys


def display_available() -> bool:
    """Whether a window can open: always on macOS and Windows; on Linux, DISPLAY (X11) or WAYLAND_DISPLAY."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_problem() -> str | None:
    """Why the window cannot open here, in one line; None where it can."""
    if not display_available():
        return "it opens a window and there is no display (DISPLAY is not set); heli render writes a video instead"
    backend = os.environ.get("MUJOCO_GL", "glfw").lower()
    if backend != "glfw":
        return f"the window needs MUJOCO_GL=glfw (or unset), and it is {backend!r}"
    return None


def view(env, policy, title: str = "heli-mj") -> None:
    """Open dm_control's viewer on env (a dm_control Environment) flown by policy (observation -> action: a
    controller's act; the viewer hands it each time step's observation);
    returns when the window is closed."""
    from dm_control import viewer

    viewer.launch(env, policy=lambda time_step: policy(time_step.observation), title=title)
