"""Relabelling speed of the multi-step bodies: batched ``relabel`` versus ``relabel_loop``.

    python benchmarks/bench_relabel.py                 # speed comparison on a small batch
    python benchmarks/bench_relabel.py --full          # + full build of the paper-scale sets
    python benchmarks/bench_relabel.py --full --fraction 0.1   # build a tenth, extrapolate

The comparison relabels the same transitions (reachable states of the nominal body, random
actions) under the same random environments through both paths, checks that they agree bit for
bit and prints relabelled transitions per second and the ratio. ``--full`` builds the paper-scale
data sets (Hopper and Swimmer 80/10/10 paths x 10 environments, Humanoid 40/5/5 x 25) without the
cache and prints the collection and relabelling times per split. ``--fraction f`` runs that share
of every split's paths and extrapolates the full time linearly (relabelling is linear in the
number of transitions; collection is one batched path set per split and is only scaled as well).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from iida_lite.data.relabel import random_transitions, relabel, relabel_loop
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES
from iida_lite.modes import default_to_full

default_to_full()  # a benchmark trains what it measures, never shipped checkpoints


def compare(name: str, n_envs: int, n_transitions: int, nthread: int, seed: int) -> dict:
    """Print and return transitions/s of ``relabel`` and ``relabel_loop`` and their ratio."""
    f = get_body(name)
    rng = np.random.default_rng(seed)
    models = f.build_models(f.space.sample_uniform(n_envs, rng))
    s, a = random_transitions(f, n_transitions, rng)
    t0 = time.perf_counter()
    batched = relabel(f, models, s, a, nthread=nthread)
    t_b = time.perf_counter() - t0
    t0 = time.perf_counter()
    loop = relabel_loop(f, models, s, a)
    t_l = time.perf_counter() - t0
    n = n_envs * n_transitions
    row = {"body": name, "rows": n, "batched_per_s": n / t_b, "loop_per_s": n / t_l,
           "ratio": t_l / t_b, "identical": bool(np.array_equal(batched, loop))}
    print(f"{name:9s} {n:6d} transitions (x{f.frame_skip} mj_step): batched "
          f"{row['batched_per_s']:8.0f}/s ({nthread} threads) | loop {row['loop_per_s']:8.0f}/s "
          f"| ratio {row['ratio']:4.2f}x | identical: {row['identical']}")
    return row


def build_full(name: str, nthread: int, seed: int, fraction: float) -> float:
    """Build the paper-scale sets of ``name`` (no cache); print and return the full seconds."""
    from dataclasses import replace

    from iida_lite.data.multi_step import MultiStepConfig, build_split

    cfg = MultiStepConfig.paper(name, seed)
    if fraction < 1.0:
        cfg = replace(cfg, paths=tuple((s, max(1, int(round(n * fraction))))
                                       for s, n in cfg.paths))
    total = 0.0
    for (split, n), (_, n_full) in zip(cfg.paths, MultiStepConfig.paper(name, seed).paths,
                                       strict=True):
        t0 = time.perf_counter()
        data = build_split(cfg, split, progress=False, nthread=nthread)
        sec = time.perf_counter() - t0
        scale = n_full / n
        total += sec * scale
        lengths = data.meta["path_lengths"]
        print(f"{name:9s} {split:5s}: {n:3d} paths (mean length {np.mean(lengths):6.1f}) x "
              f"{data.n_envs} envs = {data.n_transitions:8d} transitions | collect "
              f"{data.meta['collect_seconds']:6.1f} s, relabel "
              f"{data.meta['relabel_seconds']:7.1f} s"
              f"{f' | x{scale:.1f} -> {sec * scale:7.1f} s' if scale != 1 else ''}")
    label = "extrapolated " if fraction < 1.0 else ""
    print(f"{name:9s} full build, {label}total: {total:.0f} s ({total / 60:.1f} min)")
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bodies", nargs="+", default=list(BODIES), choices=BODIES)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--transitions", type=int, default=200)
    parser.add_argument("--nthread", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--full", action="store_true", help="also build the paper-scale sets")
    parser.add_argument("--fraction", type=float, default=1.0,
                        help="with --full: share of the paths to build (extrapolated)")
    args = parser.parse_args()
    if not 0.0 < args.fraction <= 1.0:
        parser.error("--fraction must lie in (0, 1]")
    print(f"cpus {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
    for name in args.bodies:
        compare(name, args.envs, args.transitions, args.nthread, args.seed)
    if args.full:
        for name in args.bodies:
            build_full(name, args.nthread, args.seed, args.fraction)


if __name__ == "__main__":
    main()
