"""Where a paper-scale training step goes: sampling, copy, normalisation, forward, backward,
optimiser; and the full step against the model's own cost.

    python benchmarks/bench_step.py                        # both settings, every model
    python benchmarks/bench_step.py --settings humanoid --methods iida-mean --steps 50

Settings (synthetic data of the paper-scale shapes, batch 64):

* ``slide_puck``: 1 000 environments x 10 transitions, state 18, action 5, N = 8;
* ``humanoid``: 25 environments x 40 000 transitions, state 47, action 17, N = 128.

For each model it times, over ``--steps`` steps after a warm-up, each phase of the training
loop's step separately (``sample``: numpy query and context indices; ``gather``: index tensors
to the device and the gather of states, actions and context points; ``normalise``: the
normaliser on inputs, context and target; ``forward``: encoder, dynamics and the loss;
``backward``; ``adam``: zero_grad and the fused Adam step), then

* ``step``: the real step of ``train.loop`` (``sample_batch``, which gathers no context points
  for DR, ``model.loss``, backward, Adam), and
* ``model``: forward + backward + Adam on one pre-built batch (the model's own cost),

and prints ``step / model`` (the issue aims at <= 1.15). On CUDA every phase is synchronised.
Times are medians over the steps (ms); on a shared machine the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch

from iida_lite.data.context import ContextBatch, ContextDataset, gather_rows
from iida_lite.models.registry import make_model
from iida_lite.train.loop import _make_optimizer, resolve_device

SETTINGS = {"slide_puck": dict(n_envs=1000, per_env=10, ds=18, da=5, n=8),
            "humanoid": dict(n_envs=25, per_env=40000, ds=47, da=17, n=128)}
MODELS = {"dr": ("dr", {}), "iida-mean": ("iida-mean", {}), "iida-lstm": ("iida-lstm", {}),
          "iida-transformer": ("iida-transformer", {"block": "standard"})}


def dataset(n_envs: int, per_env: int, ds: int, da: int, seed: int = 0) -> ContextDataset:
    rng = np.random.default_rng(seed)
    env = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(env.size, ds)).astype(np.float32)
    a = rng.uniform(-1, 1, size=(env.size, da)).astype(np.float32)
    return ContextDataset.from_arrays(s, a, s + 0.1 * rng.normal(size=s.shape), env)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def profile(model, data: ContextDataset, n: int, steps: int, device: torch.device,
            batch_size: int = 64) -> dict[str, float]:
    """Median ms per phase, of the real step and of the model-only step."""
    model.to(device)
    model.fit_normalizer(data)
    model.train()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = _make_optimizer(params, 1e-3, device)
    rng = np.random.default_rng(0)
    t = data._tensors(str(device))
    times: dict[str, list[float]] = {k: [] for k in ("sample", "gather", "normalise", "forward",
                                                     "backward", "adam", "step", "model")}
    norm = model.normalizer

    def clock(key: str, t0: float) -> float:
        _sync(device)
        now = time.perf_counter()
        times[key].append(1e3 * (now - t0))
        return now

    for i in range(steps + 5):
        t0 = time.perf_counter()
        query = rng.integers(0, data.n_transitions, size=batch_size)
        ctx = data.context_indices(query, n, rng)
        t1 = clock("sample", t0)
        q, c = torch.as_tensor(query, device=device), torch.as_tensor(ctx, device=device)
        s, a, s2 = t["s"][q], t["a"][q], t["s_next"][q]
        pts = gather_rows(t["points"], c) if model.uses_context else None
        t2 = clock("gather", t1)
        ns, na, target = norm.states(s), norm.actions(a), norm.target(s, s2)
        nc = norm.context(pts) if model.uses_context else None
        t3 = clock("normalise", t2)
        if model.uses_context:
            y = model.dynamics(torch.cat([ns, na, model.encoder(nc)], dim=-1))
        else:
            y = model.dynamics(torch.cat([ns, na], dim=-1))
        loss = torch.mean((y - target) ** 2)
        t4 = clock("forward", t3)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        t5 = clock("backward", t4)
        opt.step()
        clock("adam", t5)
        if i < 5:
            for v in times.values():
                v.clear()
    batch = data.sample_batch(batch_size, n, rng, str(device))
    fixed = ContextBatch(batch.s, batch.a, batch.s_next, batch.context, batch.env_ids)
    running = torch.zeros((), device=device)
    for i in range(steps + 5):  # the loop's step, and the model alone, alternately
        t0 = time.perf_counter()
        b = data.sample_batch(batch_size, n, rng, str(device), gather_context=model.uses_context)
        loss = model.loss(b)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        running += loss.detach()
        t1 = clock("step", t0)
        loss = model.loss(fixed)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        clock("model", t1)
        if i < 5:
            times["step"].clear()
            times["model"].clear()
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    p.add_argument("--methods", nargs="+", default=list(MODELS), choices=list(MODELS))
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--device", default="auto")
    args = p.parse_args(argv)
    device = resolve_device(args.device)
    print(f"device {device}; torch {torch.__version__}, {torch.get_num_threads()} threads; "
          f"load average {os.getloadavg()[0]:.1f}; medians over {args.steps} steps (ms)")
    cols = ("sample", "gather", "normalise", "forward", "backward", "adam", "step", "model")
    print(f"{'setting':<12}{'model':<18}" + "".join(f"{c:>10}" for c in cols)
          + f"{'step/model':>12}")
    for name in args.settings:
        st = SETTINGS[name]
        data = dataset(st["n_envs"], st["per_env"], st["ds"], st["da"])
        for m in args.methods:
            method, overrides = MODELS[m]
            model = make_model(method, st["ds"], st["da"], seed=0, **overrides)
            r = profile(model, data, st["n"], args.steps, device)
            print(f"{name:<12}{m:<18}" + "".join(f"{r[c]:>10.2f}" for c in cols)
                  + f"{r['step'] / r['model']:>12.2f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
