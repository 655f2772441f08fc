"""Wall time of a smoke Table I grid, serial in one process against ``--launcher local``.

    python benchmarks/bench_launch.py                  # 2 tasks x 2 methods x 2 seeds, 2 jobs
    python benchmarks/bench_launch.py --jobs 4 --steps 500

The grid (Robot and Hopper, DR and IIDA average pooling, seeds 0 and 1, smoke scale) runs
with ``run_experiment`` per task in this process (how ``table1`` ran every sweep before the
launcher), first at torch's default thread count (every core), then at the workers' count
(``cores // jobs``), and once through ``launch(..., LaunchSettings("local", jobs))``; each with
its own empty cache (``IIDA_CACHE``) so none reuses another's models. Prints the three wall
times and the ratios

* local / serial at the default threads: what a user gains over ``table1`` without a launcher;
* serial at the workers' threads / serial at the default: what one process gets from the extra
  threads, which the workers give up (why two jobs on two cores take more than half);
* local / serial at the workers' threads: the launcher's own overhead (ideal 1 / jobs);

and whether the results files hold the same numbers (method, seed, test MSE, best validation
MSE, best step): the launcher must match the serial run at the workers' thread count bit for bit
(the exit code says so); against the default-thread run, the larger models may differ in their
last bits (MKL splits large matrix products by thread). On a shared machine the ratios depend on
what else runs: the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import torch

from iida_lite.experiments.launch import LaunchSettings, launch, table1_jobs, worker_threads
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
    default_threads = torch.get_num_threads()
    n_jobs = sum(len(c.methods) * len(c.seeds) for c in configs)
    threads_each = worker_threads(args.jobs, n_jobs)
    serial = {}
    for threads in dict.fromkeys((default_threads, threads_each)):
        torch.set_num_threads(threads)
        os.environ["IIDA_CACHE"] = str(root / f"cache-serial-{threads}")
        t0 = time.perf_counter()
        for cfg in configs:
            run_experiment(cfg, root / f"serial-{threads}" / f"table1-{cfg.task}.json",
                           progress=False)
        serial[threads] = time.perf_counter() - t0
        print(f"serial, {threads} thread(s):     {serial[threads]:7.1f} s", flush=True)
    torch.set_num_threads(default_threads)
    os.environ["IIDA_CACHE"] = str(root / "cache-local")
    jobs = [j for cfg in configs
            for j in table1_jobs(cfg, root / "local" / f"table1-{cfg.task}.json")]
    (root / "local").mkdir()
    t0 = time.perf_counter()
    report = launch(jobs, LaunchSettings(launcher="local", jobs=args.jobs), progress=None)
    local = time.perf_counter() - t0
    print(f"local, {args.jobs} jobs x {threads_each} thread(s): {local:7.1f} s  "
          f"({len(report.failed)} failed; jobs' own seconds "
          f"{sum(report.job_seconds.values()):.1f})")

    def same(threads: int) -> bool:
        return all(numbers(root / f"serial-{threads}" / f"table1-{c.task}.json")
                   == numbers(root / "local" / f"table1-{c.task}.json") for c in configs)

    print(f"local / serial at {default_threads} thread(s): {local / serial[default_threads]:.2f}; "
          f"same results: {same(default_threads)}")
    if threads_each != default_threads:
        print(f"serial at {threads_each} / at {default_threads} thread(s): "
              f"{serial[threads_each] / serial[default_threads]:.2f}")
        print(f"local / serial at {threads_each} thread(s): "
              f"{local / serial[threads_each]:.2f} (ideal {1 / args.jobs:.2f}); "
              f"same results: {same(threads_each)}")
    print(f"load average after {os.getloadavg()[0]:.1f}")
    return 0 if same(threads_each) and not report.failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
