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

# ruff: noqa: E402  (MuJoCo may be imported only after the rendering backend is chosen)
from iida_lite.gl import backend_name, configure_rendering

configure_rendering()

try:
    import mujoco  # noqa: F401
except Exception as exc:  # a MUJOCO_GL backend whose GL library is missing breaks the import
    raise ImportError(
        f"`import mujoco` failed with MUJOCO_GL={backend_name()!r} "
        f"({type(exc).__name__}: {exc}). The OpenGL library of that backend is missing: install "
        "`libegl1 libegl-mesa0 libgl1-mesa-dri` for MUJOCO_GL=egl or `libosmesa6` for "
        "MUJOCO_GL=osmesa (Debian/Ubuntu), or unset MUJOCO_GL if you do not render."
    ) from exc

from iida_lite.checks import choice
from iida_lite.envs.bodies import BodyFamily, get_body
from iida_lite.envs.push_box import PushBox
from iida_lite.envs.registry import ALL_TASKS, BODIES, ROBOT_TASKS, SINGLE_STEP_TASKS, task_kind
from iida_lite.envs.render import RenderUnavailableError
from iida_lite.envs.slide_puck import SlidePuck
from iida_lite.envs.task import (
    STATUS_NAMES,
    STATUS_NOT_STOPPED,
    STATUS_OFF_TABLE,
    STATUS_OK,
    STATUS_START_OVERLAP,
    SimResult,
    SingleStepTask,
)

_TASK_CLASSES: dict[str, type[SingleStepTask]] = {"slide_puck": SlidePuck, "push_box": PushBox}
_INSTANCES: dict[str, SingleStepTask] = {}

GYM_IDS: dict[str, str] = {
    "slide_puck": "iida_lite/SlidePuck-v0",
    "push_box": "iida_lite/PushBox-v0",
}
"""Gymnasium id of every task."""


def get_task(name: str) -> SingleStepTask:
    """The task called ``name`` (one shared instance per name); an unknown name raises
    ``UnknownNameError`` (a ``KeyError``) and a non-string ``ArgumentError``, both listing the
    names."""
    choice("task", name, SINGLE_STEP_TASKS)
    if name not in _INSTANCES:
        _INSTANCES[name] = _TASK_CLASSES[name]()
    return _INSTANCES[name]


def register_gym_envs() -> None:
    """Register the Gymnasium ids of ``GYM_IDS`` (a no-op for ids already registered)."""
    import gymnasium

    for task_name, env_id in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="iida_lite.envs.gym_env:OneStepEnv",
                kwargs={"task": task_name},
            )


register_gym_envs()

__all__ = [
    "ALL_TASKS",
    "BODIES",
    "BodyFamily",
    "ROBOT_TASKS",
    "RenderUnavailableError",
    "SINGLE_STEP_TASKS",
    "get_body",
    "task_kind",
    "GYM_IDS",
    "STATUS_NAMES",
    "STATUS_NOT_STOPPED",
    "STATUS_OFF_TABLE",
    "STATUS_OK",
    "STATUS_START_OVERLAP",
    "PushBox",
    "SimResult",
    "SingleStepTask",
    "SlidePuck",
    "get_task",
    "register_gym_envs",
]
