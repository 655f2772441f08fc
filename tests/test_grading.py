"""Grading mode, the points table, the hidden tests and the export, without executing notebooks
(tests/test_assignments.py grades whole submissions)."""

from __future__ import annotations

import json
import runpy

import nbformat
import numpy as np
import pytest

from iida_lite.course import assignments, exercises, export, grading


def _log(tmp_path, monkeypatch, grading_on: bool):
    log = tmp_path / "log.jsonl"
    monkeypatch.setenv(grading.GRADE_LOG_ENV, str(log))
    monkeypatch.setenv(grading.GRADE_ENV, "1" if grading_on else "0")
    monkeypatch.delenv("NBGRADER_EXECUTION", raising=False)
    return log


def _right(v, mu):
    return v**2 / (2 * mu * 9.81)


def _stub(v, mu):
    raise NotImplementedError


def test_grading_mode_scores_not_attempted_zero_and_logs_every_verdict(tmp_path, monkeypatch):
    log = _log(tmp_path, monkeypatch, grading_on=True)
    for answer in (None, _stub):  # never a fallback to the reference: not attempted raises
        with pytest.raises(exercises.ExerciseError, match="not attempted"):
            exercises.check("slide-distance", answer)
    with pytest.raises(exercises.ExerciseError):
        exercises.check("slide-distance", lambda v, mu: v / mu)
    assert exercises.check("slide-distance", _right)
    rows = grading.read_log(log)
    assert [(r["status"], r["points"]) for r in rows] == [
        ("not attempted", 0), ("not attempted", 0), ("wrong", 0), ("correct", 1)]
    assert {r["max_points"] for r in rows} == {assignments.max_points("slide-distance",
                                                                      "public")}
    assert all(json.loads(line) for line in log.read_text().splitlines())


def test_nbgrader_autograde_is_grading_mode(monkeypatch):
    monkeypatch.delenv(grading.GRADE_ENV, raising=False)
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    assert grading.grading_mode()
    monkeypatch.setenv("NBGRADER_EXECUTION", "validate")
    assert not grading.grading_mode()
    monkeypatch.setenv(grading.GRADE_ENV, "yes")
    with pytest.raises(ValueError, match="IIDA_GRADE"):
        grading.grading_mode()


def test_self_study_stays_friendly_without_the_solutions_module(tmp_path, monkeypatch,
                                                                capsys):
    import sys

    _log(tmp_path, monkeypatch, grading_on=False)
    assert exercises.check("slide-distance", None) is False
    assert "reference solution passes" in " ".join(capsys.readouterr().out.split())
    import iida_lite.course

    monkeypatch.setitem(sys.modules, "iida_lite.course.solutions", None)  # as if deleted
    monkeypatch.delattr(iida_lite.course, "solutions", raising=False)
    assert exercises.check("slide-distance", None) is False
    assert exercises.check("slide-distance", _stub) is False
    out = capsys.readouterr().out
    assert "not attempted" in out and "reference" not in out
    with pytest.raises(exercises.ExerciseError):  # a wrong answer still gets its hint
        exercises.check("slide-distance", lambda v, mu: v / mu)


def test_every_registered_check_has_points_and_a_chapter():
    """A new exercise fails here until it is given points in course/assignments.py."""
    assert export.missing_points() == []
    assert set(assignments.EXERCISES) == set(exercises._CHECKS), "points for a removed check"
    notebooks = {p.name[:2] for p in export.chapter_notebooks("all")}
    assert {e.chapter for e in assignments.EXERCISES.values()} <= notebooks
    with pytest.raises(KeyError, match="no points"):
        assignments.max_points("no-such-exercise", "public")


def _wrong(name):
    """An answer of the right kind that is wrong for every hidden test."""
    import torch

    if name == "mean-encoder":
        class Sum(torch.nn.Module):
            def __init__(self, c, latent=8, hidden=256):
                super().__init__()
                self.lin = torch.nn.Linear(c, latent)

            def forward(self, context):
                return self.lin(context).sum(1) * context[:1, :1, :1].mean()

        return Sum
    return lambda *args: np.zeros(1)


