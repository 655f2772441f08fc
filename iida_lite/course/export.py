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
import contextlib
import copy
import csv
import hashlib
import inspect
import os
import secrets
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
from iida_lite.course.grading import GRADE_ENV
from iida_lite.course.integrity import audit_cells
from iida_lite.io import atomic_path
from iida_lite.paths import PACKAGE_DIR, REPO_DIR, require_checkout

NOTEBOOK_DIR = REPO_DIR / "notebooks"
SOLUTIONS_FILE = PACKAGE_DIR / "course" / "solutions.py"
BEGIN_SOLUTION, END_SOLUTION = "### BEGIN SOLUTION", "### END SOLUTION"
BEGIN_HIDDEN, END_HIDDEN = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
TEXT_STUB = "YOUR ANSWER HERE"
# what the student version (and nbgrader, with the config below) leaves of a code solution: the
# notebook's own stub stays above the region, so nothing needs to replace the reference
#: seconds a cell of a smoke-mode notebook may run before it is interrupted (the worst cell of
#: any chapter measured, times a margin: docs/teaching.md "Runtime budget")
CELL_LIMIT = 180
NBGRADER_CONFIG = '''\
# nbgrader configuration written by `python -m iida_lite course export`.
from nbgrader.preprocessors import (ClearOutput, DeduplicateIds, OverwriteKernelspec,
                                    OverwriteCells, CheckCellMetadata, Execute, IgnorePattern,
                                    LimitOutput, SaveAutoGrades, AssignLatePenalties, GetGrades)
from nbconvert.preprocessors import ClearMetadataPreprocessor, CSSHTMLHeaderPreprocessor
from iida_lite.course.nbgrader_plugin import FlagTampering, ZeroFlagged, StripHiddenTests

c = get_config()  # noqa: F821
# The exercise cells keep their own stub above the solution region: the region goes away.
c.ClearSolutions.code_stub = {{"python": ""}}
c.ClearSolutions.text_stub = "YOUR ANSWER HERE"
# A stuck cell is interrupted after this many seconds and grading goes on with the next cell.
c.Execute.timeout = {cell_limit}
c.Execute.interrupt_on_timeout = True
# A submission that edits a locked cell or uses a grading trick scores zero and is flagged
# (iida_lite/course/integrity.py): FlagTampering reads the cells as submitted, before
# DeduplicateIds clears repeated grade ids and OverwriteCells restores the locked ones;
# ZeroFlagged fails every graded cell of a flagged one, and any graded cell that printed no
# verdict, and turns graded cells' warnings into ordinary output (as course grade scores).
c.Autograde.sanitize_preprocessors = [ClearOutput, FlagTampering, DeduplicateIds,
                                      OverwriteKernelspec, OverwriteCells, CheckCellMetadata]
c.Autograde.autograde_preprocessors = [Execute, ZeroFlagged, IgnorePattern,
                                       ClearMetadataPreprocessor, LimitOutput, SaveAutoGrades,
                                       AssignLatePenalties, CheckCellMetadata]
# Feedback shows no hidden test: their code, tracebacks and messages are removed.
c.GenerateFeedback.preprocessors = [GetGrades, StripHiddenTests, CSSHTMLHeaderPreprocessor]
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


def hidden_seed(secret: str, exercise: str) -> int:
    """The seed of ``exercise``'s hidden tests for the term of ``secret`` (31 bits): another
    secret, other inputs, so a feedback copy of one term tells nothing about the next."""
    digest = hashlib.sha256(f"{secret}\0{exercise}".encode()).digest()
    return int.from_bytes(digest[:4], "big") % 2**31


def instructor_notebook(nb: nbformat.NotebookNode, chapter: str,
                        questions_file: Path = QUESTIONS_FILE,
                        secret: str = "") -> nbformat.NotebookNode:
    """The instructor version of one notebook (see the module docstring); ``nb`` is unchanged.
    ``secret`` draws this term's hidden seeds (``hidden_seed``).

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
                  "from iida_lite.course.registry import load_solutions  # instructor version only",
                  "",
                  f"{ex.target} = load_solutions().{ex.name.replace('-', '_')}", END_SOLUTION]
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
            body = "\n".join("    " + line if line.strip() else ""
                             for line in hidden.rstrip().split("\n"))
            new.append(_cell(nb, "code", "\n".join(
                [f'# Hidden tests of "{ex.name}": they run when your notebook is graded.',
                 BEGIN_HIDDEN,
                 # inside a function: no name of the hidden tests reaches the notebook's globals
                 "def _hidden_tests():",
                 f"    HIDDEN_SEED = {hidden_seed(secret, ex.name)}  # this term's seed",
                 body, "", "    return hidden_test", "", "",
                 "from iida_lite.course.grading import hidden_check",
                 # assigned: nbgrader would read a printed True as a partial score
                 "", f'passed_hidden = hidden_check("{ex.name}", {ex.target}, _hidden_tests())',
                 "del _hidden_tests", END_HIDDEN]),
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


def strip_regions(source: str, markdown: bool, hidden_only: bool = False) -> str:
    """What the student sees of a cell: each solution region replaced by the stub (nothing for
    code, ``YOUR ANSWER HERE`` for text), each hidden test block removed — as nbgrader's
    ``ClearSolutions`` and ``ClearHiddenTests`` do with the exported config. ``hidden_only``
    removes the hidden test blocks and keeps everything else (feedback)."""
    out, inside = [], None
    for line in source.split("\n"):
        if inside is None and (BEGIN_HIDDEN in line or (BEGIN_SOLUTION in line
                                                        and not hidden_only)):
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
    """The student version of an instructor notebook: no reference, no hidden test, no rubric.

    Cells keep their nbgrader metadata, and, as nbgrader's release does, every graded or
    answer cell is marked undeletable and every locked cell uneditable (JupyterLab obeys)."""
    nb = copy.deepcopy(instructor)
    for cell in nb.cells:
        cell.source = strip_regions(cell.source, cell.cell_type == "markdown")
        meta = cell.metadata.get("nbgrader")
        if meta:
            cell.metadata["deletable"] = False
            if meta.get("locked"):
                cell.metadata["editable"] = False
    return nb


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def export(chapter: str, out: Path, notebook_dir: Path = NOTEBOOK_DIR,
           secret: str | None = None) -> dict[str, Path]:
    """Write ``out/instructor/`` and ``out/student/`` for ``chapter`` (or ``"all"``).

    ``secret`` (any text the teacher keeps) draws this term's hidden-test seeds; None draws a
    fresh one, so two exports differ. Returns the two folders. Raises ``ValueError`` for an
    ``out`` inside the repository (a student copy there would sit beside the references) and
    ``FileExistsError`` when ``out`` holds a previous export of something else (a folder that
    is not empty and has no ``instructor/``), before anything is written."""
    require_checkout("course export")  # the notebooks and teaching/ are the repository's
    out = Path(out)
    if _inside(out, REPO_DIR):
        raise ValueError(f"--out {out} is inside the repository {REPO_DIR}: write the handout "
                         "elsewhere (e.g. --out ~/handout-03), so that no student copy sits "
                         "beside solutions.py and teaching/")
    if out.exists() and any(out.iterdir()) and not (out / "instructor").is_dir():
        raise FileExistsError(f"{out} is not empty and is not an earlier export; choose another "
                              "--out")
    secret = secrets.token_hex(16) if secret is None else secret
    paths = chapter_notebooks(chapter, notebook_dir)
    versions = {p: instructor_notebook(nbformat.read(p, as_version=4), p.name[:2],
                                       secret=secret)
                for p in paths}  # everything is built before anything is written
    inst, stud = out / "instructor", out / "student"
    for p, nb in versions.items():
        _write_nb(inst / "source" / p.stem / p.name, nb)
        _write_nb(stud / "notebooks" / p.name, student_notebook(nb))
    _write_text(inst / "nbgrader_config.py", NBGRADER_CONFIG.format(cell_limit=CELL_LIMIT))
    for name in STUDENT_FILES:
        src, dst = REPO_DIR / name, stud / name
        if dst.is_dir():
            shutil.rmtree(dst)
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns(
                "__pycache__", "*.pyc", "*.lock", ".*", "solutions*", *TEACHER_ONLY))
        elif src.is_file():
            shutil.copy2(src, dst)
    left = sorted(str(f) for f in stud.rglob("solutions*"))
    if left:
        raise RuntimeError(f"the student copy holds reference answers: {left}")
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
    """A submission ready to run: the notebook to execute, the locked cells found edited or
    missing, the answer cells missing, and the audit's findings in the student's own cells."""

    nb: nbformat.NotebookNode
    edited: tuple[str, ...]
    missing: tuple[str, ...]
    answers_missing: tuple[str, ...] = ()
    findings: tuple[str, ...] = ()
    duplicated: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def flags(self) -> tuple[str, ...]:
        """Why the submission scores zero: an edited locked cell, a repeated grade id, or an
        audit flag (``notes`` are for the teacher to read, and cost nothing)."""
        return (tuple(f"locked cell edited: {g}" for g in self.edited)
                + tuple(f"grade_id repeated: {g}" for g in self.duplicated) + self.findings)


def _gid(cell) -> str | None:
    return cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")


def prepare_submission(submitted: nbformat.NotebookNode,
                       instructor: nbformat.NotebookNode) -> Prepared:
    """Put the instructor's locked cells (hidden tests included) back into a submission, and
    audit what the student wrote (``integrity.audit_cells``).

    A locked cell is found by its nbgrader ``grade_id``; one whose source differs from the
    student version counts as edited, one that is gone as missing (its points are lost); an
    answer cell (``*-answer``) that is gone is reported."""
    locked = {_gid(c): c for c in instructor.cells
              if c.metadata.get("nbgrader", {}).get("locked")}
    answers = {_gid(c) for c in instructor.cells
               if c.metadata.get("nbgrader", {}).get("solution") and c.cell_type == "code"}
    nb = copy.deepcopy(submitted)
    seen, edited, duplicated = set(), [], []
    graded = {_gid(c) for c in instructor.cells if c.metadata.get("nbgrader", {}).get("grade")}
    keep, ids = [], set()
    for cell in nb.cells:
        gid = _gid(cell)
        if gid is not None and gid in ids:
            if gid in locked or gid in graded:  # it would be graded in the locked cell's place
                duplicated.append(gid)
                continue
            cell.metadata.pop("nbgrader", None)  # a copied or split answer cell: kept as code
        ids.add(gid)
        keep.append(cell)
    nb.cells = keep
    for i, cell in enumerate(nb.cells):
        gid = _gid(cell)
        if gid not in locked or gid in seen:
            continue
        seen.add(gid)
        want = locked[gid]
        if cell.source.strip() != strip_regions(want.source,
                                                want.cell_type == "markdown").strip():
            edited.append(gid)
        nb.cells[i] = copy.deepcopy(want)
    handed = student_notebook(instructor)
    flags, notes = audit_cells([c.source for c in submitted.cells if c.cell_type == "code"],
                               [c.source for c in handed.cells if c.cell_type == "code"])
    present = {_gid(c) for c in submitted.cells}
    return Prepared(nb, tuple(edited), tuple(sorted(set(locked) - seen)),
                    tuple(sorted(answers - present)), tuple(flags),
                    tuple(sorted(set(duplicated))), tuple(notes))


def execute_notebook(path: str, cell_limit: str) -> None:
    """Run the notebook at ``path`` in place, errors allowed (the grading subprocess's job).

    A cell running longer than ``cell_limit`` seconds is interrupted (its error output says
    so) and the next cell runs; the notebook is saved after every cell, so a kill of the whole
    run keeps the verdicts of the cells that finished."""
    import nbclient  # only the grading subprocess executes notebooks

    nb = nbformat.read(path, as_version=4)
    limit = int(float(cell_limit))

    def save(**_):
        tmp = f"{path}.part"
        nbformat.write(nb, tmp)
        os.replace(tmp, path)

    client = nbclient.NotebookClient(
        nb, timeout=limit, allow_errors=True, interrupt_on_timeout=True,
        error_on_timeout={"ename": TIMEOUT_ENAME, "evalue": f"the cell ran over {limit} s and "
                          "was interrupted", "traceback": []},
        kernel_name="python3", on_cell_executed=save,
        resources={"metadata": {"path": str(Path(path).parent)}})
    try:
        client.execute()
    finally:
        save()


TIMEOUT_ENAME = "CellTimeout"


def passed_line(text: str, hidden: bool) -> bool:
    """Whether a graded cell's printed output holds the verdict a passing check prints
    (``grading.evaluate``): a cell that raises nothing scores only with it."""
    return ("(hidden tests): correct." if hidden else "': correct.") in text


def cell_verdict(cell, hidden: bool) -> tuple[str, str]:
    """``(status, message)`` of one executed graded cell, read from its own outputs as nbgrader
    reads them: no error output is a pass. Hidden cells' messages name no hidden input."""
    if cell.get("execution_count") is None:
        return "no verdict", "the check never ran (the notebook stopped before it)"
    errors = [o for o in cell.get("outputs", []) if o.get("output_type") == "error"]
    if not errors:
        text = " ".join(" ".join(o.get("text", "") for o in cell.get("outputs", [])
                                 if o.get("output_type") == "stream").split())
        if not passed_line(text, hidden):  # no error, but no check said "correct" either
            return "no verdict", "the cell raised nothing and printed no verdict"
        return "correct", "hidden tests passed" if hidden else text
    ename, evalue = errors[-1].get("ename", ""), str(errors[-1].get("evalue", ""))
    if ename == "TamperError":
        status = "flagged"
    elif ename in (TIMEOUT_ENAME, "KeyboardInterrupt"):
        status, evalue = "timed out", "the cell ran over its time limit and was interrupted"
    elif ename == "ExerciseError":
        status = "not attempted" if "not attempted" in evalue else "wrong"
    else:
        status = "error"
    if hidden and status in ("wrong", "error"):
        evalue = "hidden tests failed" + (" (the public check fails)" if "public check" in
                                          evalue else "")
    elif status == "error":
        evalue = f"{ename}: {evalue}"
    return status, " ".join(evalue.split())


def _errors(nb: nbformat.NotebookNode) -> list[tuple[int, str, str]]:
    """``(cell index, grade_id or "", "Name: message")`` of every error output."""
    out = []
    for i, cell in enumerate(nb.cells):
        for o in cell.get("outputs", []):
            if o.get("output_type") == "error":
                out.append((i, _gid(cell) or "", f"{o.get('ename')}: {o.get('evalue')}"))
    return out


#: process groups of the notebooks being graded now (killed on Ctrl-C with --jobs > 1)
RUNNING: set[int] = set()


def run_submission(prepared: Prepared, path: Path, time_limit: float, cell_limit: float,
                   smoke: bool) -> tuple[nbformat.NotebookNode | None, list[str]]:
    """Execute a prepared submission in a fresh kernel; the executed notebook (None when it
    could not be read back) and the problems met."""
    problems = []
    with tempfile.TemporaryDirectory(prefix="iida-grade-") as tmp:
        run = Path(tmp) / path.name
        nbformat.write(prepared.nb, run)
        env = dict(os.environ, **{GRADE_ENV: "1", "IIDA_SMOKE": "1" if smoke else "0",
                                  "MPLBACKEND": "Agg"})
        # the kernel grades with the grader's own package (its checks, its references)
        package_root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH"))
                                            if p)
        if not env.get("DISPLAY"):  # offscreen MuJoCo rendering, as the test suite does
            env.setdefault("MUJOCO_GL", "egl")
        proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; from iida_lite.course.export import "
             "execute_notebook; execute_notebook(*sys.argv[1:])", str(run), str(cell_limit)],
            env=env, cwd=tmp, start_new_session=True, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE, text=True)
        RUNNING.add(proc.pid)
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
        finally:
            RUNNING.discard(proc.pid)
        try:
            executed = nbformat.read(run, as_version=4)
        except Exception:  # killed mid-write: nothing of it can be trusted
            executed = None
    return executed, problems


def grade_submission(path: Path, instructor: nbformat.NotebookNode, time_limit: float,
                     smoke: bool = True, cell_limit: float = CELL_LIMIT
                     ) -> tuple[str, list[dict]]:
    """Grade one submitted notebook; returns ``(notebook status, rows)`` with one row per
    exercise part and written question. Never raises for a broken submission.

    Points come from the graded cells' own outcomes (``cell_verdict``). A flagged submission
    (an edited locked cell, a grading trick found by the audit or by the seal) scores zero in
    every row, and its status starts with ``flagged:``."""
    graded = [(e.name, part, f"{e.name}-{'check' if part == 'public' else 'hidden'}")
              for e in find_exercises_of_instructor(instructor) for part in ("public", "hidden")
              if max_points(e.name, part) > 0]
    try:
        submitted = nbformat.read(path, as_version=4)
        prepared = prepare_submission(submitted, instructor)
    except Exception as err:  # not a notebook at all: every point is lost, others go on
        submitted = prepared = None
        status = f"unreadable ({type(err).__name__}: {err})"
    executed = None
    flags: list[str] = []
    if prepared is not None:
        problems = [f"locked cell missing: {g}" for g in prepared.missing]
        problems += [f"answer cell missing: {g}" for g in prepared.answers_missing]
        problems += [f"review: {n}" for n in prepared.notes]
        if any(c.get("metadata", {}).get("nbgrader") for c in instructor.cells) and not any(
                c.get("metadata", {}).get("nbgrader") for c in submitted.cells):
            problems.append("no nbgrader metadata: this notebook was not made from the handout")
        flags = list(prepared.flags)
        executed, ran = run_submission(prepared, path, time_limit, cell_limit, smoke)
        problems += ran
        if executed is not None:
            crashes = [f"cell {i}: {msg}" for i, gid, msg in _errors(executed)
                       if not gid]
            if crashes:
                problems.append("crashed (" + "; ".join(crashes[:3]) + ")")
        status = "; ".join(problems) or "ok"
    cells = {_gid(c): c for c in executed.cells} if executed is not None else {}
    rows = []
    for name, part, gid in graded:
        verdict, message = cell_verdict(cells[gid], part == "hidden") if gid in cells else (
            "no verdict", "the check never ran")
        if verdict == "flagged":
            flags.append(f"{gid}: {message}")
        rows.append({"exercise": name, "part": part,
                     "points": max_points(name, part) if verdict == "correct" else 0,
                     "max_points": max_points(name, part), "status": verdict,
                     "message": message})
    answered = {_gid(c): c for c in submitted.cells} if submitted is not None else {}
    for cell in instructor.cells:
        meta = cell.get("metadata", {}).get("nbgrader", {})
        if cell.cell_type == "markdown" and meta.get("grade") and meta.get("solution"):
            mine = answered.get(meta["grade_id"])
            text = mine.source.strip() if mine is not None else None
            verdict = "answer cell missing" if text is None else "not answered" if text in (
                "", TEXT_STUB) else "grade by hand"
            rows.append({"exercise": meta["grade_id"], "part": "written",
                         "points": "" if verdict == "grade by hand" else 0,
                         "max_points": meta["points"], "status": verdict, "message": ""})
    slow = [gid for name, part, gid in graded if gid in cells
            and cell_verdict(cells[gid], part == "hidden")[0] == "timed out"]
    if slow:
        status = "; ".join([s for s in (status,) if s != "ok"]
                           + [f"cells interrupted after {cell_limit:g} s: {', '.join(slow)}"])
    if flags:
        for r in rows:
            if r["status"] != "flagged":
                r["message"] = f"(the check said: {r['status']}) {r['message']}".strip()
            r["points"], r["status"] = 0, "flagged"
        status = "flagged: " + "; ".join(dict.fromkeys(flags)) + (
            "" if status == "ok" else f"; {status}")
    return status, rows


def find_exercises_of_instructor(instructor: nbformat.NotebookNode) -> list[ExerciseCell]:
    """The exercises of an instructor notebook, by their public check cells."""
    out = []
    for i, cell in enumerate(instructor.cells):
        gid = _gid(cell) or ""
        if gid.endswith("-check") and gid[:-len("-check")] in EXERCISES:
            out.append(ExerciseCell(gid[:-len("-check")], i, 0, 0, ""))
    return out


CSV_FIELDS = ("student", "notebook", "exercise", "part", "points", "max_points", "status",
              "message", "notebook_status")


def grade(submissions: Path, out: Path, time_limit: float = 600.0, smoke: bool = True,
          notebook_dir: Path = NOTEBOOK_DIR, progress: bool = True,
          cell_limit: float = CELL_LIMIT, students: tuple[str, ...] = (), jobs: int = 1,
          secret: str | None = None) -> list[dict]:
    """Grade every ``submissions/<student>/**/<NN_name>.ipynb`` and write ``out`` (CSV).

    Args:
        time_limit: seconds one notebook may run in all (then it is killed; the cells that
            finished keep their verdicts).
        cell_limit: seconds one cell may run before it is interrupted.
        students: grade only these student folders (all when empty).
        jobs: submissions graded at once (each in its own kernel).
        secret: the export's ``--secret``, so the hidden tests use that term's seeds (None:
            fresh seeds, so no seed shown in an earlier feedback is used).

    A broken submission (unreadable, crashing, stuck) or a failure of the grader on one
    student is reported in that student's rows and never stops the class. Raises
    ``ValueError`` for a non-positive limit or job count, and ``FileNotFoundError`` when
    ``submissions`` has no student folder or a named student is not there, before any work."""
    require_checkout("course grade")  # the notebooks and teaching/ are the repository's
    for what, value in (("time limit", time_limit), ("cell limit", cell_limit),
                        ("jobs", jobs)):
        if not value > 0:
            raise ValueError(f"the {what} must be > 0; got {value}")
    if jobs != int(jobs):
        raise ValueError(f"jobs is a whole number; got {jobs}")
    submissions = Path(submissions)
    folders = sorted(p for p in submissions.iterdir() if p.is_dir()) if submissions.is_dir() \
        else []
    if not folders:
        raise FileNotFoundError(f"no student folders in {submissions} (expected "
                                "SUBMISSIONS/<student>/<notebook>.ipynb)")
    if students:
        unknown = sorted(set(students) - {p.name for p in folders})
        if unknown:
            raise FileNotFoundError(f"no folder for {unknown} in {submissions}; students: "
                                    f"{[p.name for p in folders]}")
        folders = [p for p in folders if p.name in students]
    out = Path(out)
    if not out.parent.is_dir():
        raise FileNotFoundError(f"the folder of --out {out} does not exist")
    sources = {p.name: p for p in chapter_notebooks("all", notebook_dir)}
    secret = secrets.token_hex(16) if secret is None else secret
    cache: dict[str, nbformat.NotebookNode] = {}
    work: list[tuple[str, Path | None]] = []
    twice: dict[Path, list[Path]] = {}
    for student in folders:
        every = sorted(p for p in student.rglob("*.ipynb") if p.name in sources
                       and ".ipynb_checkpoints" not in p.parts)
        found = []
        for name in sorted({p.name for p in every}):  # the newest copy of each notebook
            copies = sorted((p for p in every if p.name == name),
                            key=lambda p: (p.stat().st_mtime, str(p)))
            found.append(copies[-1])
            if len(copies) > 1:
                twice[copies[-1]] = copies[:-1]
        work += [(student.name, p) for p in found] or [(student.name, None)]
        for p in found:
            if p.name not in cache:
                cache[p.name] = instructor_notebook(
                    nbformat.read(sources[p.name], as_version=4), p.name[:2], secret=secret)

    def one(item: tuple[str, Path | None]) -> list[dict]:
        student, path = item
        if path is None:
            return [{"student": student, "notebook": "", "exercise": "", "part": "",
                     "points": 0, "max_points": "", "status": "no verdict", "message": "",
                     "notebook_status": "no course notebook submitted"}]
        start = time.perf_counter()
        try:
            status, part_rows = grade_submission(path, cache[path.name], time_limit, smoke,
                                                 cell_limit)
        except Exception as err:  # the grader's own failure on one student
            status, part_rows = f"grader error ({type(err).__name__}: {err})", []
        if path in twice:
            ignored = ", ".join(str(p.relative_to(submissions)) for p in twice[path])
            status = ("" if status == "ok" else status + "; ") + (
                f"submitted more than once: graded the newest, ignored {ignored}")
        if progress:
            got = sum(r["points"] for r in part_rows if r["points"] != "")
            print(f"{student}/{path.name}: {got} points; {status} "
                  f"({time.perf_counter() - start:.0f} s)", flush=True)
        return [{"student": student, "notebook": path.stem, **r, "notebook_status": status}
                for r in part_rows] or [{"student": student, "notebook": path.stem,
                                         "exercise": "", "part": "", "points": 0,
                                         "max_points": "", "status": "no verdict",
                                         "message": "", "notebook_status": status}]

    if jobs == 1:  # in this thread: Ctrl-C reaches run_submission, which kills its kernel
        rows = [r for item in work for r in one(item)]
    else:
        from concurrent.futures import ThreadPoolExecutor  # only for --jobs > 1

        pool = ThreadPoolExecutor(max_workers=int(jobs))
        try:
            rows = [r for part in pool.map(one, work) for r in part]
        except BaseException:  # Ctrl-C: stop every kernel still running, then stop
            pool.shutdown(wait=False, cancel_futures=True)
            for pid in list(RUNNING):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(pid, signal.SIGKILL)
            raise
        pool.shutdown()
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
