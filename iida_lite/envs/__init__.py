"""The simulated single-step tasks of the course and their registry.

    from iida_lite.envs import get_task
    task = get_task("slide_puck")          # or "push_box"
    result = task.simulate(params, states, actions)   # (E, dp), (E, K, ds), (E, K, da)

Importing this package also registers the Gymnasium ids ``"iida_lite/SlidePuck-v0"`` and
``"iida_lite/PushBox-v0"`` (one-step episodes, see ``iida_lite.envs.gym_env``), and, on a machine
without a display, selects MuJoCo's EGL backend for offscreen rendering if mujoco has not been
imported yet.
"""

from __future__ import annotations

import os
import sys

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

try:
    import mujoco  # noqa: F401
except Exception as exc:  # a MUJOCO_GL backend whose GL library is missing breaks the import
    raise ImportError(
        f"`import mujoco` failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} "
        f"({type(exc).__name__}: {exc}). The OpenGL library of that backend is missing: install "
        "`libegl1 libegl-mesa0 libgl1-mesa-dri` for MUJOCO_GL=egl or `libosmesa6` for "
        "MUJOCO_GL=osmesa (Debian/Ubuntu), or unset MUJOCO_GL if you do not render."
    ) from exc

from iida_lite.envs.base import (  # noqa: E402
    STATUS_NAMES,
    STATUS_NOT_STOPPED,
    STATUS_OFF_TABLE,
    STATUS_OK,
    STATUS_START_OVERLAP,
    SimResult,
    SingleStepTask,
)
from iida_lite.envs.push_box import PushBox  # noqa: E402
from iida_lite.envs.slide_puck import SlidePuck  # noqa: E402

TASKS: tuple[str, ...] = ("slide_puck", "push_box")
"""Names accepted by ``get_task``."""

_TASK_CLASSES: dict[str, type[SingleStepTask]] = {"slide_puck": SlidePuck, "push_box": PushBox}
_INSTANCES: dict[str, SingleStepTask] = {}

GYM_IDS: dict[str, str] = {
    "slide_puck": "iida_lite/SlidePuck-v0",
    "push_box": "iida_lite/PushBox-v0",
}
"""Gymnasium id of every task."""


def get_task(name: str) -> SingleStepTask:
    """The task called ``name`` (one shared instance per name); ``KeyError`` lists the names."""
    if name not in _TASK_CLASSES:
        raise KeyError(f"unknown task {name!r}; allowed: {list(TASKS)}")
    if name not in _INSTANCES:
        _INSTANCES[name] = _TASK_CLASSES[name]()
    return _INSTANCES[name]


def register_gym_envs() -> None:
    """Register the Gymnasium ids of ``GYM_IDS`` (a no-op for ids already registered)."""
    import gymnasium

    for task_name, env_id in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="iida_lite.envs.gym_env:OneStepEnv",
                               kwargs={"task": task_name})


register_gym_envs()

__all__ = [
    "GYM_IDS",
    "STATUS_NAMES",
    "STATUS_NOT_STOPPED",
    "STATUS_OFF_TABLE",
    "STATUS_OK",
    "STATUS_START_OVERLAP",
    "TASKS",
    "PushBox",
    "SimResult",
    "SingleStepTask",
    "SlidePuck",
    "get_task",
    "register_gym_envs",
]
