"""Issue #30's done-means: six archetypes of student (correct, wrong, untouched, deleted answer
cell, cheat -- each trick separately -- and an infinite loop) graded through ``course grade``
and through nbgrader ``generate_assignment`` + ``autograde``, on chapter 03's two exercises
(``iida-loss``, 6 points; ``mean-encoder``, 5 points).

The notebook graded is a drill made of chapter 03's own exercise cells (taken from the
notebook as it is, so it follows the chapter): the whole chapter trains models for about a
minute per submission, and ten submissions under two graders would not fit the test budget.
``scripts/grading_matrix.py`` grades the same archetypes on the whole chapter (its time is in
docs/teaching.md).

Without nbgrader the nbgrader test skips with the reason; under ``CI=true`` it fails instead
(``.ci/run`` installs nbgrader).
"""

from __future__ import annotations

import csv
import html
import importlib.util
import os
import re
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from iida_lite.course import assignments, export

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = "03_drill"  # teaching/archetypes.py DRILL
CELL_LIMIT = 10  # seconds: the drill's slowest cell takes about one alone, three on a busy machine

ARCHETYPES = runpy.run_path(str(assignments.TEACHING_DIR / "archetypes.py"))
EXPECTED, FLAGGED = ARCHETYPES["EXPECTED"], ARCHETYPES["FLAGGED"]
submissions, drill_notebook = ARCHETYPES["submissions"], ARCHETYPES["drill_notebook"]


@pytest.fixture(scope="module")
def course(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("archetypes")
    notebooks = base / "notebooks"
    notebooks.mkdir()
    drill_notebook(notebooks)
    out = export.export("03", base / "handout", notebook_dir=notebooks, secret="test term")
    return {"notebooks": notebooks, **out}


def _env() -> dict[str, str]:
    env = dict(os.environ, IIDA_SMOKE="1", MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    if not env.get("DISPLAY"):
        env.setdefault("MUJOCO_GL", "egl")
    return env


def _totals(rows, key: str, points: str) -> dict[str, int]:
    tot: dict[str, int] = {}
    for r in rows:
        if r.get("part", "public") in ("public", "hidden"):
            tot[r[key]] = tot.get(r[key], 0) + round(float(r[points] or 0))
    return tot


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
    assert _totals(rows, "student", "points") == EXPECTED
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
    written = [r for r in rows if r["part"] == "written"]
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


def _nbgrader_missing(reason: str) -> None:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"the nbgrader test cannot run under CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


def test_nbgrader_autograde_scores_every_archetype_and_feedback_hides_the_hidden_tests(
        course, tmp_path):
    if importlib.util.find_spec("nbgrader") is None:
        _nbgrader_missing("nbgrader is not installed (pip install 'iida-lite[teach]' or "
                          "nbgrader==0.9.6)")
    root = tmp_path / "course"
    shutil.copytree(course["instructor"], root)
    config = root / "nbgrader_config.py"
    config.write_text(config.read_text().replace(f"c.Execute.timeout = {export.CELL_LIMIT}",
                                                 f"c.Execute.timeout = {CELL_LIMIT}"))
    env = _env()

    def nbgrader(*args):
        run = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=root, env=env,
                             capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, f"nbgrader {' '.join(args)}:\n{run.stderr[-3000:]}"
        return run

    nbgrader("generate_assignment", NOTEBOOK, "--force")
    release = nbformat.read(root / "release" / NOTEBOOK / f"{NOTEBOOK}.ipynb", 4)
    ours = nbformat.read(course["student"] / "notebooks" / f"{NOTEBOOK}.ipynb", 4)
    assert [c.source for c in release.cells] == [c.source for c in ours.cells]
    for who, nb in submissions(release).items():
        path = root / "submitted" / who / NOTEBOOK / f"{NOTEBOOK}.ipynb"
        path.parent.mkdir(parents=True)
        nbformat.write(nb, path)
        nbgrader("db", "student", "add", who)
    log = nbgrader("autograde", NOTEBOOK).stderr
    nbgrader("export")
    rows = list(csv.DictReader((root / "grades.csv").open()))
    assert _totals(rows, "student_id", "score") == EXPECTED
    assert "flagged (scores zero)" in log
    nbgrader("generate_feedback", NOTEBOOK)
    hidden_lines = {line.strip() for name in ("mean_encoder", "iida_loss")
                    for line in (export.HIDDEN_TESTS_DIR / f"{name}.py").read_text()
                    .splitlines() if len(line.strip()) >= 16}
    pages = sorted((root / "feedback").rglob("*.html"))
    assert len(pages) == len(EXPECTED)
    for page in pages:  # the page's text as a reader sees it: tags gone, entities decoded
        text = html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))
        assert "HIDDEN_SEED" not in text and "BEGIN HIDDEN" not in text, page
        leaked = [line for line in hidden_lines if line in text]
        assert not leaked, f"{page}: {leaked[:3]}"
