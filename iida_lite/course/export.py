"""Student and instructor versions of the course from one source, and grading a class.

``python -m iida_lite course export --chapter 00 --out DIR`` writes

* ``DIR/instructor/``: an nbgrader course folder, ``source/<notebook>/<notebook>.ipynb`` plus
  ``nbgrader_config.py``. Every exercise cell becomes an nbgrader solution cell whose solution
  region holds the reference answer (read from ``iida_lite/course/solutions.py`` by name),
  followed by a locked test cell with the public check and its points and a locked test cell
  whose ``### BEGIN HIDDEN TESTS`` block inlines ``teaching/hidden_tests/<name>.py``. Each
  chapter's written questions (``teaching/questions.toml``) go before its summary as a locked
  prompt and a manually graded answer cell whose solution region is the rubric.
* ``DIR/student/``: the same notebooks with every solution region and hidden test block removed
  (exactly what ``nbgrader generate_assignment`` gives with this config) and the package without
  its solutions module; untouched exercises run and report "not attempted".

Exercise cells are found by their ``check("<name>", answer)`` call, so the export follows the
notebooks as they are; the points come from ``iida_lite.course.assignments``.

``python -m iida_lite course grade SUBMISSIONS --out grades.csv`` executes every submitted
notebook (``SUBMISSIONS/<student>/**/<notebook>.ipynb``) in grading mode and smoke mode with a
time limit, after putting the instructor's locked cells (hidden tests included) back in place,
and writes one row per student and exercise part. A crash, a timeout or an edited locked cell is
reported in the row's ``notebook_status`` and never stops the other submissions.
"""

from __future__ import annotations

import ast
import copy
import csv
import inspect
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import nbformat

from iida_lite.checks import UnknownNameError
from iida_lite.course.assignments import (
    EXERCISES,
    HIDDEN_TESTS_DIR,
    QUESTIONS_FILE,
    load_questions,
    max_points,
)
from iida_lite.course.grading import GRADE_ENV, GRADE_LOG_ENV, read_log
from iida_lite.io import atomic_path
from iida_lite.paths import REPO_DIR

NOTEBOOK_DIR = REPO_DIR / "notebooks"
SOLUTIONS_FILE = REPO_DIR / "iida_lite" / "course" / "solutions.py"
BEGIN_SOLUTION, END_SOLUTION = "### BEGIN SOLUTION", "### END SOLUTION"
BEGIN_HIDDEN, END_HIDDEN = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
TEXT_STUB = "YOUR ANSWER HERE"
# what the student version (and nbgrader, with the config below) leaves of a code solution: the
# notebook's own stub stays above the region, so nothing needs to replace the reference
NBGRADER_CONFIG = '''\
# nbgrader configuration written by `python -m iida_lite course export`.
c = get_config()  # noqa: F821
# The exercise cells keep their own stub above the solution region: the region goes away.
c.ClearSolutions.code_stub = {"python": ""}
c.ClearSolutions.text_stub = "YOUR ANSWER HERE"
# Smoke-mode notebooks finish in a few minutes; a stuck one is stopped.
c.Execute.timeout = 600
'''
# Copied into the student version beside the notebooks (the package minus its solutions, and
# the docs the README and the chapters link, minus the teacher's guide).
STUDENT_FILES = ("iida_lite", "data", "docs", "pyproject.toml", "requirements.txt", "README.md")
TEACHER_ONLY = ("teaching.md",)


@dataclass(frozen=True)
class ExerciseCell:
    """Where an exercise sits in a notebook: cell ``index``, the check call's statement lines
    ``first..last`` (1-based, in the cell), and ``target``, the variable the check is given."""

    name: str
    index: int
    first: int
    last: int
    target: str


def chapter_notebooks(chapter: str, notebook_dir: Path = NOTEBOOK_DIR) -> list[Path]:
    """The notebooks of ``chapter`` (two digits, e.g. ``"03"``), or of every chapter (``"all"``).

    Raises ``ValueError`` for a chapter without a notebook."""
    found = sorted(notebook_dir.glob("[0-9][0-9]_*.ipynb"))
    if chapter == "all":
        return found
    picked = [p for p in found if p.name[:2] == chapter]
    if not picked:
        raise ValueError(f"no notebook of chapter {chapter!r} in {notebook_dir}; chapters: "
                         f"{sorted({p.name[:2] for p in found})} or 'all'")
    return picked