@pytest.mark.parametrize("name", sorted(assignments.EXERCISES))
def test_hidden_tests_pass_the_reference_and_fail_a_wrong_answer(name):
    from iida_lite.course import solutions

    text = export.hidden_test_source(name)
    assert text is not None, f"{name} has no hidden tests"
    test = runpy.run_path(str(assignments.HIDDEN_TESTS_DIR / f"{name.replace('-', '_')}.py"))
    assert test["hidden_test"](getattr(solutions, name.replace("-", "_")))
    with pytest.raises(Exception):  # noqa: B017 - any failure counts: wrong answers vary
        test["hidden_test"](_wrong(name))


def test_every_chapter_has_one_or_two_written_questions():
    asked = assignments.load_questions()
    for chapter in {p.name[:2] for p in export.chapter_notebooks("all")}:
        assert 1 <= sum(q.chapter == chapter for q in asked) <= 2, chapter


def test_every_notebook_exports_with_its_exercises_points_and_questions():
    for path in export.chapter_notebooks("all"):
        nb = nbformat.read(path, as_version=4)
        names = [e.name for e in export.find_exercises(nb)]
        inst = export.instructor_notebook(nb, path.name[:2])
        nbformat.validate(inst)
        meta = [c.metadata["nbgrader"] for c in inst.cells if "nbgrader" in c.metadata]
        ids = [m["grade_id"] for m in meta]
        assert len(ids) == len(set(ids)), f"{path.name}: repeated grade_id"
        for name in names:
            assert f"{name}-answer" in ids and f"{name}-check" in ids, path.name
        points = sum(m.get("points", 0) for m in meta)
        want = sum(assignments.EXERCISES[n].public + assignments.EXERCISES[n].hidden
                   for n in names) + sum(q.points for q in assignments.load_questions()
                                         if q.chapter == path.name[:2])
        assert points == want, path.name
        student = export.student_notebook(inst)
        text = "\n".join(c.source for c in student.cells)
        assert "BEGIN SOLUTION" not in text and "HIDDEN TESTS" not in text
        assert "_solutions" not in text and "Rubric" not in text


def test_an_edited_or_deleted_locked_cell_is_found_and_restored():
    nb = nbformat.read(export.chapter_notebooks("00")[0], as_version=4)
    inst = export.instructor_notebook(nb, "00")
    sub = export.student_notebook(inst)
    check = next(c for c in sub.cells
                 if c.metadata.get("nbgrader", {}).get("grade_id") == "slide-distance-check")
    check.source = "passed = True"
    sub.cells = [c for c in sub.cells
                 if c.metadata.get("nbgrader", {}).get("grade_id") != "slide-distance-hidden"]
    prepared = export.prepare_submission(sub, inst)
    assert prepared.edited == ("slide-distance-check",)
    assert prepared.missing == ("slide-distance-hidden",)
    restored = next(c for c in prepared.nb.cells
                    if c.metadata.get("nbgrader", {}).get("grade_id") == "slide-distance-check")
    assert 'check("slide-distance", answer)' in restored.source
    untouched = export.prepare_submission(export.student_notebook(inst), inst)
    assert untouched.edited == () and untouched.missing == ()


def test_strip_regions_matches_nbgrader_conventions():
    code = "x = 1\n    ### BEGIN SOLUTION\n    y = 2\n    ### END SOLUTION\nz = 3"
    assert export.strip_regions(code, markdown=False) == "x = 1\n    \nz = 3"
    assert export.strip_regions("a\n### BEGIN SOLUTION\nrubric\n### END SOLUTION",
                                markdown=True) == "a\nYOUR ANSWER HERE"
    assert export.strip_regions("t\n### BEGIN HIDDEN TESTS\nh\n### END HIDDEN TESTS\nu",
                                markdown=False) == "t\nu"
    with pytest.raises(ValueError, match="not closed"):
        export.strip_regions("### BEGIN SOLUTION\nx", markdown=False)


def test_export_refuses_a_foreign_folder_and_an_unknown_chapter(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError):
        export.export("00", tmp_path)
    with pytest.raises(ValueError, match="chapter"):
        export.chapter_notebooks("42")
