"""A reader's first run of every chapter in load mode: wall time per chapter, on an empty cache.

    python benchmarks/bench_load_mode.py --out data/results/load-mode-times.json
    python benchmarks/bench_load_mode.py --chapters 02 08
    python benchmarks/bench_load_mode.py --chapters 10 --out data/results/load-mode-times.json

With ``--chapters`` and an existing ``--out``, the chapters run replace their entries and the
others are kept; every entry records the command and time that measured it.

Each chapter runs alone (one after the other, never two at once), executed as a reader's
Jupyter would (``nbclient``, kernel ``python3``), in load mode with ``IIDA_CHECKPOINTS_STRICT=1``
(a model that is not shipped is an error, so nothing is trained) and with its **own empty**
``IIDA_CACHE`` and ``IIDA_RESULTS``: the time includes simulating every dataset the chapter
shows. The load average before and after each chapter is recorded, so a run on a busy machine
can be told from one on an idle machine. The README's notebook table quotes the shipped file
(``tests/test_docs.py`` checks that it does); the issue's bound is 300 s per chapter.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FORMAT = "iida-lite-load-mode-times"


def run_chapter(path: Path, timeout_s: int) -> dict:
    """Execute one chapter in load mode on a fresh cache; its seconds, outcome, load averages."""
    from nbclient.exceptions import CellExecutionError

    from iida_lite.course.checkpoints import first_run_env, run_notebook

    with tempfile.TemporaryDirectory() as tmp:
        before = os.getloadavg()[0]
        start = time.perf_counter()
        error = None
        try:
            run_notebook(path, timeout_s, first_run_env(tmp))
        except CellExecutionError as err:
            error = str(err).splitlines()[-1][:300] if str(err) else "cell error"
        seconds = time.perf_counter() - start
    return {"seconds": round(seconds, 1), "ok": error is None, "error": error,
            "load_before": round(before, 2), "load_after": round(os.getloadavg()[0], 2)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chapters", nargs="*", default=None,
                        help="two-digit chapter numbers (default: all)")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per cell")
    parser.add_argument("--out", type=Path, default=None, help="write the times here (JSON)")
    args = parser.parse_args(argv)
    notebooks = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    if args.chapters:
        wanted = set(args.chapters)
        unknown = wanted - {p.name[:2] for p in notebooks}
        if unknown:
            parser.error(f"unknown chapters {sorted(unknown)}; have "
                         f"{[p.name[:2] for p in notebooks]}")
        notebooks = [p for p in notebooks if p.name[:2] in wanted]
    if args.out is not None and args.out.exists() and not args.out.is_file():
        parser.error(f"--out {args.out} is not a file")
    import mujoco
    import torch

    command = "python benchmarks/bench_load_mode.py " + " ".join(argv or sys.argv[1:])
    chapters = {}
    for path in notebooks:
        chapters[path.stem] = {**run_chapter(path, args.timeout), "command": command,
                               "measured": time.strftime("%Y-%m-%d %H:%M:%S")}
        r = chapters[path.stem]
        print(f"{path.stem:<24} {r['seconds']:7.1f} s  {'ok' if r['ok'] else r['error']}  "
              f"(load average {r['load_before']} -> {r['load_after']})", flush=True)
    if args.out is not None and args.out.is_file() and args.chapters:
        # some chapters remeasured: the others keep their entries (each says when and how)
        old = json.loads(args.out.read_text())
        if old.get("format") != FORMAT:
            raise SystemExit(f"{args.out} is not a {FORMAT} file")
        chapters = {**old["chapters"], **chapters}
    doc = {"format": FORMAT, "version": 1, "command": command,
           "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "python": platform.python_version(), "torch": torch.__version__,
                       "mujoco": mujoco.__version__},
           "created": time.strftime("%Y-%m-%d %H:%M:%S"), "chapters": chapters}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
        tmp.replace(args.out)
        print(f"wrote {args.out}")
    return 0 if all(r["ok"] for r in chapters.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
