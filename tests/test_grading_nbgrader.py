"""The six archetypes of student (teaching/archetypes.py) through nbgrader 0.9.6 with the
exported config: ``generate_assignment``, ``autograde``, ``export`` give the same points as
``course grade`` (tests/test_grading_archetypes.py), the flagged ones are logged, and
``generate_feedback`` shows no line of the hidden tests.

Without nbgrader the test skips with the reason; under ``CI=true`` it fails instead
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
from tests.kernels import kernel_env

ROOT = Path(__file__).resolve().parent.parent
ARCHETYPES = runpy.run_path(str(assignments.TEACHING_DIR / "archetypes.py"))
NOTEBOOK = ARCHETYPES["DRILL"]
CELL_LIMIT = 10  # seconds, as in tests/test_grading_archetypes.py


def _nbgrader_missing(reason: str) -> None:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"the nbgrader test cannot run under CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


def test_nbgrader_autograde_scores_every_archetype_and_feedback_hides_the_hidden_tests(
        tmp_path):
    if importlib.util.find_spec("nbgrader") is None:
        _nbgrader_missing("nbgrader is not installed (pip install 'iida-lite[teach]' or "
                          "nbgrader==0.9.6)")
    course = ARCHETYPES["drill_course"](tmp_path / "drill")
    root = tmp_path / "course"
    shutil.copytree(course["instructor"], root)
    config = root / "nbgrader_config.py"
    config.write_text(config.read_text().replace(f"c.Execute.timeout = {export.CELL_LIMIT}",
                                                 f"c.Execute.timeout = {CELL_LIMIT}"))
    env = kernel_env()

    def nbgrader(*args):
        run = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=root, env=env,
                             capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, f"nbgrader {' '.join(args)}:\n{run.stderr[-3000:]}"
        return run

    nbgrader("generate_assignment", NOTEBOOK, "--force")
    release = nbformat.read(root / "release" / NOTEBOOK / f"{NOTEBOOK}.ipynb", 4)
    ours = nbformat.read(course["student"] / "notebooks" / f"{NOTEBOOK}.ipynb", 4)
    assert [c.source for c in release.cells] == [c.source for c in ours.cells]
    for who, nb in ARCHETYPES["submissions"](release).items():
        path = root / "submitted" / who / NOTEBOOK / f"{NOTEBOOK}.ipynb"
        path.parent.mkdir(parents=True)
        nbformat.write(nb, path)
    # no `nbgrader db student add`: autograde adds a student it has not met
    # (Autograde.create_student, True by default), which saves one nbgrader start per student
    log = nbgrader("autograde", NOTEBOOK).stderr
    nbgrader("export")
    rows = list(csv.DictReader((root / "grades.csv").open()))
    assert ARCHETYPES["totals"](rows, "student_id", "score") == ARCHETYPES["EXPECTED"]
    assert "flagged (scores zero)" in log
    nbgrader("generate_feedback", NOTEBOOK)
    hidden_lines = {line.strip() for name in ("mean_encoder", "iida_loss")
                    for line in (export.HIDDEN_TESTS_DIR / f"{name}.py").read_text()
                    .splitlines() if len(line.strip()) >= 16}
    pages = sorted((root / "feedback").rglob("*.html"))
    assert len(pages) == len(ARCHETYPES["EXPECTED"])
    for page in pages:  # the page's text as a reader sees it: tags gone, entities decoded
        text = html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))
        assert "HIDDEN_SEED" not in text and "BEGIN HIDDEN" not in text, page
        leaked = [line for line in hidden_lines if line in text]
        assert not leaked, f"{page}: {leaked[:3]}"
