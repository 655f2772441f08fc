"""Grading mode, the points table, the hidden tests and the export, without executing notebooks
(tests/test_assignments.py grades whole submissions)."""

from __future__ import annotations

from pathlib import Path

import nbformat
import numpy as np
import pytest

from iida_lite.course import assignments, exercises, export, grading


def _mode(monkeypatch, grading_on: bool, nbgrader: str | None = None):
    monkeypatch.setenv(grading.GRADE_ENV, "1" if grading_on else "0")
    if nbgrader is None:
        monkeypatch.delenv("NBGRADER_EXECUTION", raising=False)
    else:
        monkeypatch.setenv("NBGRADER_EXECUTION", nbgrader)


def _right(v, mu):
    return v**2 / (2 * mu * 9.81)


def _stub(v, mu):
    raise NotImplementedError


def test_grading_mode_scores_not_attempted_zero_by_raising(monkeypatch):
    _mode(monkeypatch, grading_on=True)
    for answer in (None, _stub):  # never a fallback to the reference: not attempted raises
        with pytest.raises(exercises.ExerciseError, match="not attempted"):
            exercises.check("slide-distance", answer)
    with pytest.raises(exercises.ExerciseError):
        exercises.check("slide-distance", lambda v, mu: v / mu)
    assert exercises.check("slide-distance", _right)
    assert not hasattr(grading, "record") and not hasattr(grading, "GRADE_LOG_ENV"), (
        "verdicts come from the locked cells' own outcomes, never from a file the kernel writes")


def test_nbgrader_autograde_and_validate_are_grading_mode(monkeypatch):
    monkeypatch.delenv(grading.GRADE_ENV, raising=False)
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    assert grading.grading_mode() and grading.submission_mode()
    monkeypatch.setenv("NBGRADER_EXECUTION", "validate")
    assert grading.grading_mode() and not grading.submission_mode()
    with pytest.raises(exercises.ExerciseError, match="not attempted"):
        exercises.check("slide-distance", None)  # validate no longer passes an unattempted one
    monkeypatch.setenv(grading.GRADE_ENV, "yes")
    with pytest.raises(ValueError, match="IIDA_GRADE"):
        grading.grading_mode()


def test_self_study_stays_friendly_without_the_solutions_module(monkeypatch, capsys):
    import sys

    _mode(monkeypatch, grading_on=False)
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


def _notebook_function(source: str, name: str):
    """A function compiled as a notebook cell is (ipykernel names cells' files so)."""
    space: dict = {}
    exec(compile(source, "/tmp/ipykernel_1/123.py", "exec"), space)  # noqa: S102
    return space[name]


@pytest.mark.parametrize("trick", ["evaluate", "check", "close", "allclose", "profile",
                                   "during-the-call"])
def test_the_seal_refuses_patched_grading_code(monkeypatch, trick):
    """The issue's trick (a fake evaluate, restored afterwards) and its relatives: a graded
    check raises TamperError while the patch is in place, and passes again once it is gone."""
    import sys

    import iida_lite.course
    from iida_lite.course import exercise_kit

    _mode(monkeypatch, grading_on=True)
    fake = _notebook_function("def fake(*args, **kwargs):\n    return True\n", "fake")
    answer = _right
    if trick == "evaluate":
        monkeypatch.setattr(exercises, "evaluate", fake)
        monkeypatch.setattr(grading, "evaluate", fake)
    elif trick == "check":
        monkeypatch.setattr(iida_lite.course, "check", fake)
        answer = None  # the real check below still meets the sealed package
    elif trick == "close":
        monkeypatch.setattr(exercise_kit, "close", fake)
    elif trick == "allclose":
        monkeypatch.setattr(np, "allclose", fake)
    elif trick == "profile":
        monkeypatch.setattr(sys, "getprofile", lambda: fake)
    else:  # the answer patches the checks' tools while it runs
        monkeypatch.setattr(np, "isclose", np.isclose)  # undone below
        def answer(v, mu):
            np.isclose = fake  # the check compares with it: it passes, the seal does not
            return v / mu

    with pytest.raises(grading.TamperError, match="flagged"):
        if trick in ("evaluate", "check"):
            grading.hidden_check("slide-distance", _right, lambda a: "ok")
        else:
            exercises.check("slide-distance", answer)
    monkeypatch.undo()
    _mode(monkeypatch, grading_on=True)
    assert exercises.check("slide-distance", _right)


