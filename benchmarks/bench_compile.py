"""``torch.compile`` against eager mode on the training step of each model (issue 20).

    python benchmarks/bench_compile.py                       # both settings, every model
    python benchmarks/bench_compile.py --settings humanoid --methods iida-lstm --steps 20

For each model and setting (the synthetic paper-scale shapes of ``bench_step.py``: Slide Puck
N = 8 and Humanoid N = 128, batch 64) it builds two copies with the same weights and one
pre-built batch, and times forward + backward + Adam of ``model.loss``

* eagerly, and
* through ``torch.compile(model.loss)`` (inductor, this machine's C++ compiler),

alternating the two step by step so both see the same machine load. It prints the compile
time (the first compiled call, which traces and builds), the median step of each, their ratio
(eager / compiled: above 1 means compile is faster) and whether the two losses after the timed
steps agree to float tolerance. A compile that fails prints its error and the row goes on with
eager only: that is the fallback a training option would need.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from bench_step import MODELS, SETTINGS, dataset  # noqa: E402

from iida_lite.models.registry import make_model  # noqa: E402
from iida_lite.train.loop import _make_optimizer, resolve_device  # noqa: E402


def step(loss_fn, opt, batch) -> torch.Tensor:
    loss = loss_fn(batch)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return loss.detach()


def compare(method: str, overrides: dict, st: dict, steps: int, device: torch.device) -> str:
    data = dataset(st["n_envs"], st["per_env"], st["ds"], st["da"])
    models = []
    for _ in range(2):
        m = make_model(method, st["ds"], st["da"], seed=0, **overrides).to(device)
        m.fit_normalizer(data)
        m.train()
        models.append(m)
    eager, comp = models
    opts = [_make_optimizer([p for p in m.parameters() if p.requires_grad], 1e-3, device)
            for m in models]
    rng = __import__("numpy").random.default_rng(0)
    batch = data.sample_batch(64, st["n"], rng, str(device))
    t0 = time.perf_counter()
    try:
        compiled = torch.compile(comp.loss)
        step(compiled, opts[1], batch)
        compile_s = time.perf_counter() - t0
        error = None
    except Exception as err:  # noqa: BLE001 - the benchmark reports any failure and goes on
        compiled, compile_s, error = None, time.perf_counter() - t0, err
    step(eager.loss, opts[0], batch)  # eager's first step too, so both have taken one
    times: dict[str, list[float]] = {"eager": [], "compiled": []}
    last = {}
    for i in range(steps + 3):
        for name, fn, opt in (("eager", eager.loss, opts[0]), ("compiled", compiled, opts[1])):
            if fn is None:
                continue
            t = time.perf_counter()
            last[name] = step(fn, opt, batch)
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            if i >= 3:
                times[name].append(1e3 * (time.perf_counter() - t))
    e = statistics.median(times["eager"])
    if error is not None:
        return f"{e:>10.2f}{'—':>10}{'—':>9}   compile failed after {compile_s:.0f} s: " + (
            f"{type(error).__name__}: {str(error).splitlines()[0][:120]}")
    c = statistics.median(times["compiled"])
    agree = torch.allclose(last["eager"], last["compiled"], rtol=1e-3, atol=1e-6)
    return f"{e:>10.2f}{c:>10.2f}{e / c:>9.2f}   compile {compile_s:.0f} s; losses agree: {agree}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    p.add_argument("--methods", nargs="+", default=list(MODELS), choices=list(MODELS))
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--device", default="auto")
    args = p.parse_args(argv)
    device = resolve_device(args.device)
    print(f"device {device}; torch {torch.__version__}, {torch.get_num_threads()} threads; "
          f"load average {os.getloadavg()[0]:.1f}; medians over {args.steps} steps (ms)")
    print(f"{'setting':<12}{'model':<18}{'eager':>10}{'compiled':>10}{'ratio':>9}")
    for name in args.settings:
        for m in args.methods:
            method, overrides = MODELS[m]
            row = compare(method, overrides, SETTINGS[name], args.steps, device)
            print(f"{name:<12}{m:<18}{row}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
