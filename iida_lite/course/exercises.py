"""Automatic checks for the notebooks' "Your turn" exercises.

Every exercise cell defines a function (or class) for the student to write, then calls
``check(name, answer)``. The check tests the answer on fresh random inputs (sizes and seeds
drawn anew on every call) and prints a one-line verdict. A wrong answer raises
``ExerciseError`` with a hint. An answer left as ``None`` (not attempted yet) is reported as
such; in self-study the reference solution is checked instead when the solutions module is
there, so an untouched notebook still runs end to end. In grading mode (``IIDA_GRADE=1``, see
``iida_lite.course.grading``) nothing falls back to a reference, "not attempted" scores zero,
and the grading code is sealed (``iida_lite.course.integrity``) before every verdict.

The checks live in ``exercises_data`` (chapters 00-02, 07, 08), ``exercises_models`` (03-06) and
``exercises_analysis`` (09, 10); their shared tools in ``exercise_kit``, whose docstring says how
a check knows the right answer without the reference solutions. Reference solutions live in
``iida_lite.course.solutions``, imported only in self-study for an answer that is ``None`` (and,
when a submission is graded, to refuse answers that are references); the student version of the
course comes without that module, and no check uses it.
"""

from __future__ import annotations

from typing import Any

from iida_lite.checks import UnknownNameError

# the check modules register themselves on import
from iida_lite.course import exercises_analysis, exercises_data, exercises_models
from iida_lite.course.exercise_kit import _CHECKS, register
from iida_lite.course.grading import ExerciseError, evaluate, grading_mode
from iida_lite.course.integrity import seal
from iida_lite.course.registry import load_solutions

__all__ = ["ExerciseError", "check", "register"]
CHECK_MODULES = (exercises_data, exercises_models, exercises_analysis)


def check(name: str, answer: Any) -> bool:
    """Check the answer of exercise ``name``; return True when it was the student's own answer.

    Raises ``KeyError`` for an unknown exercise and ``ExerciseError`` for a wrong answer (and, in
    grading mode, for one not attempted).
    """
    if name not in _CHECKS:
        raise UnknownNameError(f"unknown exercise {name!r}; known: {sorted(_CHECKS)}")
    if grading_mode():
        seal()  # a replaced evaluate (or anything it calls) is found before it runs
    return evaluate(name, "public", _CHECKS[name], answer,
                    on_none=lambda: _reference_passes(name))


def _reference_passes(name: str) -> str:
    """Self-study, answer ``None``: check the reference when the solutions module is there."""
    solutions = load_solutions()
    if solutions is None:  # the student version comes without the solutions module
        return ""
    _CHECKS[name](getattr(solutions, name.replace("-", "_")))
    return " The reference solution passes the check."
