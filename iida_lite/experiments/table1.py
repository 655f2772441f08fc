"""iida_lite.experiments.table1."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.data.multi_step import MultiStepConfig, build_multistep
from iida_lite.data.single_step import DatasetConfig, build_datasets
from iida_lite.envs.registry import BODIES
from iida_lite.experiments.results import EXTENSIBLE, RESULTS_FORMAT, RESULTS_VERSION, load_results
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.io import library_versions, write_json
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluate, evaluation_seed


def run_experiment(config: ExperimentConfig, path: str | Path, resume: bool = True,
                   progress: bool = True, command: str | None = None,
                   cache: bool = True) -> dict[str, Any]:
    """Run (or resume) every (method, seed) of ``config``, writing ``path`` after each run.

    Trained models go through ``experiment.train_method``: with ``cache=True`` a model already
    trained with the same method, overrides, configuration, seed and data (by a notebook, say)
    is loaded instead of retrained.

    Returns the results dict (also on disk): ``runs`` is a list of
    ``{method, seed, test_mse, best_val_mse, best_step, steps_done, wall_time_s}``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if resume and path.exists():
        res = load_results(path)
        if not _same_settings(res["config"], config.to_json()):
            raise ValueError(f"{path} holds results of another configuration "
                             f"({res['config']}); use another path or resume=False")
        # more seeds or methods with the same settings extend the file
        for key in ("methods", "seeds"):
            have = list(res["config"][key])
            res["config"][key] = have + [v for v in config.to_json()[key] if v not in have]
    else:
        res = {"format": RESULTS_FORMAT, "version": RESULTS_VERSION,
               "command": command or " ".join(sys.argv), "config": config.to_json(),
               "versions": library_versions(), "created": time.strftime("%Y-%m-%d %H:%M:%S"),
               "runs": []}
    done = {(r["method"], r["seed"]) for r in res["runs"]}
    start = time.perf_counter()
    for seed in config.seeds:
        todo = [m for m in config.methods if (m, seed) not in done]
        if not todo:
            continue
        data = task_datasets(config.task, config.scale, seed, progress, config.edits)
        for method in todo:
            train_cfg = config.train_config(method, seed).replace(progress=progress)
            out = train_method(method, data["train"], data["val"], train_cfg, seed,
                               config.method_overrides(method), cache=cache)
            test_mse = evaluate(out.model, data["test"], config.context_size,
                                seed=evaluation_seed(seed))
            best_step = out.history["step"][int(np.argmin(out.history["val_mse"]))]
            res["runs"].append({"method": method, "seed": seed, "test_mse": test_mse,
                                "best_val_mse": out.best_val_mse, "best_step": best_step,
                                "steps_done": out.history["step"][-1],
                                "wall_time_s": round(out.wall_time_s, 2)})
            res["updated"] = time.strftime("%Y-%m-%d %H:%M:%S")
            res["wall_time_s"] = round(res.get("wall_time_s", 0.0) + out.wall_time_s, 2)
            write_json(path, res)
            if progress:
                print(f"{config.task} {method} seed {seed}: test MSE {test_mse:.3e} "
                      f"(best val {out.best_val_mse:.3e} at step {best_step}, "
                      f"{out.wall_time_s:.0f} s)")
    res.setdefault("session_seconds", round(time.perf_counter() - start, 1))
    return res


def _same_settings(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """True when two experiment configs differ at most in their methods and seeds."""
    def strip(c: dict[str, Any]) -> dict[str, Any]:
        c = {"edits": "mjspec", **c}  # files written before the field existed
        if c.get("n_context") is None:  # the default, as the file or the command spells it
            c["n_context"] = ExperimentConfig(task=c["task"], scale=c["scale"]).context_size
        return {k: v for k, v in c.items() if k not in EXTENSIBLE}
    return strip(old) == strip(new)


def task_datasets(task: str, scale: str, seed: int, progress: bool,
                  edits: str = "mjspec") -> dict[str, Any]:
    """``{split: ContextDataset}`` of a single-step task or a relabelled multi-step body at
    ``scale`` (single-step tasks use the paper's data at the CPU scale); ``edits`` as in
    ``ExperimentConfig``."""
    if task in BODIES:
        cfg = MultiStepConfig.for_scale(task, scale, seed).with_edits(edits)
        return build_multistep(cfg, progress=progress)

    return build_datasets(DatasetConfig.for_mode(task, scale == "smoke", seed),
                          progress=progress)
