"""Course helpers: the notebook setup, the figure style, the exercise checks, and assignments
(grading mode in ``grading``, points in ``assignments``, export and class grading in ``export``).

The reference answers live in ``iida_lite.course.solutions``, which this package never imports
at load time: the student version (``python -m iida_lite course export``) comes without it."""

from __future__ import annotations

from iida_lite.course.exercises import ExerciseError, check
from iida_lite.course.setup import NotebookConfig, environment_report, notebook_setup, smoke_mode
from iida_lite.style import (
    METHOD_COLORS,
    SPLIT_COLORS,
    apply_style,
    live_figure,
    method_color,
    method_label,
    panel_grid,
    readable_log_axis,
    short_label,
)

__all__ = [
    "ExerciseError",
    "METHOD_COLORS",
    "NotebookConfig",
    "SPLIT_COLORS",
    "apply_style",
    "check",
    "environment_report",
    "live_figure",
    "method_color",
    "method_label",
    "notebook_setup",
    "panel_grid",
    "readable_log_axis",
    "short_label",
    "smoke_mode",
]


def __getattr__(name: str):
    if name == "SlideGame":
        # lazy: the game loads the simulated arm, the planner and MuJoCo
        from iida_lite.course.robot_game import SlideGame

        return SlideGame
    raise AttributeError(f"module 'iida_lite.course' has no attribute {name!r}")
