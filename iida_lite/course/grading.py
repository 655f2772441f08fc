"""Grading mode of the exercise checks: verdicts with points, "not attempted", and a grade log.

Two ways to run a check:

* **Self-study** (the default): a wrong answer raises ``ExerciseError`` with a hint; an answer
  left as ``None`` (or a stub that still raises ``NotImplementedError``) prints "not attempted"
  and raises nothing, so an untouched notebook runs end to end.
* **Grading mode** (``IIDA_GRADE=1``, or inside ``nbgrader autograde``, which sets
  ``NBGRADER_EXECUTION=autograde``): no check ever falls back to a reference answer; "not
  attempted" raises ``ExerciseError`` and scores zero, like a wrong answer; and when
  ``IIDA_GRADE_LOG`` names a file, every verdict is appended to it as one JSON line
  ``{"exercise", "part", "points", "max_points", "status", "message"}``.

``part`` is ``"public"`` for the check a student sees (``check(name, answer)``) and
``"hidden"`` for the hidden tests of the instructor version (``hidden_check``), which live
outside the package and enter only the instructor version of a notebook.
"""

from __future__ import annotations

import json
import os
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from iida_lite.course.assignments import max_points

GRADE_ENV = "IIDA_GRADE"
GRADE_LOG_ENV = "IIDA_GRADE_LOG"
STATUSES = ("correct", "wrong", "not attempted", "error")


class ExerciseError(AssertionError):
    """The answer of an exercise is wrong (or, in grading mode, missing); the message says how."""


class NotAttempted(Exception):
    """Raised inside a check when the answer is still the notebook's stub."""


def grading_mode() -> bool:
    """True under ``IIDA_GRADE=1`` or while ``nbgrader autograde`` executes a notebook."""
    flag = os.environ.get(GRADE_ENV, "").strip()
    if flag not in ("", "0", "1"):
        raise ValueError(f"{GRADE_ENV} must be 1 (grading mode) or 0/unset (self-study); got "
                         f"{flag!r}")
    return flag == "1" or os.environ.get("NBGRADER_EXECUTION") == "autograde"


def record(exercise: str, part: str, status: str, message: str) -> None:
    """Append one verdict to the grade log named by ``IIDA_GRADE_LOG`` (nothing when unset):
    full points when ``status`` is ``"correct"``, zero otherwise.

    One ``write`` of one line in append mode: verdicts of concurrent notebooks never tear."""
    path = os.environ.get(GRADE_LOG_ENV)
    if not path:
        return
    if status not in STATUSES:
        raise ValueError(f"unknown status {status!r}; known: {STATUSES}")
    most = max_points(exercise, part)
    line = json.dumps({"exercise": exercise, "part": part,
                       "points": most if status == "correct" else 0, "max_points": most,
                       "status": status, "message": message})
    with Path(path).open("a", encoding="utf-8") as fh:
        fh.write(line + "\n")


def read_log(path: Path) -> list[dict]:
    """The verdicts of a grade log, in the order they were written ([] when it is missing)."""
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def evaluate(exercise: str, part: str, test: Callable[[Any], str], answer: Any,
             on_none: Callable[[], str] | None = None) -> bool:
    """Run ``test(answer)`` and report the verdict; True when the student's own answer passed.

    Args:
        exercise: the exercise's name, e.g. ``"slide-distance"``.
        part: ``"public"`` or ``"hidden"``.
        test: raises ``ExerciseError`` for a wrong answer, returns a one-line explanation.
        answer: the student's function or class; ``None`` when not attempted.
        on_none: self-study only: called for a ``None`` answer, returns an extra sentence
            (the public check shows that the reference passes when the module is there).

    Raises ``ExerciseError`` for a wrong answer, and in grading mode for a missing one too.
    """
    grading = grading_mode()
    if grading:
        max_points(exercise, part)  # an exercise without points fails here, before any work
    label = f"Exercise '{exercise}'" + (" (hidden tests)" if part == "hidden" else "")
    try:
        if answer is None:
            raise NotAttempted("answer is None")
        if not callable(answer):
            raise ExerciseError(f"exercise {exercise!r} checks your function (or class) itself: "
                                f"pass it, e.g. check({exercise!r}, my_function); got the "
                                f"{type(answer).__name__} {answer!r}")
        verdict = test(answer)
    except (NotAttempted, NotImplementedError) as err:
        why = "answer is None" if isinstance(err, NotAttempted) else "the stub still raises " \
              "NotImplementedError"
        record(exercise, part, "not attempted", why)
        if grading:
            raise ExerciseError(f"{label}: not attempted ({why}): 0 points") from None
        extra = on_none() if on_none is not None and answer is None else ""
        _say(f"{label}: not attempted yet ({why}).{extra} Now write your own.")
        return False
    except ExerciseError as err:
        record(exercise, part, "wrong", str(err))
        raise
    except Exception as err:
        record(exercise, part, "error", f"{type(err).__name__}: {err}")
        raise
    record(exercise, part, "correct", verdict)
    _say(f"{label}: correct. {verdict}")
    return True


def hidden_check(exercise: str, answer: Any, test: Callable[[Any], str]) -> bool:
    """The hidden tests ``test`` of ``exercise`` on ``answer`` (instructor version only)."""
    return evaluate(exercise, "hidden", test, answer)


def _say(verdict: str, width: int = 88) -> None:
    """Print a verdict wrapped between words: JupyterLab breaks a long output line anywhere,
    mid-word, at the edge of the column."""
    print(textwrap.fill(verdict, width, break_long_words=False, break_on_hyphens=False))
