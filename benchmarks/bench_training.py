"""Training throughput of DR and every IIDA encoder (paper sizes), and time-to-quality helpers.

    python benchmarks/bench_training.py                 # Slide Puck sizes: ds=18, da=5
    python benchmarks/bench_training.py --steps 500 --device cuda

Throughput is measured through ``fit`` (sampler, forward, backward, Adam: everything a real run
does) at batch 64 and 8 context points, on a synthetic data set of the requested dimensions; the
one validation pass at the end is on a tiny set. The table gives steps/s, ms/step and the cost of
one step relative to DR.

``time_to_quality`` trains until a validation MSE threshold is reached (``target_val_mse``) and
returns the wall time; use it with real data sets (e.g. Slide Puck) to compare encoders by the
time they need rather than by steps.
"""

from __future__ import annotations

import argparse
import platform
import statistics
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.models.registry import make_model
from iida_lite.train.loop import TrainConfig, fit, resolve_device

#: (label, registry name, overrides) of the benchmarked models; paper sizes by default
MODELS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("dr", "dr", {}),
    ("iida-mean", "iida-mean", {}),
    ("iida-lstm (2x256)", "iida-lstm", {}),
    ("iida-lstm (1x256, code)", "iida-lstm", {"num_layers": 1}),
    ("iida-transformer standard", "iida-transformer", {"block": "standard"}),
    ("iida-transformer faithful", "iida-transformer", {"block": "faithful"}),
)


def synthetic_dataset(state_dim: int, action_dim: int, n_envs: int = 50, per_env: int = 64,
                      seed: int = 0, gain_scale: float = 0.1) -> ContextDataset:
    """Random linear dynamics ``s' = s + A_e a`` with a different ``A_e`` per environment
    (entries ~ N(0, gain_scale^2))."""
    rng = np.random.default_rng(seed)
    gains = rng.normal(size=(n_envs, state_dim, action_dim)) * gain_scale
    env = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(env.size, state_dim))
    a = rng.uniform(-1, 1, size=(env.size, action_dim))
    s2 = s + np.einsum("mij,mj->mi", gains[env], a)
    return ContextDataset.from_arrays(s, a, s2, env, family="synthetic")


def steps_per_second(name: str, train: ContextDataset, val: ContextDataset, steps: int,
                     batch_size: int = 64, n_context: int = 8, device: str = "auto",
                     repeats: int = 3, warmup: int = 20, **overrides: Any) -> float:
    """Median training throughput (gradient steps per second) of ``fit`` over ``repeats``."""
    rates = []
    for r in range(repeats + 1):
        model = make_model(name, train.state_dim, train.action_dim, seed=r, **overrides)
        n = warmup if r == 0 else steps
        cfg = TrainConfig(steps=n, eval_every=n, batch_size=batch_size, n_context=n_context,
                          device=device, seed=r)
        res = fit(model, train, val, cfg)
        if r > 0:  # the first run only warms up kernels and caches
            rates.append(res.steps_done / res.wall_time_s)
    return statistics.median(rates)


@dataclass(frozen=True)
class QualityTime:
    """Result of ``time_to_quality``: wall seconds and steps to reach ``threshold`` (None if the
    budget ran out first), and the best validation MSE seen."""

    name: str
    threshold: float
    seconds: float | None
    steps: int | None
    best_val_mse: float


def time_to_quality(name: str, train: ContextDataset, val: ContextDataset, threshold: float,
                    config: TrainConfig | None = None, seed: int = 0,
                    **overrides: Any) -> QualityTime:
    """Train ``name`` until validation MSE (original units) <= ``threshold``.

    ``config`` bounds the run (``steps``, ``max_seconds``) and sets ``eval_every`` (the time
    resolution); ``target_val_mse`` is set to ``threshold``.
    """
    config = (config or TrainConfig(steps=20_000, eval_every=100, max_seconds=600.0))
    config = config.replace(target_val_mse=threshold, seed=seed)
    model = make_model(name, train.state_dim, train.action_dim, seed=seed, **overrides)
    res = fit(model, train, val, config)
    reached = res.stop_reason == "target_val_mse"
    return QualityTime(name, threshold, res.history["time_s"][-1] if reached else None,
                       res.steps_done if reached else None, res.best_val_mse)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--state-dim", type=int, default=18, help="Slide Puck: 18")
    p.add_argument("--action-dim", type=int, default=5, help="Slide Puck: 5")
    p.add_argument("--steps", type=int, default=300, help="timed steps per repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--n-context", type=int, default=8)
    p.add_argument("--device", default="auto")
    p.add_argument("--threads", type=int, default=None,
                   help="torch intra-op threads (default: torch's choice)")
    args = p.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)

    per_env = max(64, 2 * args.n_context)  # room for N context points besides the query
    train = synthetic_dataset(args.state_dim, args.action_dim, per_env=per_env, seed=0)
    val = synthetic_dataset(args.state_dim, args.action_dim, n_envs=4, per_env=per_env, seed=1)
    device = resolve_device(args.device)
    print(f"torch {torch.__version__} | {device} | {torch.get_num_threads()} threads | "
          f"{platform.processor() or platform.machine()} | ds={args.state_dim} "
          f"da={args.action_dim} batch={args.batch_size} N={args.n_context} | median of "
          f"{args.repeats} x {args.steps} steps")
    rows = []
    for label, name, overrides in MODELS:
        rate = steps_per_second(name, train, val, args.steps, args.batch_size, args.n_context,
                                str(device), args.repeats, **overrides)
        rows.append((label, rate))
        print(f"  measured {label}: {rate:.0f} steps/s", flush=True)
    dr_rate = rows[0][1]
    print(f"\n{'model':<28}{'steps/s':>10}{'ms/step':>10}{'cost vs DR':>12}")
    for label, rate in rows:
        print(f"{label:<28}{rate:>10.0f}{1e3 / rate:>10.2f}{dr_rate / rate:>11.1f}x")


if __name__ == "__main__":
    main()