def find_exercises(nb: nbformat.NotebookNode) -> list[ExerciseCell]:
    """Every top-level ``... check("<name>", answer)`` statement of the notebook's code cells."""
    out = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code" or "check(" not in cell.source:
            continue
        try:
            tree = ast.parse(cell.source)
        except SyntaxError:
            continue
        for stmt in tree.body:
            for node in ast.walk(stmt):
                if (isinstance(node, ast.Call) and _called(node) == "check" and node.args
                        and isinstance(node.args[0], ast.Constant)
                        and isinstance(node.args[0].value, str)):
                    if len(node.args) != 2 or not isinstance(node.args[1], ast.Name):
                        raise ValueError(f"cell {i}: check({node.args[0].value!r}, ...) must "
                                         "be given one variable, e.g. check(name, answer)")
                    out.append(ExerciseCell(node.args[0].value, i, stmt.lineno,
                                            stmt.end_lineno, node.args[1].id))
    return out


def _called(call: ast.Call) -> str:
    f = call.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""


def reference_source(name: str) -> str:
    """Source text of exercise ``name``'s reference in ``iida_lite/course/solutions.py``."""
    # imported here: only the instructor's export reads the solutions module
    from iida_lite.course import solutions

    attr = name.replace("-", "_")
    if not hasattr(solutions, attr):
        raise UnknownNameError(f"exercise {name!r} has no reference {attr!r} in {SOLUTIONS_FILE}")
    obj = getattr(solutions, attr)
    try:
        return inspect.getsource(obj)
    except (TypeError, OSError):  # e.g. a class built by a factory function: show the module
        return SOLUTIONS_FILE.read_text()


def hidden_test_source(name: str) -> str | None:
    """Text of ``teaching/hidden_tests/<name>.py``; None when the exercise has no hidden points.

    Raises ``FileNotFoundError`` when it has hidden points but no file."""
    if max_points(name, "hidden") == 0:
        return None
    path = HIDDEN_TESTS_DIR / f"{name.replace('-', '_')}.py"
    if not path.is_file():
        raise FileNotFoundError(f"exercise {name!r} has hidden points but no hidden tests at "
                                f"{path}")
    return path.read_text()


def _meta(grade_id: str, *, solution: bool, grade: bool, locked: bool,
          points: int | None = None) -> dict:
    meta = {"grade": grade, "grade_id": grade_id, "locked": locked, "schema_version": 3,
            "solution": solution}
    if points is not None:
        meta["points"] = points
    return {"nbgrader": meta}


def _cell(nb: nbformat.NotebookNode, kind: str, source: str, metadata: dict):
    make = nbformat.v4.new_code_cell if kind == "code" else nbformat.v4.new_markdown_cell
    cell = make(source, metadata=metadata)
    if nb.nbformat_minor < 5:  # cell ids arrived with nbformat 4.5
        cell.pop("id", None)
    return cell


def instructor_notebook(nb: nbformat.NotebookNode, chapter: str,
                        questions_file: Path = QUESTIONS_FILE) -> nbformat.NotebookNode:
    """The instructor version of one notebook (see the module docstring); ``nb`` is unchanged.

    Raises ``KeyError`` for an exercise without points or reference."""
    nb = copy.deepcopy(nb)
    found = find_exercises(nb)
    names = [e.name for e in found]
    if len(set(names)) != len(names):
        raise ValueError(f"an exercise is checked twice in one notebook: {names}")
    for ex in reversed(found):  # from the end, so earlier cell indices stay valid
        cell = nb.cells[ex.index]
        lines = cell.source.split("\n")
        check_lines = lines[ex.first - 1:ex.last]
        shown = "\n".join("#     " + line if line else "#"
                          for line in reference_source(ex.name).rstrip().split("\n"))
        region = [BEGIN_SOLUTION,
                  f"# The reference answer (iida_lite/course/solutions.py):\n{shown}",
                  "from iida_lite.course import solutions as _solutions  # instructor version",
                  f"{ex.target} = _solutions.{ex.name.replace('-', '_')}", END_SOLUTION]
        cell.source = "\n".join(lines[:ex.first - 1] + region + lines[ex.last:]).rstrip()
        cell.metadata.update(_meta(f"{ex.name}-answer", solution=True, grade=False,
                                   locked=False))
        new = [_cell(nb, "code", "\n".join(
            [f'# Public check of "{ex.name}" (a locked cell: it is graded as it stands)',
             "from iida_lite.course import check", ""] + check_lines),
            _meta(f"{ex.name}-check", solution=False, grade=True, locked=True,
                  points=max_points(ex.name, "public")))]
        hidden = hidden_test_source(ex.name)
        if hidden is not None:
            new.append(_cell(nb, "code", "\n".join(
                [f'# Hidden tests of "{ex.name}": they run when your notebook is graded.',
                 BEGIN_HIDDEN, hidden.rstrip(), "",
                 "from iida_lite.course.grading import hidden_check",
                 # assigned: nbgrader would read a printed True as a partial score
                 "", f'passed_hidden = hidden_check("{ex.name}", {ex.target}, hidden_test)',
                 END_HIDDEN]),
                _meta(f"{ex.name}-hidden", solution=False, grade=True, locked=True,
                      points=max_points(ex.name, "hidden"))))
        nb.cells[ex.index + 1:ex.index + 1] = new
    asked = [q for q in load_questions(questions_file) if q.chapter == chapter]
    if asked:
        at = next((i for i, c in enumerate(nb.cells) if c.cell_type == "markdown"
                   and c.source.lstrip().lower().startswith("## summary")), len(nb.cells))
        cells = [_cell(nb, "markdown", "## Written questions\nAnswer in the cell below each "
                       "question, in your own words, from what *your* run of this notebook "
                       "shows.", {})]
        for k, q in enumerate(asked, 1):
            cells.append(_cell(nb, "markdown", f"**Question {k}** ({q.points} points). "
                               f"{q.prompt}", _meta(f"{q.grade_id}-prompt", solution=False,
                                                    grade=False, locked=True)))
            cells.append(_cell(nb, "markdown", "\n".join(
                [BEGIN_SOLUTION, "**Rubric (instructor version only)**", "", q.rubric.rstrip(),
                 END_SOLUTION]), _meta(q.grade_id, solution=True, grade=True, locked=False,
                                       points=q.points)))
        nb.cells[at:at] = cells
    return nb


def strip_regions(source: str, markdown: bool) -> str:
    """What the student sees of a cell: each solution region replaced by the stub (nothing for
    code, ``YOUR ANSWER HERE`` for text), each hidden test block removed — as nbgrader's
    ``ClearSolutions`` and ``ClearHiddenTests`` do with the exported config."""
    out, inside = [], None
    for line in source.split("\n"):
        if inside is None and (BEGIN_SOLUTION in line or BEGIN_HIDDEN in line):
            inside = END_SOLUTION if BEGIN_SOLUTION in line else END_HIDDEN
            if inside == END_SOLUTION:
                out.append(line[:len(line) - len(line.lstrip())] + (TEXT_STUB if markdown
                                                                    else ""))
        elif inside is not None:
            if inside in line:
                inside = None
        else:
            out.append(line)
    if inside is not None:
        raise ValueError(f"a region is not closed ({inside!r} missing) in:\n{source}")
    return "\n".join(out)


def student_notebook(instructor: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """The student version of an instructor notebook: no reference, no hidden test, no rubric."""
    nb = copy.deepcopy(instructor)
    for cell in nb.cells:
        cell.source = strip_regions(cell.source, cell.cell_type == "markdown")
    return nb


def export(chapter: str, out: Path, notebook_dir: Path = NOTEBOOK_DIR) -> dict[str, Path]:
    """Write ``out/instructor/`` and ``out/student/`` for ``chapter`` (or ``"all"``).

    Returns the two folders. Raises ``FileExistsError`` when ``out`` holds a previous export
    of something else (a folder that is not empty and has no ``instructor/``)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "instructor").is_dir():
        raise FileExistsError(f"{out} is not empty and is not an earlier export; choose another "
                              "--out")
    paths = chapter_notebooks(chapter, notebook_dir)
    versions = {p: instructor_notebook(nbformat.read(p, as_version=4), p.name[:2])
                for p in paths}  # everything is built before anything is written
    inst, stud = out / "instructor", out / "student"
    for p, nb in versions.items():
        _write_nb(inst / "source" / p.stem / p.name, nb)
        _write_nb(stud / "notebooks" / p.name, student_notebook(nb))
    _write_text(inst / "nbgrader_config.py", NBGRADER_CONFIG)
    for name in STUDENT_FILES:
        src, dst = REPO_DIR / name, stud / name
        if dst.is_dir():
            shutil.rmtree(dst)
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns(
                "__pycache__", "*.pyc", "*.lock", ".*", SOLUTIONS_FILE.name, *TEACHER_ONLY))
        elif src.is_file():
            shutil.copy2(src, dst)
    return {"instructor": inst, "student": stud}


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def _write_nb(path: Path, nb: nbformat.NotebookNode) -> None:
    nbformat.validate(nb)
    _write_text(path, nbformat.writes(nb) + "\n")


# --------------------------------------------------------------------------- grading a class

@dataclass(frozen=True)
class Prepared:
    """A submission ready to run: the notebook to execute and the locked cells found edited."""

    nb: nbformat.NotebookNode
    edited: tuple[str, ...]
    missing: tuple[str, ...]


def prepare_submission(submitted: nbformat.NotebookNode,
                       instructor: nbformat.NotebookNode) -> Prepared:
    """Put the instructor's locked cells (hidden tests included) back into a submission.

    A locked cell is found by its nbgrader ``grade_id``; one whose source differs from the
    student version counts as edited, one that is gone as missing (its points are lost)."""
    locked = {c.metadata["nbgrader"]["grade_id"]: c for c in instructor.cells
              if c.metadata.get("nbgrader", {}).get("locked")}
    nb = copy.deepcopy(submitted)
    seen, edited = set(), []
    for i, cell in enumerate(nb.cells):
        gid = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if gid not in locked or gid in seen:
            continue
        seen.add(gid)
        want = locked[gid]
        if cell.source.strip() != strip_regions(want.source,
                                                want.cell_type == "markdown").strip():
            edited.append(gid)
        nb.cells[i] = copy.deepcopy(want)
    return Prepared(nb, tuple(edited), tuple(sorted(set(locked) - seen)))


def execute_notebook(path: str, timeout: str) -> None:
    """Run the notebook at ``path`` in place, errors allowed (the grading subprocess's job)."""
    import nbclient  # only the grading subprocess executes notebooks

    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=int(float(timeout)), allow_errors=True,
                                     kernel_name="python3",
                                     resources={"metadata": {"path": str(Path(path).parent)}})
    try:
        client.execute()
    finally:
        nbformat.write(nb, path)


def _errors(nb: nbformat.NotebookNode) -> list[tuple[int, str, str]]:
    """``(cell index, grade_id or "", "Name: message")`` of every error output."""
    out = []
    for i, cell in enumerate(nb.cells):
        for o in cell.get("outputs", []):
            if o.get("output_type") == "error":
                gid = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id", "")
                out.append((i, gid, f"{o.get('ename')}: {o.get('evalue')}"))
    return out


def grade_submission(path: Path, instructor: nbformat.NotebookNode, time_limit: float,
                     smoke: bool = True) -> tuple[str, list[dict]]:
    """Grade one submitted notebook; returns ``(notebook status, rows)`` with one row per
    exercise part and written question. Never raises for a broken submission."""
    expected = [(e.name, part) for e in find_exercises(instructor) for part in ("public",
                                                                                 "hidden")
                if max_points(e.name, part) > 0]
    try:
        prepared = prepare_submission(nbformat.read(path, as_version=4), instructor)
    except Exception as err:  # not a notebook at all: every point is lost, others go on
        prepared, status = None, f"unreadable ({type(err).__name__}: {err})"
    verdicts: list[dict] = []
    executed = None
    if prepared is not None:
        problems = [f"locked cell edited: {g}" for g in prepared.edited]
        problems += [f"locked cell missing: {g}" for g in prepared.missing]
        with tempfile.TemporaryDirectory(prefix="iida-grade-") as tmp:
            run = Path(tmp) / path.name
            nbformat.write(prepared.nb, run)
            log = Path(tmp) / "verdicts.jsonl"
            env = dict(os.environ, **{GRADE_ENV: "1", GRADE_LOG_ENV: str(log),
                                      "IIDA_SMOKE": "1" if smoke else "0",
                                      "MPLBACKEND": "Agg"})
            if not env.get("DISPLAY"):  # offscreen MuJoCo rendering, as the test suite does
                env.setdefault("MUJOCO_GL", "egl")
            proc = subprocess.Popen(
                [sys.executable, "-c", "import sys; from iida_lite.course.export import "
                 "execute_notebook; execute_notebook(*sys.argv[1:])", str(run),
                 str(time_limit)], env=env, cwd=tmp, start_new_session=True,
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            try:
                _, stderr = proc.communicate(timeout=time_limit)
                if proc.returncode != 0:
                    tail = stderr.strip().splitlines()[-1:] or ["no message"]
                    problems.append(f"execution failed ({tail[0]})")
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)  # the runner and its kernel
                proc.wait()
                problems.append(f"timed out after {time_limit:g} s")
            except BaseException:  # Ctrl-C: no runner or kernel outlives the grader
                os.killpg(proc.pid, signal.SIGKILL)
                raise
            verdicts = read_log(log)
            try:
                executed = nbformat.read(run, as_version=4)
            except Exception:  # killed mid-write: the verdicts logged so far still count
                executed = None
        if executed is not None:
            graded = {g for g in [c.get("metadata", {}).get("nbgrader", {}) for c in
                                  executed.cells] if g.get("grade") or g.get("solution")
                      for g in [g.get("grade_id")]}
            crashes = [f"cell {i}: {msg}" for i, gid, msg in _errors(executed)
                       if gid not in graded]
            if crashes:
                problems.append("crashed (" + "; ".join(crashes[:3]) + ")")
        status = "; ".join(problems) or "ok"
    rows = []
    for name, part in expected:
        mine = [v for v in verdicts if v["exercise"] == name and v["part"] == part]
        last = mine[-1] if mine else None
        rows.append({"exercise": name, "part": part,
                     "points": last["points"] if last else 0,
                     "max_points": max_points(name, part),
                     "status": last["status"] if last else "no verdict",
                     "message": last["message"] if last else "the check never ran"})
    for cell in instructor.cells:
        meta = cell.get("metadata", {}).get("nbgrader", {})
        if cell.cell_type == "markdown" and meta.get("grade") and meta.get("solution"):
            rows.append({"exercise": meta["grade_id"], "part": "written", "points": "",
                         "max_points": meta["points"], "status": "grade by hand",
                         "message": ""})
    return status, rows


CSV_FIELDS = ("student", "notebook", "exercise", "part", "points", "max_points", "status",
              "message", "notebook_status")


def grade(submissions: Path, out: Path, time_limit: float = 600.0, smoke: bool = True,
          notebook_dir: Path = NOTEBOOK_DIR, progress: bool = True) -> list[dict]:
    """Grade every ``submissions/<student>/**/<NN_name>.ipynb`` and write ``out`` (CSV).

    Raises ``FileNotFoundError`` when ``submissions`` has no student folder, before any work."""
    submissions = Path(submissions)
    students = sorted(p for p in submissions.iterdir() if p.is_dir()) if submissions.is_dir() \
        else []
    if not students:
        raise FileNotFoundError(f"no student folders in {submissions} (expected "
                                "SUBMISSIONS/<student>/<notebook>.ipynb)")
    sources = {p.name: p for p in chapter_notebooks("all", notebook_dir)}
    cache: dict[str, nbformat.NotebookNode] = {}
    rows: list[dict] = []
    for student in students:
        found = sorted(p for p in student.rglob("*.ipynb") if p.name in sources
                       and ".ipynb_checkpoints" not in p.parts)
        if not found:
            rows.append({"student": student.name, "notebook": "", "exercise": "", "part": "",
                         "points": 0, "max_points": "", "status": "no verdict",
                         "message": "", "notebook_status": "no course notebook submitted"})
        for path in found:
            if path.name not in cache:
                cache[path.name] = instructor_notebook(
                    nbformat.read(sources[path.name], as_version=4), path.name[:2])
            start = time.perf_counter()
            status, part_rows = grade_submission(path, cache[path.name], time_limit, smoke)
            if progress:
                got = sum(r["points"] for r in part_rows if r["points"] != "")
                print(f"{student.name}/{path.name}: {got} points; {status} "
                      f"({time.perf_counter() - start:.0f} s)", flush=True)
            rows += [{"student": student.name, "notebook": path.stem, **r,
                      "notebook_status": status} for r in part_rows]
    with atomic_path(out) as tmp, tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def missing_points() -> list[str]:
    """Registered exercise checks without an entry in the points table."""
    # imported here: the checks load torch and MuJoCo, which the export itself never needs
    from iida_lite.course.exercises import _CHECKS

    return sorted(set(_CHECKS) - set(EXERCISES))