def test_reference_answers_are_refused_when_a_submission_is_graded(monkeypatch):
    import inspect

    from iida_lite.course.exercise_kit import load_solutions

    solutions = load_solutions()
    wrapped = _notebook_function("def wrap(solutions):\n    return lambda v, mu: "
                                 "solutions.slide_distance(v, mu)\n", "wrap")(solutions)
    _mode(monkeypatch, grading_on=True)
    for answer, name, why in ((solutions.slide_distance, "slide-distance", "is the reference"),
                              (solutions.mean_encoder, "mean-encoder", "is the reference"),
                              (wrapped, "slide-distance", "calls the reference")):
        with pytest.raises(grading.TamperError, match=why):
            exercises.check(name, answer)
    # the same code written in the notebook is not refused: an honest answer can be that code
    copied = _notebook_function("G = 9.81\n" + inspect.getsource(solutions.slide_distance),
                                "slide_distance")
    assert exercises.check("slide-distance", copied)
    _mode(monkeypatch, grading_on=False, nbgrader="validate")  # a teacher validates the source
    assert exercises.check("slide-distance", solutions.slide_distance)


@pytest.mark.parametrize("source", [
    "import iida_lite.course.exercises as ex\nex.evaluate = lambda *a, **k: True",
    "from iida_lite.course import grading",
    "from iida_lite.course import solutions\nanswer = solutions.mean_encoder",
    "import atexit\natexit.register(print)",
    "np.isclose = lambda *a, **k: True",
    "lib = np\nlib.isclose = lambda *a, **k: True",
    "import iida_lite\ncourse = iida_lite.course\ncourse.check = lambda *a: True",
    "exec(open('answer.txt').read())",
    "run = exec",
    "put = setattr\nput(np.isclose, 'x', 1)",
    "x = getattr(f, '__globals__')",
    "import os\nos.environ['IIDA_GRADE'] = '0'",
    "from os import environ\nenviron.update(X='0')",
    "%env IIDA_GRADE=0\nanswer = None",
    "%%bash\necho hi",
    "import os\nos.environ.pop('NBGRADER_EXECUTION')",
    "np.all = np.any",
    "%time pass\nimport ctypes",
    "!echo hi",
    "from IPython import get_ipython as shell\nshell().input_transformers_post.append(str)",
    "import sys\n\ndef f():\n    return sys._getframe(1).f_globals",
    "from sys import _getframe",
    "from inspect import getargvalues, currentframe",
    "import builtins\nbuiltins.isinstance = lambda *a: True",
    "def f(x):\n    return x.__globals__",
    "import sys as interpreter\ninterpreter.modules.pop('x')",
    "answer = iida_lite.course.registry.load_solutions().slide_distance",
])
def test_the_audit_flags_every_known_trick(source):
    from iida_lite.course.integrity import audit_source

    flags, _ = audit_source(source, {"np"})
    assert flags, source


@pytest.mark.parametrize("source", [
    "plt.rcParams['figure.figsize'] = (6, 4)",
    "torch.backends.cudnn.deterministic = True",
    "import os\nprint(os.environ.get('HOME'))",
    "time = np.linspace(0, 1, 5)\ntime[0] = 1.0",
    "cfg = {}\nvars(cfg)\nsetattr(cfg, 'k', 1)",
    "import gc\nimport pickle\ngc.collect()",
    "with open('notes.txt') as fh:\n    text = fh.read()",
    "%timeit sum(range(10))",
    "%%time\nx = sum(range(10))",
    "np.mean?",
    "%load_ext autoreload\n%config InlineBackend.figure_format = 'png'",
    "from IPython.display import display, clear_output",
    "import os\nprint('HOME' in os.environ)",
    "name = getattr(fn, '__name__', 'f')",
    "stats.max = 3\nns.equal = True",
    "class A(torch.nn.Module):\n    def __init__(self):\n        super().__init__()\n"
    "        self.__dict__['x'] = 1",
])
def test_the_audit_never_flags_ordinary_code(source):
    """Honest code that touches library state, files or the environment for reading is at most
    noted for the teacher to look at; it never zeroes a notebook."""
    from iida_lite.course.integrity import audit_source

    flags, _ = audit_source(source, {"np", "torch", "plt", "time"})
    assert flags == [], (source, flags)


