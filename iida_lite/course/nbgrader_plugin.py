"""nbgrader preprocessors of the exported ``nbgrader_config.py``: the same flags and the same
feedback as ``course grade``.

* ``FlagTampering`` (autograde, sanitising, before ``OverwriteCells``): reads the cells as the
  student submitted them, finds edited locked cells and the audit's findings
  (``export.prepare_submission``) and notes them in the notebook's metadata.
* ``ZeroFlagged`` (autograde, right after ``Execute``): a flagged notebook's graded code cells
  get an error output that names the flags, so ``SaveAutoGrades`` scores them zero.
* ``StripHiddenTests`` (``generate_feedback``): no hidden test's code, traceback, message or
  printed verdict reaches the feedback.

They are plain nbconvert preprocessors (nbgrader runs any), so this module imports without
nbgrader; only a teacher's nbgrader run uses it.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlparse

import nbformat
from nbconvert.preprocessors import Preprocessor
from traitlets import Bool

from iida_lite.course.export import (
    NOTEBOOK_DIR,
    instructor_notebook,
    passed_line,
    prepare_submission,
    strip_regions,
)

META_KEY = "iida_lite"


class NbGraderPreprocessor(Preprocessor):
    """Enabled by default, as nbgrader's own preprocessors are."""

    enabled = Bool(True, help="run this preprocessor").tag(config=True)


def _instructor(resources: dict) -> nbformat.NotebookNode:
    """The instructor version of the notebook being graded: the course folder's source copy
    (``source/<assignment>/<notebook>.ipynb`` beside the gradebook), else rebuilt from the
    course's notebooks by name."""
    info = resources.get("nbgrader", {})
    name = info.get("notebook", "")
    db = urlparse(info.get("db_url", "")).path
    source = Path(db).parent / "source" / info.get("assignment", "") / f"{name}.ipynb"
    if db and source.is_file():
        return nbformat.read(source, as_version=4)
    path = NOTEBOOK_DIR / f"{name}.ipynb"
    if not path.is_file():
        raise FileNotFoundError(f"no instructor version of {name!r}: neither {source} nor "
                                f"{path} exists")
    return instructor_notebook(nbformat.read(path, as_version=4), name[:2])


class FlagTampering(NbGraderPreprocessor):
    """Note edited locked cells and grading tricks of a submission before they are restored."""

    def preprocess(self, nb, resources):
        prepared = prepare_submission(nb, _instructor(resources))
        nb.metadata[META_KEY] = {"flags": list(prepared.flags)}
        for flag in prepared.flags:
            self.log.warning("flagged (scores zero): %s", flag)
        return nb, resources


class ZeroFlagged(NbGraderPreprocessor):
    """Fail every graded code cell of a flagged submission (after it ran), naming the flags;
    fail a graded cell that raised nothing but printed no verdict of a passing check
    (``export.passed_line``); and turn graded cells' warnings (stderr) into ordinary output:
    the rules of ``course grade``, so both graders agree."""

    def preprocess(self, nb, resources):
        for cell in nb.cells:
            meta = cell.metadata.get("nbgrader", {})
            if cell.cell_type != "code" or not meta.get("grade"):
                continue
            outputs = cell.get("outputs", [])
            for o in outputs:  # a warning is no error: nbgrader would score stderr zero
                if o.get("output_type") == "stream" and o.get("name") == "stderr":
                    o["name"] = "stdout"
            text = " ".join(" ".join(o.get("text", "") for o in outputs
                                     if o.get("output_type") == "stream").split())
            if not any(o.get("output_type") == "error" for o in outputs) and not passed_line(
                    text, meta.get("grade_id", "").endswith("-hidden")):
                why = "the cell raised nothing and printed no verdict"
                # first: nbgrader stops at the first error or result it meets
                cell.outputs = [nbformat.v4.new_output(
                    "error", ename="NoVerdict", evalue=why, traceback=[why])] + outputs
        flags = nb.metadata.get(META_KEY, {}).get("flags", [])
        if flags:
            why = "flagged: " + "; ".join(flags[:4]) + ": this notebook scores zero"
            for cell in nb.cells:
                if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("grade"):
                    cell.outputs = [nbformat.v4.new_output(
                        "error", ename="TamperError", evalue=why, traceback=[why])]
        return nb, resources


class StripHiddenTests(NbGraderPreprocessor):
    """Feedback without the hidden tests: their blocks leave the sources, and their cells'
    outputs become one line (passed, or failed with the error's name only)."""

    def preprocess(self, nb, resources):
        for cell in nb.cells:
            cell.source = strip_regions(cell.source, cell.cell_type == "markdown",
                                        hidden_only=True)
            gid = cell.metadata.get("nbgrader", {}).get("grade_id", "")
            if cell.cell_type == "code" and gid.endswith("-hidden"):
                errors = [o for o in cell.get("outputs", []) if o.get("output_type") == "error"]
                if errors:
                    ename = errors[-1].get("ename", "Error")
                    line = f"hidden tests failed ({ename})"
                    cell.outputs = [nbformat.v4.new_output("error", ename=ename,
                                                           evalue=line, traceback=[line])]
                else:
                    cell.outputs = [nbformat.v4.new_output("stream", name="stdout",
                                                           text="hidden tests passed\n")]
        return nb, resources
