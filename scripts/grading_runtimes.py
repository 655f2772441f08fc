"""What grading a class costs: ``course grade``'s time per untouched student notebook of every
chapter, cold (an empty dataset cache, as the first submission of a term meets it) and warm (the
cache the first run filled), and the slowest cell of each (what ``export.CELL_LIMIT`` must
exceed). Smoke mode, grading mode, one notebook at a time. Writes a JSON file and prints the
table that docs/teaching.md shows.

    python scripts/grading_runtimes.py --out data/results/grading-runtimes.json
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import nbformat

from iida_lite.course import export
from iida_lite.io import file_header, write_json


def cell_seconds(nb: nbformat.NotebookNode) -> list[float]:
    """Seconds each executed code cell took (nbclient's timing metadata), ``(cells,)``."""
    out = []
    for cell in nb.cells:
        t = cell.get("metadata", {}).get("execution", {})
        if cell.cell_type == "code" and "iopub.execute_input" in t and "shell.execute_reply" in t:
            start, end = (datetime.fromisoformat(t[k].replace("Z", "+00:00"))
                          for k in ("iopub.execute_input", "shell.execute_reply"))
            out.append((end - start).total_seconds())
    return out


def time_one(path: Path, instructor: nbformat.NotebookNode) -> dict:
    """One untouched notebook graded: wall seconds, the slowest cell and the problems met."""
    prepared = export.prepare_submission(nbformat.read(path, as_version=4), instructor)
    start = time.perf_counter()
    executed, problems = export.run_submission(prepared, path, time_limit=3600,
                                               cell_limit=3600, smoke=True)
    wall = time.perf_counter() - start
    cells = cell_seconds(executed) if executed is not None else []
    verdicts = {}  # an untouched notebook: every graded cell must say "not attempted"
    for cell in executed.cells if executed is not None else []:
        gid = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id", "")
        if cell.cell_type == "code" and cell.get("metadata", {}).get("nbgrader", {}).get(
                "grade"):
            verdicts[gid] = export.cell_verdict(cell, gid.endswith("-hidden"))[0]
    return {"seconds": round(wall, 1), "slowest_cell_s": round(max(cells, default=0.0), 1),
            "problems": problems, "verdicts": verdicts}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--chapters", nargs="*", default=None, help="two digits each (default all)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    paths = export.chapter_notebooks("all")
    if args.chapters:
        paths = [p for p in paths if p.name[:2] in args.chapters]
    rows = {}
    with tempfile.TemporaryDirectory(prefix="iida-runtimes-") as tmp:
        out = export.export("all", Path(tmp) / "h", secret="runtimes")
        for p in paths:
            student = out["student"] / "notebooks" / p.name
            instructor = export.instructor_notebook(nbformat.read(p, as_version=4), p.name[:2],
                                                    secret="runtimes")
            with tempfile.TemporaryDirectory(prefix="iida-cache-") as cache:
                os.environ["IIDA_CACHE"] = cache  # the kernels inherit it
                cold = time_one(student, instructor)
                warm = time_one(student, instructor)
            rows[p.stem] = {"cold": cold, "warm": warm}
            odd = {g: v for g, v in {**cold["verdicts"], **warm["verdicts"]}.items()
                   if v != "not attempted"}
            print(f"{p.stem}: cold {cold['seconds']} s, warm {warm['seconds']} s, slowest cell "
                  f"{max(cold['slowest_cell_s'], warm['slowest_cell_s'])} s "
                  f"{cold['problems'] + warm['problems'] or ''} {odd or ''}", flush=True)
    doc = file_header("grading-runtimes", 1, " ".join(shlex.quote(a) for a in sys.argv),
                      {"mode": "smoke", "grader": "course grade", "cpus": os.cpu_count()})
    doc["notebooks"] = rows
    write_json(args.out, doc)
    print("\n| chapter | cold (s) | warm (s) | slowest cell (s) |\n|---|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {r['cold']['seconds']:.0f} | {r['warm']['seconds']:.0f} | "
              f"{max(r['cold']['slowest_cell_s'], r['warm']['slowest_cell_s']):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
