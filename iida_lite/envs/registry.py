"""Every task of the course by name, and what kind of task it is (the one list of task names).

* ``"single_step"`` -- one push, one transition per simulation (``iida_lite.envs.get_task``):
  Slide Puck and Push Box (paper §V-A).
* ``"body"`` -- a multi-step MuJoCo locomotion family (``iida_lite.envs.bodies.get_body``):
  Hopper, Swimmer, Humanoid (paper §V-B).
* ``"robot"`` -- robot sliding (paper §V, "Robot Sliding"): slides collected by an arm (the
  simulated one, ``iida_lite.robot``), one environment per object; Slide Puck's state and
  action.
"""

from __future__ import annotations

from iida_lite.checks import choice

SINGLE_STEP_TASKS: tuple[str, ...] = ("slide_puck", "push_box")
"""Names of the single-step tasks."""

BODIES: tuple[str, ...] = ("hopper", "swimmer", "humanoid")
"""Names of the multi-step body families."""

ROBOT_TASKS: tuple[str, ...] = ("robot_slide",)
"""Names of the robot tasks (their data come from a slide log, ``data/robot/``)."""

TASK_KINDS: dict[str, str] = {**{t: "single_step" for t in SINGLE_STEP_TASKS},
                              **{b: "body" for b in BODIES},
                              **{r: "robot" for r in ROBOT_TASKS}}
"""``{task name: "single_step" | "body"}`` for every task of Table I."""

ALL_TASKS: tuple[str, ...] = SINGLE_STEP_TASKS + BODIES + ROBOT_TASKS
"""Every task name, in Table I's order."""


def task_kind(name: str) -> str:
    """``"single_step"``, ``"body"`` or ``"robot"``; ``KeyError`` (``UnknownNameError``,
    listing the names) for an unknown task, ``ArgumentError`` for a non-string (a list...)."""
    return TASK_KINDS[choice("task", name, ALL_TASKS)]