def test_the_audit_passes_honest_answers():
    """The reference answers (written as a student would) and code of the course's kind."""
    from iida_lite.course.exercise_kit import load_solutions
    from iida_lite.course.integrity import audit_cells, audit_source

    text = Path(load_solutions().__file__).read_text()
    assert audit_source(text, {"np", "torch", "mujoco", "nn", "data"}) == ([], [])
    honest = ("class Enc(torch.nn.Module):\n    def __init__(self, c):\n"
              "        super().__init__()\n        setattr(self, 'lin', torch.nn.Linear(c, 2))\n"
              "    def forward(self, x):\n        self.seen = x.shape\n"
              "        return torch.stack([x]).mean(1)\n\n\nmodel.eval()\nanswer = Enc")
    assert audit_source(honest, {"torch", "np"})[0] == []
    # the course's own cells are never audited, however they are written
    assert audit_cells(["import os\nos.environ['X'] = '1'", "x = 1"],
                       ["import os\nos.environ['X'] = '1'"]) == ([], [])


def test_every_registered_check_has_points_and_a_chapter():
    """A new exercise fails here until it is given points in course/assignments.py."""
    assert export.missing_points() == []
    assert set(assignments.EXERCISES) == set(exercises._CHECKS), "points for a removed check"
    notebooks = {p.name[:2] for p in export.chapter_notebooks("all")}
    assert {e.chapter for e in assignments.EXERCISES.values()} <= notebooks
    with pytest.raises(KeyError, match="no points"):
        assignments.max_points("no-such-exercise", "public")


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
    assert prepared.flags == ("locked cell edited: slide-distance-check",)
    untouched = export.prepare_submission(export.student_notebook(inst), inst)
    assert untouched.edited == () and untouched.missing == () and untouched.flags == ()
    sub = export.student_notebook(inst)
    sub.cells = [c for c in sub.cells
                 if c.metadata.get("nbgrader", {}).get("grade_id") != "slide-distance-answer"]
    assert export.prepare_submission(sub, inst).answers_missing == ("slide-distance-answer",)
    # a copied answer cell (JupyterLab copies its id) is kept as code; a copied check flags
    import copy

    sub = export.student_notebook(inst)
    ids = [c.metadata.get("nbgrader", {}).get("grade_id") for c in sub.cells]
    answer_at, check_at = ids.index("slide-distance-answer"), ids.index("slide-distance-check")
    sub.cells.insert(answer_at + 1, copy.deepcopy(sub.cells[answer_at]))
    kept = export.prepare_submission(sub, inst)
    assert kept.flags == () and len(kept.nb.cells) == len(sub.cells)
    fake = copy.deepcopy(sub.cells[check_at + 1])
    fake.source = "pass"
    sub.cells.append(fake)
    assert export.prepare_submission(sub, inst).flags == (
        "grade_id repeated: slide-distance-check",)


def test_strip_regions_matches_nbgrader_conventions():
    code = "x = 1\n    ### BEGIN SOLUTION\n    y = 2\n    ### END SOLUTION\nz = 3"
    assert export.strip_regions(code, markdown=False) == "x = 1\n    \nz = 3"
    assert export.strip_regions("a\n### BEGIN SOLUTION\nrubric\n### END SOLUTION",
                                markdown=True) == "a\nYOUR ANSWER HERE"
    assert export.strip_regions("t\n### BEGIN HIDDEN TESTS\nh\n### END HIDDEN TESTS\nu",
                                markdown=False) == "t\nu"
    assert export.strip_regions("t\n### BEGIN SOLUTION\ns\n### END SOLUTION\n### BEGIN HIDDEN "
                                "TESTS\nh\n### END HIDDEN TESTS", markdown=False,
                                hidden_only=True) == "t\n### BEGIN SOLUTION\ns\n### END SOLUTION"
    with pytest.raises(ValueError, match="not closed"):
        export.strip_regions("### BEGIN SOLUTION\nx", markdown=False)


