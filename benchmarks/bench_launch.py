"""Wall time of a smoke Table I grid, serial in one process against ``--launcher local``.

    python benchmarks/bench_launch.py                  # 2 tasks x 2 methods x 2 seeds, 2 jobs
    python benchmarks/bench_launch.py --jobs 4 --steps 500

The grid (Robot and Hopper, DR and IIDA average pooling, seeds 0 and 1, smoke scale) runs once
with ``run_experiment`` per task in this process (how ``table1`` ran every sweep before the
launcher) and once through ``launch(..., LaunchSettings("local", jobs))``, each with its own
empty cache (``IIDA_CACHE``) so neither reuses the other's models. Prints both wall times, their
ratio and whether the two sets of results files hold the same numbers (method, seed, test MSE,
best validation MSE, best step). On a shared machine the ratio depends on what else runs: the
load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from iida_lite.experiments.launch import LaunchSettings, launch, table1_jobs
from iida_lite.experiments.results import load_results
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import run_experiment
from iida_lite.modes import default_to_full

default_to_full()  # a benchmark trains what it measures, never shipped checkpoints


def numbers(path: Path) -> list[tuple]:
    res = load_results(path)
    return [(r["method"], r["seed"], r["test_mse"], r["best_val_mse"], r["best_step"])
            for r in res["runs"]]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["robot_slide", "hopper"])
    p.add_argument("--methods", nargs="+", default=["dr", "iida-mean"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--steps", type=int, default=None, help="default: the smoke scale's")
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args(argv)
    configs = [ExperimentConfig(task=t, methods=tuple(args.methods), seeds=tuple(args.seeds),
                                scale="smoke", steps=args.steps, device="cpu")
               for t in args.tasks]
    root = Path(tempfile.mkdtemp(prefix="bench-launch-"))
    print(f"grid: {args.tasks} x {args.methods} x seeds {args.seeds}, smoke scale; "
          f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f}; files in {root}")
    os.environ["IIDA_CACHE"] = str(root / "cache-serial")
    t0 = time.perf_counter()
    for cfg in configs:
        run_experiment(cfg, root / "serial" / f"table1-{cfg.task}.json", progress=False)
    serial = time.perf_counter() - t0
    print(f"serial (one process):    {serial:7.1f} s", flush=True)
    os.environ["IIDA_CACHE"] = str(root / "cache-local")
    jobs = [j for cfg in configs
            for j in table1_jobs(cfg, root / "local" / f"table1-{cfg.task}.json")]
    (root / "local").mkdir()
    t0 = time.perf_counter()
    report = launch(jobs, LaunchSettings(launcher="local", jobs=args.jobs), progress=None)
    local = time.perf_counter() - t0
    print(f"local, {args.jobs} jobs:           {local:7.1f} s  ({len(report.failed)} failed)")
    same = all(numbers(root / "serial" / f"table1-{c.task}.json")
               == numbers(root / "local" / f"table1-{c.task}.json") for c in configs)
    print(f"local / serial wall time: {local / serial:.2f}; same results: {same}; "
          f"load average after {os.getloadavg()[0]:.1f}")
    return 0 if same and not report.failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
