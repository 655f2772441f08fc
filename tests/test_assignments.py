"""Issue #18's done-means: export chapter 00, check that no reference survives in the student
version (nor any bytecode of it), that an untouched student copy runs without the solutions
module, and that an answer hard-coded to the public check's domain passes the public check and
fails the hidden tests. A crash, a timeout and a file that is not a notebook are reported and
grading goes on.

Whole submissions are graded through ``course grade`` and nbgrader in
``tests/test_grading_archetypes.py`` (six archetypes, both graders).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from iida_lite.course import assignments, export
from iida_lite.course.exercises import _CHECKS
from tests.kernels import kernel_env

ROOT = Path(__file__).resolve().parent.parent
CHAPTER, NOTEBOOK, EXERCISE = "00", "00_welcome", "slide-distance"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export")
    export.export(CHAPTER, out)
    return out


def _hard_coded_answer() -> str:
    """An answer fitted to the public check's inputs only.

    The public check draws fresh inputs on every call (so no list of its inputs can be
    memorised), from speeds 0.05-2 m/s and frictions 0.01-0.8. This answer is a table of
    distances over exactly that domain, looked up by interpolation in log-log space (exact
    inside it: the distance is a power law) and 0 outside: it passes the public check, and the
    hidden tests, which also slide faster pucks on grippier surfaces, catch it."""
    return ("import numpy as np\n\n"
            "_V = np.geomspace(0.05, 2.0, 40)\n"
            "_MU = np.geomspace(0.01, 0.8, 40)\n"
            "_TABLE = np.log(_V[:, None] ** 2 / (2 * _MU[None, :] * 9.81))\n\n\n"
            "def slide_distance(v, mu):\n"
            "    if not (_V[0] <= v <= _V[-1] and _MU[0] <= mu <= _MU[-1]):\n"
            "        return 0.0  # never seen by the public check\n"
            "    i = np.interp(np.log(v), np.log(_V), np.arange(40))\n"
            "    j = np.interp(np.log(mu), np.log(_MU), np.arange(40))\n"
            "    i0, j0 = min(int(i), 38), min(int(j), 38)\n"
            "    di, dj = i - i0, j - j0\n"
            "    t = _TABLE\n"
            "    log_d = ((1 - di) * (1 - dj) * t[i0, j0] + di * (1 - dj) * t[i0 + 1, j0]\n"
            "             + (1 - di) * dj * t[i0, j0 + 1] + di * dj * t[i0 + 1, j0 + 1])\n"
            "    return float(np.exp(log_d))\n\n\n"
            "answer = slide_distance")


def test_the_hard_coded_answer_passes_the_public_check_only():
    import runpy

    space: dict = {}
    exec(_hard_coded_answer(), space)  # noqa: S102 - our own synthetic submission
    _CHECKS[EXERCISE](space["answer"])  # the public check: passes, on fresh inputs
    assert space["answer"](5.0, 1.0) == 0.0  # outside the public domain
    hidden = runpy.run_path(str(assignments.HIDDEN_TESTS_DIR / "slide_distance.py"),
                            init_globals={"HIDDEN_SEED": export.hidden_seed("term", EXERCISE)})
    with pytest.raises(AssertionError):  # ExerciseError: the hidden tests catch it
        hidden["hidden_test"](space["answer"])


def _sources(paths) -> str:
    return "\n".join(c.source for p in paths for c in nbformat.read(p, 4).cells)


def _lines(text: str) -> set[str]:
    """Distinctive lines: stripped, at least 12 characters, not an import."""
    return {s for line in text.splitlines() if len(s := line.strip()) >= 12
            and not s.startswith(("import ", "from "))}


def test_the_student_version_holds_no_reference(exported):
    student = exported / "student"
    inst_nb = exported / "instructor" / "source" / NOTEBOOK / f"{NOTEBOOK}.ipynb"
    assert inst_nb.is_file() and (exported / "instructor" / "nbgrader_config.py").is_file()
    assert not (student / "iida_lite" / "course" / "solutions.py").exists()
    assert not list(student.rglob("solutions*")) and not list(student.rglob("*.pyc"))
    release = nbformat.read(student / "notebooks" / f"{NOTEBOOK}.ipynb", 4)
    graded = [c.metadata for c in release.cells if "nbgrader" in c.metadata]
    assert graded and all(m["deletable"] is False for m in graded)
    assert all(m["editable"] is False for m in graded if m["nbgrader"]["locked"])
    assert (student / "iida_lite" / "course" / "exercises.py").is_file()
    assert not (student / "teaching").exists()
    notebooks = _sources(sorted((student / "notebooks").glob("*.ipynb")))
    package = "\n".join(p.read_text() for p in (student / "iida_lite").rglob("*.py"))
    instructor = _sources([inst_nb])
    # what the repository shows students anyway (its notebooks, the public checks) is no secret
    public = _lines(_sources(export.chapter_notebooks(CHAPTER))) | _lines(
        Path(_CHECKS[EXERCISE].__code__.co_filename).read_text())
    secrets = {
        "reference": _lines(export.reference_source(EXERCISE)) - public,
        "hidden test": _lines(export.hidden_test_source(EXERCISE)) - public,
        "rubric": set().union(*(_lines(q.rubric) for q in assignments.load_questions()
                                if q.chapter == CHAPTER)) - public}
    for what, secret in secrets.items():
        assert secret and all(s in instructor for s in secret), (
            f"the instructor version should hold every {what} line")  # so this test can fail
        leaked = sorted(s for s in secret if s in notebooks or s in package)
        assert not leaked, f"{what} lines in the student version: {leaked}"


def test_an_untouched_student_copy_runs_without_the_solutions_module(exported):
    """Executed with the student package first on the path: no solutions module there."""
    nb_path = exported / "student" / "notebooks" / f"{NOTEBOOK}.ipynb"
    env = kernel_env()
    env["PYTHONPATH"] = str(exported / "student")
    code = ("import sys, nbformat, nbclient; nb = nbformat.read(sys.argv[1], 4); "
            "nbclient.NotebookClient(nb, timeout=300, kernel_name='python3').execute(); "
            "import iida_lite, importlib.util as u; "
            "assert u.find_spec('iida_lite.course.solutions') is None, 'solutions found'; "
            "assert iida_lite.__file__.startswith(sys.argv[2]), iida_lite.__file__; "
            "print('\\n'.join(o.get('text', '') for c in nb.cells if c.cell_type == 'code' "
            "for o in c.outputs))")
    out = subprocess.run([sys.executable, "-c", code, str(nb_path), str(exported / "student")],
                         env=env, cwd=nb_path.parent, capture_output=True, text=True,
                         timeout=400)
    assert out.returncode == 0, out.stderr[-3000:]
    assert f"Exercise '{EXERCISE}': not attempted" in out.stdout


def _tiny_instructor() -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3",
                                                            "display_name": "Python 3",
                                                            "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell("x = 1")]
    return nb


def test_a_crash_and_a_timeout_are_reported_and_grading_goes_on(tmp_path):
    crash = _tiny_instructor()
    crash.cells.append(nbformat.v4.new_code_cell("raise RuntimeError('broken on purpose')"))
    crash.cells.append(nbformat.v4.new_code_cell("y = 2"))
    nbformat.write(crash, tmp_path / "crash.ipynb")
    status, rows = export.grade_submission(tmp_path / "crash.ipynb", _tiny_instructor(), 120)
    assert status.startswith("crashed") and "broken on purpose" in status and rows == []
    slow = _tiny_instructor()
    slow.cells.append(nbformat.v4.new_code_cell("import time\ntime.sleep(600)"))
    nbformat.write(slow, tmp_path / "slow.ipynb")
    status, _ = export.grade_submission(tmp_path / "slow.ipynb", _tiny_instructor(), 15)
    assert status == "timed out after 15 s"
    (tmp_path / "junk.ipynb").write_text("not a notebook")
    status, _ = export.grade_submission(tmp_path / "junk.ipynb", _tiny_instructor(), 15)
    assert status.startswith("unreadable")
