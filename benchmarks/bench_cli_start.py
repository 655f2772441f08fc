"""How long the command line takes to start, here and in an older revision, side by side.

    python benchmarks/bench_cli_start.py --base 59cc6b5 --out data/results/cli-start-times.json

Each command runs ``--repeats`` times in this checkout and in a temporary worktree of ``--base``
(alternating, so both meet the same load), as ``python -m iida_lite ...`` with that checkout's
package first on ``sys.path``; the median wall time of each and their ratio (base / now) are
printed and, with ``--out``, written as JSON. The commands are the fast paths of the CLI:
``--help`` (no torch, no MuJoCo) and a robot dry run on the simulated arm (MuJoCo, no torch).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FORMAT = "iida-lite-cli-start-times"
COMMANDS = {
    "help": ["--help"],
    "robot dry-run": ["robot", "dry-run", "--robot", "sim", "--no-camera", "--object",
                      "green_cup", "--angle", "1.57", "--velocity", "0.8"],
}


def time_command(root: Path, args: list[str]) -> float:
    """Wall seconds of ``python -m iida_lite ARGS`` run in ``root`` (its package imported)."""
    env = {**os.environ, "PYTHONPATH": str(root), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "iida_lite", *args], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    seconds = time.perf_counter() - start
    if out.returncode != 0:
        raise RuntimeError(f"`python -m iida_lite {' '.join(args)}` failed in {root}: "
                           f"{out.stderr.strip()[-500:]}")
    return seconds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--base", required=True, help="git revision to compare with")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None, help="write the times here (JSON)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1; got {args.repeats}")
    base = subprocess.run(["git", "rev-parse", "--short", args.base], cwd=REPO,
                          capture_output=True, text=True)
    if base.returncode != 0:
        parser.error(f"--base {args.base!r} is not a revision of {REPO}")
    rev = base.stdout.strip()
    now = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                         text=True).stdout.strip()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), rev], cwd=REPO,
                       check=True, capture_output=True)
        try:
            for name, cmd in COMMANDS.items():
                times: dict[str, list[float]] = {"base": [], "now": []}
                for _ in range(args.repeats):
                    times["base"].append(time_command(old, cmd))
                    times["now"].append(time_command(REPO, cmd))
                med = {k: statistics.median(v) for k, v in times.items()}
                rows[name] = {"command": "python -m iida_lite " + " ".join(cmd),
                              "base_s": round(med["base"], 2), "now_s": round(med["now"], 2),
                              "ratio": round(med["base"] / med["now"], 1),
                              "runs": {k: [round(t, 3) for t in v] for k, v in times.items()}}
                r = rows[name]
                print(f"{name:<14} {rev}: {r['base_s']:6.2f} s   {now}: {r['now_s']:6.2f} s   "
                      f"{r['ratio']:.1f}x faster", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=REPO,
                           capture_output=True)
    if args.out is not None:
        doc = {"format": FORMAT, "version": 1,
               "command": "python benchmarks/bench_cli_start.py " + " ".join(argv or sys.argv[1:]),
               "base": rev, "now": now, "cpus": os.cpu_count(),
               "load_average": os.getloadavg()[0],
               "created": time.strftime("%Y-%m-%d %H:%M:%S"), "commands": rows}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp_out = args.out.with_suffix(".tmp")
        tmp_out.write_text(json.dumps(doc, indent=1) + "\n")
        tmp_out.replace(args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
