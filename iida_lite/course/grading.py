"""Grading mode of the exercise checks: verdicts with points, "not attempted", and the seal.

Two ways to run a check:

* **Self-study** (the default): a wrong answer raises ``ExerciseError`` with a hint; an answer
  left as ``None`` (or a stub that still raises ``NotImplementedError``) prints "not attempted"
  and raises nothing, so an untouched notebook runs end to end.
* **Grading mode** (``IIDA_GRADE=1``, or inside ``nbgrader autograde`` or ``nbgrader validate``,
  which set ``NBGRADER_EXECUTION``): no check ever falls back to a reference answer; "not
  attempted" raises ``ExerciseError`` and scores zero, like a wrong answer; and every verdict is
  sealed (``iida_lite.course.integrity``): changed grading code raises ``TamperError``. When a
  submission is graded (``IIDA_GRADE=1`` or ``autograde``, not ``validate``), an answer that is
  a reference answer raises ``TamperError`` too.

A verdict is the locked cell's own outcome: it passes when the cell raises nothing, as nbgrader
scores it. Nothing the kernel writes elsewhere is read by either grader.

``hidden_check`` runs the hidden tests of the instructor version (they live outside the
package, in ``teaching/hidden_tests/``): it scores only when the public check passes as well.
"""

from __future__ import annotations

import contextlib
import os
import textwrap
from collections.abc import Callable
from typing import Any

from iida_lite.course.assignments import max_points
from iida_lite.course.integrity import ReferenceWire, TamperError, reference_match, seal
from iida_lite.course.registry import _CHECKS, load_solutions

GRADE_ENV = "IIDA_GRADE"
__all__ = ["ExerciseError", "NotAttempted", "TamperError", "evaluate", "grading_mode",
           "hidden_check", "submission_mode"]


class ExerciseError(AssertionError):
    """The answer of an exercise is wrong (or, in grading mode, missing); the message says how."""


class NotAttempted(Exception):
    """Raised inside a check when the answer is still the notebook's stub."""


def _grade_flag() -> bool:
    flag = os.environ.get(GRADE_ENV, "").strip()
    if flag not in ("", "0", "1"):
        raise ValueError(f"{GRADE_ENV} must be 1 (grading mode) or 0/unset (self-study); got "
                         f"{flag!r}")
    return flag == "1"


def grading_mode() -> bool:
    """True under ``IIDA_GRADE=1`` or while ``nbgrader autograde`` or ``validate`` executes a
    notebook."""
    return _grade_flag() or os.environ.get("NBGRADER_EXECUTION") in ("autograde", "validate")


def submission_mode() -> bool:
    """True while a submission is graded (``IIDA_GRADE=1`` or ``nbgrader autograde``): the
    reference answers are refused. ``nbgrader validate`` is grading mode without it, so that a
    teacher can validate the instructor version, whose answers are the references."""
    return _grade_flag() or os.environ.get("NBGRADER_EXECUTION") == "autograde"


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
    submission = grading and submission_mode()
    if grading:
        max_points(exercise, part)  # an exercise without points fails here, before any work
        seal()
    # A submission and self-study refuse the course's reference answers (a teacher validating
    # the instructor's notebook, whose answers are the references, does not).
    solutions = load_solutions() if submission or not grading else None
    label = f"Exercise '{exercise}'" + (" (hidden tests)" if part == "hidden" else "")
    ref = reference_match(answer, solutions) if answer is not None else None
    if ref is not None:
        if submission:
            raise TamperError(f"flagged: the answer of {exercise!r} is the reference "
                              f"answer {ref!r}, not your own: 0 points")
        _say(f"{label}: not checked: that is the course's reference answer ({ref}), not "
             "yours. Write your own.")
        return False
    try:
        if answer is None:
            raise NotAttempted("answer is None")
        if not callable(answer):
            raise ExerciseError(f"exercise {exercise!r} checks your function (or class) itself: "
                                f"pass it, e.g. check({exercise!r}, my_function); got the "
                                f"{type(answer).__name__} {answer!r}")
        wire = ReferenceWire(solutions) if solutions is not None else None
        try:
            with wire if wire is not None else contextlib.nullcontext():
                verdict = test(answer)
        finally:
            if wire is not None and wire.hit is not None:
                if submission:
                    raise TamperError(f"flagged: the answer of {exercise!r} calls the "
                                      f"reference answer {wire.hit!r}: 0 points")
                _say(f"{label}: not counted: your answer calls the course's reference answer "
                     f"({wire.hit}). Write your own.")
                return False  # noqa: B012 - the verdict of a borrowed answer is not reported
            if grading:
                seal()  # what the answer changed while it ran is found here, pass or fail
    except (NotAttempted, NotImplementedError) as err:
        why = "answer is None" if isinstance(err, NotAttempted) else "the stub still raises " \
              "NotImplementedError"
        if grading:
            raise ExerciseError(f"{label}: not attempted ({why}): 0 points") from None
        extra = on_none() if on_none is not None and answer is None else ""
        _say(f"{label}: not attempted yet ({why}).{extra} Now write your own.")
        return False
    _say(f"{label}: correct. {verdict}")
    return True


def hidden_check(exercise: str, answer: Any, test: Callable[[Any], str]) -> bool:
    """The hidden tests ``test`` of ``exercise`` on ``answer`` (instructor version only).

    They score only when the public check passes too: the public check runs first, silently,
    and its failure fails the hidden part with a message that names no hidden input."""
    if grading_mode():
        seal()  # before anything of this module is trusted
    public = _CHECKS[exercise]

    def both(ans: Any) -> str:
        try:
            public(ans)
        except ExerciseError:
            raise ExerciseError(f"hidden tests of {exercise!r} not scored: the public check "
                                "fails (see its cell)") from None
        return test(ans)

    return evaluate(exercise, "hidden", both, answer)


def _say(verdict: str, width: int = 88) -> None:
    """Print a verdict wrapped between words: JupyterLab breaks a long output line anywhere,
    mid-word, at the edge of the column."""
    print(textwrap.fill(verdict, width, break_long_words=False, break_on_hyphens=False))
