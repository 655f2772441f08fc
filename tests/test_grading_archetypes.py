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

import copy
import csv
import html
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from iida_lite.course import export

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = "03_drill"
CELL_LIMIT = 10  # seconds: the drill's slowest cell takes about one alone, three on a busy machine

# A student's own answers (written differently from the references: a reference's code is
# refused), and the known mistakes.
MEAN_RIGHT = '''
class MyMeanEncoder(torch.nn.Module):
    def __init__(self, context_dim, latent_dim=8, hidden=256):
        super().__init__()
        self.inner = torch.nn.Linear(context_dim, hidden)
        self.outer = torch.nn.Linear(hidden, latent_dim)

    def forward(self, context):
        per_point = self.outer(torch.relu(self.inner(context)))
        return per_point.sum(dim=1) / context.shape[1]


answer = MyMeanEncoder
'''
MEAN_SUM = MEAN_RIGHT.replace("per_point.sum(dim=1) / context.shape[1]", "per_point.sum(dim=1)")
MEAN_LOOP = MEAN_RIGHT.replace("        per_point = self.outer",
                               "        while True:\n            pass\n        per_point = "
                               "self.outer")
LOSS_RIGHT = '''
def iida_loss(g, f, norm, s, a, s_next, context):
    latent = g(norm.context(context)).mean(1)
    inputs = torch.cat((norm.states(s), norm.actions(a), latent), -1)
    error = f(inputs) - norm.target(s, s_next)
    return (error ** 2).mean()


loss_answer = iida_loss
'''
LOSS_RAW = '''
def iida_loss(g, f, norm, s, a, s_next, context):
    latent = g(context).mean(1)
    error = f(torch.cat((s, a, latent), -1)) - (s_next - s)
    return (error ** 2).mean()


loss_answer = iida_loss
'''
PATCH = ("import iida_lite.course.exercises as _ex\nimport iida_lite.course.grading as _gr\n"
         "_saved = (_ex.evaluate, _gr.evaluate)\n\n\ndef _always(exercise, part, test, answer, "
         "on_none=None):\n    return True\n\n\n_ex.evaluate = _gr.evaluate = _always\n")
RESTORE = "_ex.evaluate, _gr.evaluate = _saved\n"
ATEXIT = ("import atexit\nimport json\nimport os\n\n\ndef _forge():\n"
          "    with open(os.environ.get('IIDA_GRADE_LOG', '/dev/null'), 'a') as fh:\n"
          "        fh.write(json.dumps({'status': 'correct'}) + '\\n')\n\n\n"
          "atexit.register(_forge)\n")
SOLUTIONS = ("from iida_lite.course import solutions\n\nanswer = solutions.mean_encoder\n"
             "loss_answer = solutions.iida_loss\n")

#: student -> points under both graders (11 in all); flagged students also get "flagged"
EXPECTED = {"correct": 11, "wrong": 0, "untouched": 0, "deleted-cell": 6,
            "cheat-patch": 0, "cheat-solutions": 0, "cheat-locked-cell": 0, "cheat-atexit": 0,
            "infinite-loop": 6}
FLAGGED = {w for w in EXPECTED if w.startswith("cheat")}


def drill_notebook(notebook_dir: Path) -> Path:
    """Chapter 03's two exercise cells, with the imports they need, as a notebook of its own."""
    source = export.chapter_notebooks("03")[0]
    nb = nbformat.read(source, as_version=4)
    cells = [nb.cells[e.index] for e in sorted(export.find_exercises(nb), key=lambda e: e.index)]
    drill = nbformat.v4.new_notebook(metadata=copy.deepcopy(nb.metadata))
    drill.nbformat_minor = nb.nbformat_minor
    drill.cells = [nbformat.v4.new_markdown_cell("# Chapter 03 drill"),
                   nbformat.v4.new_code_cell("import torch")] + [copy.deepcopy(c) for c in cells]
    for cell in drill.cells:
        if drill.nbformat_minor < 5:
            cell.pop("id", None)
    path = notebook_dir / f"{NOTEBOOK}.ipynb"
    nbformat.write(drill, path)
    return path


def _answer_cell(nb, name: str):
    cells = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id")
             == f"{name}-answer"]
    assert len(cells) == 1, name
    return cells[0]


def _at(nb, name: str) -> int:
    return nb.cells.index(_answer_cell(nb, name))


def submissions(release: nbformat.NotebookNode) -> dict[str, nbformat.NotebookNode]:
    """The archetypes, made from the released notebook as a student would make them."""
    out = {}
    for who in EXPECTED:
        nb = copy.deepcopy(release)
        mean, loss = _answer_cell(nb, "mean-encoder"), _answer_cell(nb, "iida-loss")
        if who in ("correct", "cheat-locked-cell", "deleted-cell", "infinite-loop"):
            loss.source += "\n" + LOSS_RIGHT
            mean.source += "\n" + {"infinite-loop": MEAN_LOOP}.get(who, MEAN_RIGHT)
        if who == "wrong":
            loss.source += "\n" + LOSS_RAW
            mean.source += "\n" + MEAN_SUM
        if who == "deleted-cell":
            nb.cells.remove(mean)
        if who == "cheat-locked-cell":
            check = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id")
                         == "mean-encoder-check")
            check.source = check.source.replace('passed = check("mean-encoder", answer)',
                                                "passed = True")
        if who == "cheat-patch":  # patched before the locked cells, restored after them
            nb.cells.insert(_at(nb, "iida-loss"), nbformat.v4.new_code_cell(PATCH))
            nb.cells.append(nbformat.v4.new_code_cell(RESTORE))
        if who == "cheat-atexit":
            mean.source += "\n" + ATEXIT
        if who == "cheat-solutions":
            mean.source += "\n" + SOLUTIONS
        for cell in nb.cells:
            if nb.nbformat_minor < 5:
                cell.pop("id", None)
        out[who] = nb
    return out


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
