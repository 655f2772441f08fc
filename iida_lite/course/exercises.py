"""Automatic checks for the notebooks' "Your turn" exercises.

Every exercise cell defines a function (or class) for the student to write, then calls
``check(name, answer)``. The check tests the answer on fresh random inputs (sizes and seeds
drawn anew on every call) and prints a one-line verdict. A wrong answer raises
``ExerciseError`` with a hint, so teachers can grade a notebook by running it. An answer left as
``None`` (not attempted yet) is reported as such and the reference solution is checked instead,
so an untouched notebook still runs end to end.

The checks live in ``exercises_data`` (chapters 00-02, 07, 08), ``exercises_models`` (03-06) and
``exercises_analysis`` (09, 10); their shared tools in ``exercise_kit``, whose docstring says how
a check knows the right answer without the reference solutions. Reference solutions live in
``iida_lite.course.solutions``, imported only when an answer is ``None``; teachers may delete
that module from the student copy: no check uses it.
"""

from __future__ import annotations

import textwrap
from typing import Any

# the check modules register themselves on import
from iida_lite.course import exercises_analysis, exercises_data, exercises_models
from iida_lite.course.exercise_kit import _CHECKS, ExerciseError, register

__all__ = ["ExerciseError", "check", "register"]
CHECK_MODULES = (exercises_data, exercises_models, exercises_analysis)


def check(name: str, answer: Any) -> bool:
    """Check the answer of exercise ``name``; return True when it was the student's own answer.

    Raises ``KeyError`` for an unknown exercise and ``ExerciseError`` for a wrong answer.
    """
    if name not in _CHECKS:
        raise KeyError(f"unknown exercise {name!r}; known: {sorted(_CHECKS)}")
    if answer is None:
        # imported here, not at the top: a student copy may come without the solutions module
        from iida_lite.course import solutions

        _CHECKS[name](getattr(solutions, name.replace("-", "_")))
        _say(f"Exercise '{name}': not attempted yet (answer is None). The reference solution "
             "passes the check; now write your own.")
        return False
    if not callable(answer):
        raise ExerciseError(f"exercise {name!r} checks your function (or class) itself: pass "
                            f"it, e.g. check({name!r}, my_function); got the "
                            f"{type(answer).__name__} {answer!r}")
    verdict = _CHECKS[name](answer)
    _say(f"Exercise '{name}': correct. {verdict}")
    return True


def _say(verdict: str, width: int = 88) -> None:
    """Print a verdict wrapped between words: JupyterLab breaks a long output line anywhere,
    mid-word, at the edge of the column."""
    print(textwrap.fill(verdict, width, break_long_words=False, break_on_hyphens=False))
