"""Offscreen rendering: choose MuJoCo's OpenGL backend before MuJoCo is first imported."""

from __future__ import annotations

import os
import sys


def configure_rendering() -> str:
    """Set ``MUJOCO_GL=egl`` (and ``PYOPENGL_PLATFORM``) when it is unset and no display exists;
    return the backend in use.

    Must run before the first ``import mujoco`` (also through gymnasium) to take effect;
    ``import iida_lite.envs`` calls it first thing.
    """
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        if "mujoco" in sys.modules:
            return "unset (mujoco was imported before setup; rendering may fail headless)"
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    return os.environ.get("MUJOCO_GL", "glfw")