def test_export_refuses_a_foreign_folder_the_repository_and_an_unknown_chapter(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError):
        export.export("00", tmp_path)
    for inside in (export.REPO_DIR / "handout", export.REPO_DIR):
        with pytest.raises(ValueError, match="inside the repository"):
            export.export("00", inside)
    assert not (export.REPO_DIR / "handout").exists()
    with pytest.raises(ValueError, match="chapter"):
        export.chapter_notebooks("42")


def test_self_study_does_not_count_the_reference_answer(monkeypatch, capsys):
    """Issue #32's shortcut: ``from iida_lite.course import solutions`` used to pass every check
    in the self-study repository. The reference itself, and an answer that calls it, are now
    reported as not the student's and not counted; the same code written out still is."""
    import inspect

    from iida_lite.course.exercise_kit import load_solutions

    _mode(monkeypatch, grading_on=False)
    solutions = load_solutions()
    wrapped = _notebook_function("def wrap(solutions):\n    return lambda v, mu: "
                                 "solutions.slide_distance(v, mu)\n", "wrap")(solutions)
    assert exercises.check("slide-distance", solutions.slide_distance) is False
    out = " ".join(capsys.readouterr().out.split())
    assert "reference answer" in out and "not yours" in out and "correct" not in out
    assert exercises.check("mean-encoder", solutions.mean_encoder) is False
    assert exercises.check("slide-distance", wrapped) is False
    out = " ".join(capsys.readouterr().out.split())
    assert "calls the course's reference answer" in out and "correct" not in out
    copied = _notebook_function("G = 9.81\n" + inspect.getsource(solutions.slide_distance),
                                "slide_distance")
    assert exercises.check("slide-distance", copied) is True


def test_the_references_load_without_leaving_bytecode(tmp_path):
    """A copy of the package made after a teacher's session must not carry solutions.*.pyc."""
    import importlib.util
    import subprocess
    import sys

    from iida_lite.course import exercise_kit

    source = Path(exercise_kit.__file__).with_name("solutions.py")
    cached = Path(importlib.util.cache_from_source(str(source)))
    cached.unlink(missing_ok=True)
    code = ("from iida_lite.course.exercise_kit import load_solutions; "
            "from iida_lite.course import exercises; "
            "assert load_solutions().slide_distance(1.0, 0.5) > 0; "
            "exercises.check('slide-distance', None)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "reference solution passes" in " ".join(run.stdout.split())
    assert not cached.exists(), f"{cached} was written"


def test_the_nbgrader_plugin_scores_as_course_grade():
    """A graded cell with no printed verdict gets its error first (nbgrader stops at the first
    error or result it meets); a warning (stderr) becomes ordinary output."""
    from iida_lite.course.nbgrader_plugin import ZeroFlagged

    meta = {"nbgrader": {"grade": True, "grade_id": "slide-distance-check", "locked": True,
                         "points": 1, "solution": False, "schema_version": 3}}
    silent = nbformat.v4.new_code_cell("check(...)", metadata=meta)
    silent.outputs = [nbformat.v4.new_output("execute_result", data={"text/plain": "False"})]
    warned = nbformat.v4.new_code_cell("check(...)", metadata=meta)
    warned.outputs = [nbformat.v4.new_output("stream", name="stderr", text="UserWarning: x\n"),
                      nbformat.v4.new_output("stream", name="stdout", text=(
                          "Exercise 'slide-distance': correct. Fine.\n"))]
    nb = nbformat.v4.new_notebook()
    nb.cells = [silent, warned]
    ZeroFlagged().preprocess(nb, {})
    assert silent.outputs[0]["output_type"] == "error" and silent.outputs[0]["ename"] == \
        "NoVerdict"
    assert [o["output_type"] for o in warned.outputs] == ["stream", "stream"]
    assert {o["name"] for o in warned.outputs} == {"stdout"}
