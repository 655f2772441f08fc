"""The identification ceiling of every Table I task as a results file.

For every shipped Table I file with DR runs (the course's environments, no variant), every seed:
rebuild the seed's datasets, get its DR model through the same ``train_method`` call as the
table (a cached or shipped checkpoint is loaded, otherwise DR is retrained), re-measure its test
MSE (recorded beside the table's, so that a reader sees the oracle sits on the table's model)
and measure the oracle (``analysis.ceiling``). The train-mean shift of a seed is computed once
and shared by the CPU and paper scales of single-step tasks (they use the same data).

``python -m iida_lite ceiling`` writes ``data/results/ceiling.json``; the results page, the
README's generated block, the claims ledger and chapters 06, 08 and 10 read it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.analysis.ceiling import MAX_TRAIN_ENVS, environment_shift, gain_share, oracle_mse
from iida_lite.experiments.results import block_key, load_results, merge_results, shipped_files
from iida_lite.experiments.table1 import _experiment_of, task_datasets
from iida_lite.io import check_writable, file_header, read_json_file, write_json
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluate_subsets, evaluation_seed

CEILING_FORMAT = "iida-lite-ceiling"
CEILING_VERSION = 1


def ceiling_sources(pattern: str = "table1-*.json") -> list[Path]:
    """The shipped Table I files the ceiling is measured on: those with DR runs, the course's
    (MjSpec) environments and no variant, not superseded."""
    out = []
    for path in shipped_files(pattern):
        res = load_results(path)
        _, _, edits, _, variant = block_key(res)
        if (edits == "mjspec" and not variant and not res.get("superseded_by")
                and any(r["method"] == "dr" for r in res["runs"])):
            out.append(path)
    return out


def entry_key(task: str, scale: str) -> str:
    """Key of a (task, scale) entry in the file: ``"<task>/<scale>"``."""
    return f"{task}/{scale}"


def run_ceiling_study(sources: list[Path] | None = None, command: str = "",
                      path: str | Path | None = None, max_train_envs: int = MAX_TRAIN_ENVS,
                      progress: bool = True) -> dict[str, Any]:
    """Measure the ceiling of every (task, scale, seed) of ``sources`` (default
    ``ceiling_sources()``), writing ``path`` after each seed and resuming from it.

    Returns ``{"format", "version", "command", "config", "versions", "created", "entries":
    {"<task>/<scale>": {"source", "seeds": {seed: {"dr_mse", "dr_mse_table", "oracle_mse",
    "ceiling", "sim_residual_ms", "mean_bias", "n_train_envs", "methods": {method:
    {"test_mse", "gain_share"}}}}}}, "wall_time_s"}`` (squared original units).
    """
    sources = list(sources) if sources is not None else ceiling_sources()
    if not sources:
        raise ValueError("no Table I files with DR runs to measure the ceiling on")
    config = {"sources": [p.name for p in sources], "max_train_envs": int(max_train_envs),
              "split": "test"}
    out: dict[str, Any] | None = None
    if path is not None:
        path = Path(path)
        check_writable(path.parent, "results")
        if path.exists():
            out = load_ceiling(path)
            if out["config"]["max_train_envs"] != max_train_envs:
                raise ValueError(f"{path} was measured with max_train_envs "
                                 f"{out['config']['max_train_envs']}; use another path")
            out["config"]["sources"] = sorted(set(out["config"]["sources"])
                                              | set(config["sources"]))
    if out is None:
        out = {**file_header(CEILING_FORMAT, CEILING_VERSION, command, config), "entries": {}}
    start = time.perf_counter()
    shifts: dict[tuple[str, str], dict[str, Any]] = {}
    for src in sources:
        res = load_results(src)
        block = merge_results([load_results(p) for p in shipped_files(
            f"table1-{res['config']['task']}-*.json") if block_key(load_results(p))
            == block_key(res)])[0]
        exp = _experiment_of(res["config"])
        entry = out["entries"].setdefault(entry_key(exp.task, exp.scale),
                                          {"source": src.name, "command": command,
                                           "seeds": {}})
        table = {(r["method"], r["seed"]): r["test_mse"] for r in block["runs"]}
        for seed in exp.seeds:
            if str(seed) in entry["seeds"] or ("dr", seed) not in table:
                continue
            t0 = time.perf_counter()
            data = task_datasets(exp.task, exp.scale, seed, progress, exp.edits)
            cfg = exp.train_config("dr", seed, data["val"]).replace(progress=progress)
            trained = train_method("dr", data["train"], data["val"], cfg, seed,
                                   exp.method_overrides("dr"), cache=True)
            ev_seed = evaluation_seed(seed)
            dr = evaluate_subsets(trained.model, data["test"], exp.context_size,
                                  seed=ev_seed)["mse"]
            key = (data["train"].content_hash(), data["test"].content_hash())
            if key not in shifts:
                shifts[key] = environment_shift(exp.task, data["train"], data["test"],
                                                max_train_envs, seed)
            sh = shifts[key]
            oracle = oracle_mse(trained.model, data["test"], sh["shift"], exp.context_size,
                                ev_seed)
            dr_table = table[("dr", seed)]
            methods = {m: {"test_mse": v, "gain_share": gain_share(dr_table, oracle, v)}
                       for (m, s), v in sorted(table.items()) if s == seed}
            entry["seeds"][str(seed)] = {
                "dr_mse": dr, "dr_mse_table": dr_table, "oracle_mse": oracle,
                "ceiling": oracle / dr, "sim_residual_ms": sh["sim_residual_ms"],
                "mean_bias": sh["mean_bias"], "n_train_envs": sh["n_train_envs"],
                "methods": methods, "seconds": round(time.perf_counter() - t0, 1)}
            out["wall_time_s"] = round(out.get("wall_time_s", 0.0) + time.perf_counter() - t0, 1)
            if progress:
                print(f"ceiling {exp.task} {exp.scale} seed {seed}: DR {dr:.3e} (table "
                      f"{dr_table:.3e}), oracle {oracle:.3e}, ceiling {oracle / dr:.3f}",
                      flush=True)
            if path is not None:
                write_json(path, out)
    out.setdefault("wall_time_s", round(time.perf_counter() - start, 1))
    return out


def load_ceiling(path: str | Path) -> dict[str, Any]:
    """Read a ceiling file; refuses other formats and versions."""
    return read_json_file(path, CEILING_FORMAT, CEILING_VERSION, "ceiling")


def ceiling_summary(res: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per ``"<task>/<scale>"``: ``{"ceiling": (n,), "oracle": (n,), "dr": (n,), "seeds",
    "gain_share": {method: (n,)}}`` over the entry's seeds (arrays in seed order)."""
    out = {}
    for key, entry in res["entries"].items():
        seeds = sorted(entry["seeds"], key=int)
        rows = [entry["seeds"][s] for s in seeds]
        methods = sorted({m for r in rows for m in r["methods"]})
        out[key] = {"seeds": [int(s) for s in seeds],
                    "ceiling": np.array([r["ceiling"] for r in rows]),
                    "oracle": np.array([r["oracle_mse"] for r in rows]),
                    "dr": np.array([r["dr_mse_table"] for r in rows]),
                    "gain_share": {m: np.array([r["methods"][m]["gain_share"] for r in rows
                                                if m in r["methods"]]) for m in methods}}
    return out
