"""iMAML training throughput: tasks vectorised with ``torch.func.vmap`` vs a Python loop.

    python benchmarks/bench_imaml.py                       # paper sizes, CPU, a few steps
    python benchmarks/bench_imaml.py --steps 10 --device cuda
    python benchmarks/bench_imaml.py --threads 1            # pin torch's intra-op threads

One training step is exactly what ``training.fit`` does per step: sample a batch (64 queries,
8 context points each, from a synthetic family ``s' = s + A_e a``), ``model.loss(batch)`` (16
inner SGD steps per task), ``loss.backward()`` (5 CG iterations of Hessian-vector products per
task), one Adam step (lr 2.5e-3). Paper sizes: a 2x512 MLP. Two sets of dims: Slide-Puck-like
``ds = da = 2`` and ``ds = da = 4``. ``vectorize=False`` runs the same per-task functions in a
Python loop over the 64 tasks (same numbers; checked once here).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_training import synthetic_dataset  # noqa: E402

from iida_lite.data.context import ContextDataset  # noqa: E402
from iida_lite.models.imaml import IMAMLModel  # noqa: E402
from iida_lite.models.registry import make_model  # noqa: E402
from iida_lite.train.loop import resolve_device  # noqa: E402


def synthetic_family(state_dim: int, action_dim: int) -> ContextDataset:
    """Linear dynamics ``s' = s + A_e a``, 32 environments x 64 transitions, gains ~ N(0, 0.3^2)."""
    return synthetic_dataset(state_dim, action_dim, n_envs=32, seed=0, gain_scale=0.3)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def steps_per_second(data: ContextDataset, vectorize: bool, steps: int, warmup: int,
                     device: torch.device, batch_size: int = 64, n_context: int = 8,
                     seed: int = 0) -> tuple[float, float, IMAMLModel]:
    """Training steps per wall second and per CPU second of this process (robust to other
    processes on a shared machine) of iMAML (paper sizes) over ``steps`` timed steps."""
    model = make_model("imaml", data.state_dim, data.action_dim, seed=seed,
                       vectorize=vectorize).to(device)
    model.fit_normalizer(data)
    opt = torch.optim.Adam(model.parameters(), lr=2.5e-3)
    rng = np.random.default_rng(seed)
    for i in range(warmup + steps):
        if i == warmup:
            _sync(device)
            t0, c0 = time.perf_counter(), time.process_time()
        batch = data.sample_batch(batch_size, n_context, rng, device)
        loss = model.loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    _sync(device)
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0), model


def check_same_numbers(data: ContextDataset, device: torch.device) -> float:
    """Relative difference of the meta-gradient between vmap and the loop on one batch, in
    float64 (in float32 a task whose curvature test ``p^T A p <= 0`` is borderline can take the
    other branch, so the two may differ by more than rounding)."""
    grads = []
    for vec in (True, False):
        model = make_model("imaml", data.state_dim, data.action_dim, seed=0,
                           vectorize=vec).to(device)
        model.fit_normalizer(data)
        model.double()
        batch = data.sample_batch(64, 8, np.random.default_rng(1), device)
        batch = dataclasses.replace(batch, s=batch.s.double(), a=batch.a.double(),
                                    s_next=batch.s_next.double(),
                                    context=batch.context.double())
        model.loss(batch).backward()
        grads.append(torch.cat([p.grad.reshape(-1) for p in model.parameters()]))
    return float((grads[0] - grads[1]).norm() / grads[1].norm())


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3, help="timed steps per measurement")
    p.add_argument("--warmup", type=int, default=1, help="untimed steps first")
    p.add_argument("--loop-steps", type=int, default=None,
                   help="timed steps of the Python loop (default: --steps)")
    p.add_argument("--device", default="cpu", help="'cpu', 'cuda', 'auto', ...")
    p.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    p.add_argument("--dims", default="2x2,4x4", help="comma-separated ds x da pairs")
    args = p.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor()
    print(f"iMAML training throughput: batch 64, N = 8, MLP 2x512, 16 inner steps, 5 CG steps; "
          f"device {device} ({name or platform.machine()}), torch {torch.__version__}, "
          f"{torch.get_num_threads()} intra-op threads")
    print("steps/s per wall second (per CPU second of this process in brackets)")
    print(f"{'ds x da':>8} {'vmap steps/s':>16} {'loop steps/s':>16} {'ratio':>12} "
          f"{'CG iters':>9} {'neg. curv.':>10} {'vmap=loop (f64)':>16}")
    for pair in args.dims.split(","):
        ds, da = (int(v) for v in pair.lower().split("x"))
        data = synthetic_family(ds, da)
        vec, vec_cpu, model = steps_per_second(data, True, args.steps, args.warmup, device)
        loop, loop_cpu, _ = steps_per_second(data, False, args.loop_steps or args.steps,
                                             args.warmup, device)
        info = model.last_cg_info
        diff = check_same_numbers(data, device)
        print(f"{pair:>8} {vec:6.3f} ({vec_cpu:6.3f}) {loop:6.3f} ({loop_cpu:6.3f}) "
              f"{vec / loop:4.1f}x ({vec_cpu / loop_cpu:3.1f}x) "
              f"{info['iterations'].float().mean().item():9.2f} "
              f"{info['negative_curvature'].float().mean().item():10.2f} {diff:16.1e}")


if __name__ == "__main__":
    main()
