"""One paper-scale Humanoid validation pass: the evaluation fast path against the plain path.

    python benchmarks/bench_eval.py                       # 115 000 queries x N = 128, c = 111
    python benchmarks/bench_eval.py --methods iida-mean --per-env 1000   # a quicker look

The validation set has the paper-scale Humanoid's shape (25 environments x 4 600 transitions,
state 47, action 17: context points of 111 numbers) with synthetic dynamics; models are
freshly initialised at the paper's sizes with a fitted normaliser (the cost of a pass does not
depend on the weights). For every model: wall time of ``per_transition_mse(..., fast=False)``
(sample, gather ``(B, N, 111)`` points, ``predict``) and of the default fast path (see
``train.loop.per_transition_mse``), their ratio, and the largest relative difference of the
two MSEs (both on the same contexts). The LSTM has no fast path: its two times are one path.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.models.registry import make_model
from iida_lite.train.loop import per_transition_mse, resolve_device

MODELS = {"dr": ("dr", {}), "iida-mean": ("iida-mean", {}),
          "iida-lstm": ("iida-lstm", {}),
          "iida-transformer": ("iida-transformer", {"block": "standard"}),
          "iida-transformer faithful": ("iida-transformer", {"block": "faithful"})}


def humanoid_like(n_envs: int = 25, per_env: int = 4600, ds: int = 47, da: int = 17,
                  seed: int = 0) -> ContextDataset:
    """A validation-sized data set of the paper-scale Humanoid's shape (synthetic dynamics)."""
    rng = np.random.default_rng(seed)
    env = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(env.size, ds)).astype(np.float32)
    a = rng.uniform(-1, 1, size=(env.size, da)).astype(np.float32)
    gain = rng.normal(size=(n_envs, ds, da)).astype(np.float32) * 0.05
    s2 = s + np.einsum("mij,mj->mi", gain[env], a)
    return ContextDataset.from_arrays(s, a, s2, env, family="synthetic-humanoid")


def time_pass(model, data, n_context: int, fast: bool, batch_size: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    err = per_transition_mse(model, data, n_context, seed=1000, batch_size=batch_size,
                             fast=fast)
    return time.perf_counter() - t0, float(err.mean())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=list(MODELS), choices=list(MODELS))
    p.add_argument("--envs", type=int, default=25)
    p.add_argument("--per-env", type=int, default=4600)
    p.add_argument("--n-context", type=int, default=128)
    p.add_argument("--batch-size", type=int, default=1024)
    p.add_argument("--device", default="auto")
    args = p.parse_args(argv)
    device = resolve_device(args.device)
    data = humanoid_like(args.envs, args.per_env)
    print(f"{data!r}; N = {args.n_context}; batch {args.batch_size}; device {device}; torch "
          f"{torch.__version__}, {torch.get_num_threads()} threads, {os.cpu_count()} cores "
          f"({platform.processor() or platform.machine()}); load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'model':<28}{'plain s':>10}{'fast s':>10}{'plain/fast':>12}{'rel. MSE diff':>15}")
    for name in args.methods:
        method, overrides = MODELS[name]
        model = make_model(method, data.state_dim, data.action_dim, seed=0, **overrides)
        model.fit_normalizer(data)
        model.to(device)
        t_fast, m_fast = time_pass(model, data, args.n_context, True, args.batch_size)
        t_plain, m_plain = time_pass(model, data, args.n_context, False, args.batch_size)
        print(f"{name:<28}{t_plain:>10.2f}{t_fast:>10.2f}{t_plain / t_fast:>11.1f}x"
              f"{abs(m_fast - m_plain) / m_plain:>15.1e}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
