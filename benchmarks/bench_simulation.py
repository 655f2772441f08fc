"""Simulation speed of the single-step tasks: batched ``simulate`` versus ``simulate_loop``.

    python benchmarks/bench_simulation.py            # speed comparison on a small batch
    python benchmarks/bench_simulation.py --full     # + build time of the paper-scale data sets

The comparison simulates the same pushes through both paths, checks that they agree bit for bit
and prints pushes per second and the ratio. ``--full`` builds the paper-scale sets with parameters
drawn from the ribbon split (Slide Puck 1000/100/100 environments x 10 slides, Push Box 100 x 2000
+ 20 x 100 + 20 x 100 pushes) and prints build times and status counts. ``--box-fraction f``
simulates only a share ``f`` of the Push Box training actions and extrapolates the full time.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from iida_lite.data.ribbons import make_ribbon_split
from iida_lite.envs import SingleStepTask, get_task

FULL_SCALE: dict[str, dict[str, tuple[int, int]]] = {
    "slide_puck": {"train": (1000, 10), "val": (100, 10), "test": (100, 10)},
    "push_box": {"train": (100, 2000), "val": (20, 100), "test": (20, 100)},
}
"""(environments, actions per environment) of every split, as in the paper."""

SPEED_BATCH: dict[str, tuple[int, int]] = {"slide_puck": (20, 10), "push_box": (10, 10)}
"""(environments, actions) of the speed comparison."""


def sample_batch(task: SingleStepTask, params: np.ndarray, k: int, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``k`` initial states and data-collection actions per environment: ``(E, k, ds)``,
    ``(E, k, da)``."""
    n_env = len(params)
    states = task.sample_states(n_env * k, rng)
    actions = task.sample_actions(states, rng)
    return states.reshape(n_env, k, -1), actions.reshape(n_env, k, -1)


def compare_paths(name: str, nthread: int, seed: int) -> None:
    """Print pushes/s of ``simulate`` and ``simulate_loop`` on the same batch, and the ratio."""
    task = get_task(name)
    rng = np.random.default_rng(seed)
    n_env, k = SPEED_BATCH[name]
    params = task.space.sample_uniform(n_env, rng)
    states, actions = sample_batch(task, params, k, rng)
    task.rest_height()  # one-off settle, not part of either path
    t0 = time.perf_counter()
    batched = task.simulate(params, states, actions, nthread=nthread)
    t_batched = time.perf_counter() - t0
    t0 = time.perf_counter()
    loop = task.simulate_loop(params, states, actions)
    t_loop = time.perf_counter() - t0
    same = (np.array_equal(batched.next_states, loop.next_states)
            and np.array_equal(batched.status, loop.status))
    n = n_env * k
    steps = batched.duration_s.sum() / task.dt
    print(f"{name:11s} {n:5d} pushes ({steps / n:6.0f} steps each): "
          f"batched {n / t_batched:8.1f} pushes/s ({steps / t_batched:9.0f} steps/s, "
          f"{nthread} threads) | loop {n / t_loop:8.1f} pushes/s ({steps / t_loop:9.0f} steps/s) "
          f"| ratio {t_loop / t_batched:5.2f}x | identical: {same}")


def build_full(name: str, nthread: int, seed: int, box_fraction: float = 1.0) -> None:
    """Simulate the paper-scale data set of ``name`` and print times and status counts."""
    task = get_task(name)
    split = make_ribbon_split(task.space, seed)
    rng = np.random.default_rng(seed)
    total_time, total_cpu, total_pushes = 0.0, 0.0, 0
    for split_name, (n_env, k) in FULL_SCALE[name].items():
        scale = box_fraction if (name == "push_box" and split_name == "train") else 1.0
        k_run = max(1, int(round(k * scale)))
        params = split.sample(split_name, n_env, rng)
        states, actions = sample_batch(task, params, k_run, rng)
        t0, c0 = time.perf_counter(), time.process_time()
        result = task.simulate(params, states, actions, nthread=nthread, progress=True)
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        extrapolated = elapsed * k / k_run
        total_time += extrapolated
        total_cpu += cpu * k / k_run
        total_pushes += n_env * k
        moved = np.linalg.norm(result.next_states[..., :2] - states[..., :2], axis=-1)
        note = "" if k_run == k else f" (ran {k_run} of {k} actions; full ~{extrapolated:.0f} s)"
        print(f"{name:11s} {split_name:5s} {n_env:5d} envs x {k_run:5d}: {elapsed:7.1f} s "
              f"(CPU {cpu:.1f} s){note}; "
              f"status {result.summary()}; moved > 1 cm: {np.mean(moved > 0.01):.1%}; "
              f"median move {np.median(moved) * 100:.1f} cm; median duration "
              f"{np.median(result.duration_s):.2f} s")
    print(f"{name:11s} full scale: {total_pushes} pushes in {total_time:.0f} s "
          f"({total_time / 60:.1f} min{', extrapolated' if box_fraction < 1 else ''}); "
          f"CPU time {total_cpu:.0f} s, i.e. {total_cpu / nthread / 60:.1f} min on {nthread} "
          f"free cores")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="also build the paper-scale data")
    parser.add_argument("--nthread", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="+", default=["slide_puck", "push_box"])
    parser.add_argument("--box-fraction", type=float, default=1.0,
                        help="share of the Push Box training actions to simulate with --full")
    args = parser.parse_args(argv)
    if not 0.0 < args.box_fraction <= 1.0:
        parser.error(f"--box-fraction must be in (0, 1], got {args.box_fraction}")
    print(f"{os.cpu_count()} CPUs, nthread={args.nthread}")
    for name in args.tasks:
        compare_paths(name, args.nthread, args.seed)
    if args.full:
        for name in args.tasks:
            build_full(name, args.nthread, args.seed, args.box_fraction)


if __name__ == "__main__":
    main()
