"""How many training environments? DR, explicit ID and IIDA average against the number ``K`` of
training environments, with the same paths, validation and test splits.

The paper trains the bodies on 10 environments (the Humanoid on 25) and reports that IIDA beats
explicit identification. With few training environments, explicit ID must learn to map
parameters to dynamics from 10 points of parameter space; a method that reads behaviour may
cope better there and lose the edge with more. This study varies only the training split's
environment count (``MultiStepConfig.train_envs``) at the CPU scale and trains every method with
the Table I settings of that scale (``ExperimentConfig.train_config``), so a row differs from
Table I's CPU row only in ``K``.

``python -m iida_lite ksweep --bodies swimmer humanoid --ks 10 30 100 --seeds 0 1 2`` writes
``data/results/ksweep-cpu.json`` (one record per run, resumable); chapter 08 and the results
page read it.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import count, names
from iida_lite.checks import seeds as check_seeds
from iida_lite.data.multi_step import MultiStepConfig, build_multistep
from iida_lite.envs.registry import BODIES
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import selected_step
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.paths import DATA_DIR
from iida_lite.style import METHOD_LABELS, TASK_LABELS, method_color, readable_log_axis
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluate_subsets, evaluation_seed

KSWEEP_FORMAT = "iida-lite-ksweep"
KSWEEP_VERSION = 1
KSWEEP_FILE = ResultsKind(KSWEEP_FORMAT, KSWEEP_VERSION, "ksweep")
"""The ksweep file kind (``results_file``): header, blocks, locked writes."""
load_k_sweep = KSWEEP_FILE.load
KSWEEP_METHODS = ("dr", "explicit", "iida-mean")


def k_datasets(body: str, k: int, seed: int, progress: bool = False) -> dict[str, Any]:
    """The CPU-scale splits of ``body`` and ``seed`` with ``k`` training environments."""
    cfg = dataclasses.replace(MultiStepConfig.cpu(body, seed), train_envs=int(k))
    return build_multistep(cfg, progress=progress)


def run_k_sweep(bodies: tuple[str, ...] = ("swimmer", "humanoid"),
                ks: tuple[int, ...] = (10, 30, 100), seeds: tuple[int, ...] = (0, 1, 2),
                methods: tuple[str, ...] = KSWEEP_METHODS, command: str = "",
                path: str | Path | None = None, progress: bool = True,
                run: RunSettings | None = None) -> dict[str, Any]:
    """Train and test every (body, K, seed, method), writing ``path`` after each run and
    resuming from it (``run``: the run settings of its models, ``train_method``). Returns
    ``{"format", "version", "command", "config", "versions", "created", "runs": [{"body", "k",
    "seed", "method", "test_mse", "best_val_mse", "best_step", "wall_time_s"}]}`` (test MSE in
    squared original units, Table I's average)."""
    bodies = names("bodies", bodies, BODIES)
    methods = names("methods", methods, KSWEEP_METHODS)
    seeds = check_seeds("seeds", seeds)
    ks = tuple(count("k", k) for k in ks)
    config = {"bodies": list(bodies), "ks": list(ks), "seeds": list(seeds),
              "methods": list(methods), "scale": "cpu"}
    out: dict[str, Any] | None = None
    if path is not None:
        path = Path(path)
        check_writable(path.parent, "results")
        if path.exists():
            out = load_k_sweep(path)
            for key in ("bodies", "ks", "seeds", "methods"):
                out["config"][key] = list(dict.fromkeys(out["config"][key] + config[key]))
    if out is None:
        out = {**KSWEEP_FILE.new(command, config), "runs": []}
    done = {(r["body"], r["k"], r["seed"], r["method"]) for r in out["runs"]}
    for body in bodies:
        exp = ExperimentConfig(task=body, methods=methods, seeds=seeds, scale="cpu")
        for k in ks:
            for seed in seeds:
                if all((body, k, seed, m) in done for m in methods):
                    continue
                data = k_datasets(body, k, seed, progress)
                for method in methods:
                    if (body, k, seed, method) in done:
                        continue
                    t0 = time.perf_counter()
                    cfg = exp.train_config(method, seed, data["val"]).replace(progress=progress)
                    trained = train_method(method, data["train"], data["val"], cfg, seed,
                                           exp.method_overrides(method), cache=True,
                                           run=run)
                    test = evaluate_subsets(trained.model, data["test"], exp.context_size,
                                            seed=evaluation_seed(seed))
                    out["runs"].append({"body": body, "k": k, "seed": seed, "method": method,
                                        "test_mse": test["mse"],
                                        "best_val_mse": trained.best_val_mse,
                                        "best_step": selected_step(trained.history,
                                                                   cfg.select_on),
                                        "wall_time_s": round(time.perf_counter() - t0, 1)})
                    done.add((body, k, seed, method))
                    if progress:
                        print(f"ksweep {body} K={k} seed {seed} {method}: test MSE "
                              f"{test['mse']:.3e}", flush=True)
                    if path is not None:
                        KSWEEP_FILE.save(path, out)
    return out


SHIPPED_KSWEEP = DATA_DIR / "results" / "ksweep-cpu.json"


def shipped_k_sweep() -> dict[str, Any] | None:
    """The shipped K-sweep file's contents, or None when it is not shipped."""
    return load_k_sweep(SHIPPED_KSWEEP) if SHIPPED_KSWEEP.exists() else None


def k_table(res: dict[str, Any]) -> dict[str, dict[str, dict[int, dict[int, float]]]]:
    """``{body: {method: {k: {seed: test_mse}}}}`` of a K-sweep file."""
    out: dict[str, dict[str, dict[int, dict[int, float]]]] = {}
    for r in res["runs"]:
        out.setdefault(r["body"], {}).setdefault(r["method"], {}).setdefault(
            r["k"], {})[r["seed"]] = r["test_mse"]
    return out


def k_lines(res: dict[str, Any]) -> list[str]:
    """Per body and K: mean test MSE of each method and on how many seeds IIDA average is
    below explicit ID (paired by seed), the sentence that says whether "IIDA beats explicit
    ID" survives more training environments."""
    lines = []
    for body, per in k_table(res).items():
        for k in sorted({k for m in per.values() for k in m}):
            cells = ", ".join(f"{METHOD_LABELS.get(m, m)} {np.mean(list(per[m][k].values())):.2e}"
                              for m in KSWEEP_METHODS if k in per.get(m, {}))
            text = f"{TASK_LABELS.get(body, body)}, K = {k}: {cells}"
            iida, expl = per.get("iida-mean", {}).get(k, {}), per.get("explicit", {}).get(k, {})
            shared = sorted(set(iida) & set(expl))
            if shared:
                lower = sum(iida[s] < expl[s] for s in shared)
                text += (f"; IIDA average below explicit ID on {lower} of {len(shared)} seeds")
            lines.append(text + ".")
    return lines


def plot_k_sweep(axes: Any, res: dict[str, Any]) -> None:
    """One panel per body (``axes``: a sequence): test MSE against K on log-log axes, a dot per
    seed (each method's dots nudged sideways so that they do not hide each other) and a line
    through the means, one colour per method; ticks at the swept K; the legend under the
    panels, off the data."""
    from matplotlib import ticker

    table = k_table(res)
    present = [m for m in KSWEEP_METHODS if any(m in per for per in table.values())]
    nudge = {m: 1.06 ** (i - (len(present) - 1) / 2) for i, m in enumerate(present)}
    for ax, (body, per) in zip(np.ravel(axes), table.items(), strict=False):
        for m in KSWEEP_METHODS:
            if m not in per:
                continue
            ks = sorted(per[m])
            means = [np.mean(list(per[m][k].values())) for k in ks]
            ax.plot(ks, means, "-", color=method_color(m), label=METHOD_LABELS.get(m, m))
            for k in ks:
                v = list(per[m][k].values())
                ax.plot([k * nudge[m]] * len(v), v, "o", color=method_color(m), ms=3.5,
                        alpha=0.6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        all_ks = sorted({k for m in per for k in per[m]})
        ax.set_xticks(all_ks, [str(k) for k in all_ks])
        ax.xaxis.set_minor_locator(ticker.NullLocator())  # only the swept K, written plainly
        readable_log_axis(ax, "y")
        ax.set_xlabel("training environments K")
        ax.set_ylabel("test MSE (squared state units)")
        ax.set_title(TASK_LABELS.get(body, body))
    first = np.ravel(axes)[0]
    first.figure.legend(*first.get_legend_handles_labels(), loc="outside lower center",
                        ncols=len(present), frameon=False)
