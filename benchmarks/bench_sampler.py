"""Context sampling without replacement: the key-based draw against rejection, per batch.

    python benchmarks/bench_sampler.py                 # paper-scale body sizes
    python benchmarks/bench_sampler.py --repeats 50

``ContextDataset.context_indices`` draws ``N`` distinct context points per query. The key-based
draw gives every member of the query's environment a random key and keeps the ``N`` smallest:
``O(B * M)`` for ``M`` transitions per environment. Rejection (``_distinct_draws``) draws ``N``
indices with replacement and redraws the rows that repeat one: ``O(B * N)``. The data set picks
rejection above ``context.LARGE_ENV`` transitions per environment. Sizes below are those of the
multi-step bodies: CPU scale (4 000 training transitions per environment), paper scale
(Humanoid 40 000, Hopper and Swimmer 80 000 training; 10 000 for validation).

Prints ms per batch of each draw and the ratio key-based / rejection. Measured on the project's
2-core CPU machine while two training jobs shared it (numpy 2.4.6): key-based / rejection =
46x at 4 000 per environment (B 64, N 32; that size stays key-based, so the CPU-scale results
keep their exact samples), 11x at 10 000 (B 1024, N 128: a validation batch), 132x at 40 000 and
227x at 80 000 (B 64, N 128: a paper-scale training batch, 157 ms -> 0.7 ms). In a paper-scale
Swimmer DR run that lifted training from 13 to ~240 steps/s.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from iida_lite.data import context
from iida_lite.data.context import ContextDataset


def dataset(per_env: int, n_envs: int = 10) -> ContextDataset:
    """``n_envs`` environments of ``per_env`` one-dimensional transitions (values irrelevant)."""
    x = np.zeros((per_env * n_envs, 1), dtype=np.float32)
    return ContextDataset.from_arrays(x, x, x, np.repeat(np.arange(n_envs), per_env),
                                      family="bench")


def ms_per_batch(d: ContextDataset, batch: int, n: int, repeats: int, rejection: bool) -> float:
    """Median wall time (ms) of one ``context_indices`` call, forcing one of the two draws."""
    saved = context.LARGE_ENV
    context.LARGE_ENV = 0 if rejection else 10**12
    try:
        rng = np.random.default_rng(0)
        times = []
        for _ in range(repeats):
            q = rng.integers(0, d.n_transitions, size=batch)
            t0 = time.perf_counter()
            d.context_indices(q, n, rng)
            times.append(time.perf_counter() - t0)
    finally:
        context.LARGE_ENV = saved
    return 1e3 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(f"numpy {np.__version__}, {platform.processor() or platform.machine()}")
    print(f"{'per env':>8} {'B':>5} {'N':>4} {'keys ms':>9} {'reject ms':>10} {'ratio':>7}")
    for per_env, batch, n in ((4000, 64, 32), (10000, 1024, 128), (40000, 64, 128),
                              (80000, 64, 128)):
        d = dataset(per_env)
        keys = ms_per_batch(d, batch, n, args.repeats, rejection=False)
        rej = ms_per_batch(d, batch, n, args.repeats, rejection=True)
        print(f"{per_env:>8} {batch:>5} {n:>4} {keys:>9.2f} {rej:>10.3f} {keys / rej:>7.1f}x")


if __name__ == "__main__":
    main()
