"""The course as assignments: which chapter each exercise belongs to, its points, and the
written "interpret the experiment" questions with their rubrics.

An exercise scores ``public`` points when its public check (the one in the student's notebook)
passes and ``hidden`` points when the hidden tests of the instructor version pass; a written
question is graded by hand. Every check registered in ``iida_lite.course.exercises`` needs an
entry here (a test enforces it), so a new exercise cannot be handed out without points.

The written questions and their rubrics are for teachers: they live in
``teaching/questions.toml``, outside the package, and the rubrics enter only the instructor
version of a notebook, inside a solution region that the student version replaces with "YOUR
ANSWER HERE".
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from iida_lite.checks import UnknownNameError
from iida_lite.paths import REPO_DIR

PARTS = ("public", "hidden")
# Instructor-only files, outside the package so that a student copy never holds them: the hidden
# tests (one file per exercise) and the written questions with their rubrics.
TEACHING_DIR = REPO_DIR / "teaching"
HIDDEN_TESTS_DIR = TEACHING_DIR / "hidden_tests"
QUESTIONS_FILE = TEACHING_DIR / "questions.toml"


@dataclass(frozen=True)
class Exercise:
    """Points of one exercise: ``public`` for its public check, ``hidden`` for its hidden
    tests (a file ``teaching/hidden_tests/<name with _>.py`` must exist when > 0)."""

    chapter: str
    public: int = 2
    hidden: int = 3

    def __post_init__(self) -> None:
        if len(self.chapter) != 2 or not self.chapter.isdigit():
            raise ValueError(f"chapter is two digits such as '03'; got {self.chapter!r}")
        if self.public < 0 or self.hidden < 0 or self.public + self.hidden == 0:
            raise ValueError(f"points must be >= 0 and not all zero; got {self}")


EXERCISES: dict[str, Exercise] = {
    "slide-distance": Exercise("00", public=1, hidden=2),
    "ribbon-sample": Exercise("01"),
    "context-sampler": Exercise("02"),
    "mean-encoder": Exercise("03"),
    "iida-loss": Exercise("03", public=3, hidden=3),
    "order-spread": Exercise("04"),
    "lstm-encoder": Exercise("04"),
    "attention-weights": Exercise("05"),
    "set-attention": Exercise("05"),
    "conjugate-gradient": Exercise("06"),
    "imaml-inner": Exercise("06"),
    "relabel-step": Exercise("07"),
    "context-free-floor": Exercise("08"),
    "self-consistency": Exercise("09"),
    "cem-update": Exercise("10"),
}


@dataclass(frozen=True)
class Question:
    """A written question, graded by hand: ``prompt`` (markdown) is shown to the student;
    ``rubric`` (markdown) only to the teacher."""

    chapter: str
    key: str
    prompt: str
    points: int
    rubric: str

    def __post_init__(self) -> None:
        if len(self.chapter) != 2 or not self.chapter.isdigit() or not self.key:
            raise ValueError(f"a question needs a two-digit chapter and a key; got {self}")
        if self.points <= 0 or not self.prompt.strip() or not self.rubric.strip():
            raise ValueError(f"question {self.grade_id}: points > 0, a prompt and a rubric")

    @property
    def grade_id(self) -> str:
        return f"q{self.chapter}-{self.key}"


def max_points(exercise: str, part: str) -> int:
    """Points of ``exercise``'s ``part`` (``"public"`` or ``"hidden"``)."""
    if part not in PARTS:
        raise ValueError(f"part is one of {PARTS}; got {part!r}")
    if exercise not in EXERCISES:
        raise UnknownNameError(f"exercise {exercise!r} has no points: add it to EXERCISES in "
                               f"iida_lite/course/assignments.py (known: {sorted(EXERCISES)})")
    return getattr(EXERCISES[exercise], part)


def load_questions(path: Path = QUESTIONS_FILE) -> list[Question]:
    """The written questions of ``path`` (``teaching/questions.toml``), in file order.

    Raises ``FileNotFoundError`` when it is missing (a student copy has no ``teaching/``) and
    ``ValueError`` for a malformed entry or a repeated ``grade_id``."""
    if not path.is_file():
        raise FileNotFoundError(f"no written questions at {path}: the instructor files "
                                "(teaching/) are not in this copy")
    with path.open("rb") as fh:
        entries = tomllib.load(fh).get("question", [])
    out = []
    for i, entry in enumerate(entries):
        try:
            out.append(Question(**entry))
        except TypeError as err:
            raise ValueError(f"{path}: question {i} needs exactly chapter, key, points, prompt "
                             f"and rubric ({err})") from err
    ids = [q.grade_id for q in out]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"{path}: repeated question keys {twice}")
    return out
