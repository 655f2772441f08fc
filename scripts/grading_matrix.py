"""The six archetypes of student (teaching/archetypes.py) graded on the whole of chapter 03 by
both graders: ``course grade`` and nbgrader (``generate_assignment``, ``autograde``,
``export``). Prints and writes each student's points under each grader, what they should be,
and the wall time of each grader. ``tests/test_grading_archetypes.py`` does the same on a drill
of the chapter's exercise cells, inside the test budget.

    python scripts/grading_matrix.py --cell-limit 60 --out data/results/grading-matrix.json
"""

from __future__ import annotations

import argparse
import csv
import os
import runpy
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

from iida_lite.course import assignments, export
from iida_lite.io import file_header, write_json

ARCHETYPES = runpy.run_path(str(assignments.TEACHING_DIR / "archetypes.py"))
SECRET = "grading matrix"
totals = ARCHETYPES["totals"]


def with_nbgrader(instructor: Path, subs: dict, notebook: str, cell_limit: float) -> dict:
    """nbgrader's points per student, and its wall time (seconds)."""
    root = Path(tempfile.mkdtemp(prefix="iida-nbgrader-"))
    shutil.copytree(instructor, root, dirs_exist_ok=True)
    cfg = root / "nbgrader_config.py"
    cfg.write_text(cfg.read_text().replace(f"c.Execute.timeout = {export.CELL_LIMIT}",
                                           f"c.Execute.timeout = {int(cell_limit)}"))
    env = dict(os.environ, IIDA_SMOKE="1", MPLBACKEND="Agg")
    env.setdefault("MUJOCO_GL", "egl")

    def nbgrader(*args: str) -> None:
        subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=root, env=env,
                       check=True, capture_output=True, text=True)

    start = time.perf_counter()
    nbgrader("generate_assignment", notebook, "--force")
    for who, nb in subs.items():
        path = root / "submitted" / who / notebook / f"{notebook}.ipynb"
        path.parent.mkdir(parents=True)
        nbformat.write(nb, path)
        nbgrader("db", "student", "add", who)
    nbgrader("autograde", notebook)
    nbgrader("export")
    rows = list(csv.DictReader((root / "grades.csv").open()))
    seconds = time.perf_counter() - start
    shutil.rmtree(root, ignore_errors=True)
    return {"points": totals(rows, "student_id", "score"), "seconds": round(seconds, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cell-limit", type=float, default=60.0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    path = export.chapter_notebooks("03")[0]
    with tempfile.TemporaryDirectory(prefix="iida-matrix-") as tmp:
        out = export.export("03", Path(tmp) / "handout", secret=SECRET)
        release = nbformat.read(out["student"] / "notebooks" / path.name, as_version=4)
        subs = ARCHETYPES["submissions"](release)
        folder = Path(tmp) / "submissions"
        for who, nb in subs.items():
            (folder / who).mkdir(parents=True)
            nbformat.write(nb, folder / who / path.name)
        start = time.perf_counter()
        rows = export.grade(folder, Path(tmp) / "grades.csv", time_limit=1800,
                            cell_limit=args.cell_limit, secret=SECRET)
        ours = {"points": totals(rows, "student", "points"),
                "seconds": round(time.perf_counter() - start, 1),
                "flagged": sorted({r["student"] for r in rows
                                   if r["notebook_status"].startswith("flagged")})}
        theirs = with_nbgrader(out["instructor"], subs, path.stem, args.cell_limit)
    doc = file_header("grading-matrix", 1, " ".join(shlex.quote(a) for a in sys.argv),
                      {"notebook": path.stem, "cell_limit_s": args.cell_limit,
                       "cpus": os.cpu_count()})
    doc.update({"expected": ARCHETYPES["EXPECTED"], "course_grade": ours, "nbgrader": theirs})
    write_json(args.out, doc)
    print(f"{'student':<18} expected  course grade  nbgrader")
    for who, want in ARCHETYPES["EXPECTED"].items():
        print(f"{who:<18} {want:>8}  {ours['points'].get(who):>12}  "
              f"{theirs['points'].get(who):>8}")
    print(f"time: course grade {ours['seconds']} s, nbgrader {theirs['seconds']} s "
          f"({len(subs)} submissions); flagged by course grade: {', '.join(ours['flagged'])}")
    agree = ours["points"] == theirs["points"] == ARCHETYPES["EXPECTED"]
    print("both graders give the expected points" if agree else "MISMATCH")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
