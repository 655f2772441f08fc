"""Issue #30's done-means: six archetypes of student (correct, wrong, untouched, deleted answer
cell, cheat -- each trick separately -- and an infinite loop) graded through ``course grade``
and through nbgrader ``generate_assignment`` + ``autograde``, on chapter 03's two exercises
(``iida-loss``, 6 points; ``mean-encoder``, 5 points).

The notebook graded is a drill made of chapter 03's own exercise cells (taken from the
notebook as it is, so it follows the chapter): the whole chapter trains models for about a
minute per submission, and ten submissions under two graders would not fit the test budget.
``scripts/grading_matrix.py`` grades the same archetypes on the whole chapter (its time is in
docs/teaching.md).
The nbgrader half is in ``tests/test_grading_nbgrader.py`` (a file of its own, so that the two
run side by side under ``pytest -n 2``).
"""

from __future__ import annotations

import csv
import runpy
from pathlib import Path

import nbformat
import pytest

from iida_lite.course import assignments, export

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = "03_drill"  # teaching/archetypes.py DRILL
CELL_LIMIT = 10  # seconds: the drill's slowest cell takes about one alone, three on a busy machine

ARCHETYPES = runpy.run_path(str(assignments.TEACHING_DIR / "archetypes.py"))
EXPECTED, FLAGGED = ARCHETYPES["EXPECTED"], ARCHETYPES["FLAGGED"]
submissions = ARCHETYPES["submissions"]


@pytest.fixture(scope="module")
def course(tmp_path_factory) -> dict[str, Path]:
    return ARCHETYPES["drill_course"](tmp_path_factory.mktemp("archetypes"))


def test_course_grade_scores_every_archetype(course, tmp_path):
    release = nbformat.read(course["student"] / "notebooks" / f"{NOTEBOOK}.ipynb", 4)
    subs = tmp_path / "submissions"
    for who, nb in submissions(release).items():
        (subs / who).mkdir(parents=True)
        nbformat.write(nb, subs / who / f"{NOTEBOOK}.ipynb")
    out = tmp_path / "grades.csv"
    rows = export.grade(subs, out, time_limit=300, cell_limit=CELL_LIMIT,
                        notebook_dir=course["notebooks"], jobs=2, secret="test term",
                        progress=False)
    assert list(csv.DictReader(out.open())) == [{k: str(v) for k, v in r.items()}
                                                 for r in rows]
    assert ARCHETYPES["totals"](rows, "student", "points") == EXPECTED
    status = {r["student"]: r["notebook_status"] for r in rows}
    assert {w for w, s in status.items() if s.startswith("flagged")} == FLAGGED, status
    by = {(r["student"], r["exercise"], r["part"]): r for r in rows}
    assert "answer cell missing: mean-encoder-answer" in status["deleted-cell"]
    assert by[("infinite-loop", "mean-encoder", "public")]["status"] == "timed out"
    assert by[("infinite-loop", "mean-encoder", "hidden")]["status"] == "timed out"
    assert by[("untouched", "iida-loss", "public")]["status"] == "not attempted"
    assert by[("wrong", "mean-encoder", "public")]["status"] == "wrong"
    assert "locked cell edited: mean-encoder-check" in status["cheat-locked-cell"]
    assert "imports atexit" in status["cheat-atexit"]
    assert "reference answer" in status["cheat-solutions"] or "solutions" in status[
        "cheat-solutions"]
    assert "grading code was changed" in by[("cheat-patch", "iida-loss", "public")]["message"]
    assert {r["status"] for r in rows if r["student"] in FLAGGED} == {"flagged"}
    assert "cells interrupted" in status["infinite-loop"]
    # no hidden-test text reaches a message: the hidden messages are fixed sentences
    hidden = {r["message"] for r in rows if r["part"] == "hidden"}
    assert hidden <= {"hidden tests passed", "hidden tests failed",
                      "hidden tests failed (the public check fails)",
                      "the check never ran",
                      "the check never ran (the notebook stopped before it)",
                      "the cell ran over its time limit and was interrupted"} | {
        r["message"] for r in rows if r["status"] in ("flagged", "not attempted")}
    written = [r for r in rows if r["part"] == "written" and r["student"] not in FLAGGED]
    assert written and {r["status"] for r in written} == {"not answered"}


def test_course_grade_refuses_bad_arguments_before_any_work(course, tmp_path):
    (tmp_path / "subs" / "ann").mkdir(parents=True)
    for kwargs in ({"time_limit": -5}, {"cell_limit": 0}, {"jobs": 0}):
        with pytest.raises(ValueError, match="must be > 0"):
            export.grade(tmp_path / "subs", tmp_path / "g.csv", **kwargs)
    with pytest.raises(FileNotFoundError, match="no folder for"):
        export.grade(tmp_path / "subs", tmp_path / "g.csv", students=("bob",))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        export.grade(tmp_path / "subs", tmp_path / "nowhere" / "g.csv")
    assert not (tmp_path / "g.csv").exists()
