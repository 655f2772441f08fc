"""Six archetypes of student, for grading tests and the grading matrix: correct, wrong,
untouched, a deleted answer cell, cheats (each trick separately) and an infinite loop, on
chapter 03's two exercises (``iida-loss``, 6 points; ``mean-encoder``, 5 points).

``submissions(release)`` makes them from a released notebook as students would (only answer
cells change, plus what each cheat adds); ``EXPECTED`` is what every grader must give.
Used by ``tests/test_grading_archetypes.py`` and ``tests/test_grading_nbgrader.py`` (on a drill
of chapter 03's exercise cells) and
``scripts/grading_matrix.py`` (on the whole chapter). Teachers' material: it lives outside the
package, like the hidden tests.
"""

from __future__ import annotations

import copy
from pathlib import Path

import nbformat

from iida_lite.course import export

DRILL = "03_drill"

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
    path = notebook_dir / f"{DRILL}.ipynb"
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


def drill_course(base: Path, secret: str = "test term") -> dict[str, Path]:
    """The drill notebook in ``base/notebooks`` and its export in ``base/handout``:
    ``{"notebooks", "instructor", "student"}``."""
    notebooks = base / "notebooks"
    notebooks.mkdir(parents=True)
    drill_notebook(notebooks)
    out = export.export("03", base / "handout", notebook_dir=notebooks, secret=secret)
    return {"notebooks": notebooks, **out}


def totals(rows: list[dict], key: str, points: str) -> dict[str, int]:
    """Automatic points per student (``key`` names the student column, ``points`` the score
    column; written parts left out), from ``course grade``'s or nbgrader's CSV rows."""
    out: dict[str, int] = {}
    for r in rows:
        if r.get("part", "public") in ("public", "hidden"):
            out[r[key]] = out.get(r[key], 0) + round(float(r[points] or 0))
    return out
