"""Table II's statistics: success rates and misses per row, bootstrap intervals over goals,
paired per-seed differences, per-object tables and the context sweep, all read from a Table II
results dict (``table2.load_table2``); nothing here runs a trial or trains.

Intervals are ``scipy.stats.bootstrap``'s percentile intervals (95%) of the mean over goals
of each goal's mean over seeds; the goals of one object are correlated, so read them as a lower
bound on the uncertainty over objects.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats as scipy_stats

from iida_lite.experiments import paper
from iida_lite.experiments.table2 import REFERENCE_ROWS, block_name


def interval(values: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """The 95% percentile bootstrap interval (2,) of ``values``' mean (``scipy.stats.bootstrap``,
    ``n_boot`` resamples from ``rng``); ``[v, v]`` when every value is ``v`` (nothing to
    resample)."""
    values = np.asarray(values, dtype=np.float64)
    if np.all(values == values[0]):
        return np.array([values[0], values[0]])
    res = scipy_stats.bootstrap((values,), np.mean, n_resamples=n_boot, confidence_level=0.95,
                                method="percentile", rng=rng, vectorized=True)
    return np.array([res.confidence_interval.low, res.confidence_interval.high])


def _trial_matrix(res: dict[str, Any], row: str, n: int, seeds: list[int] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]], list[int]]:
    """``(success (S, T), miss (S, T), goals, seeds)`` of one row at context size ``n`` over
    the seeds present (of ``seeds``, default all), trials aligned by (object, goal index)."""
    seeds = [s for s in (res["config"]["seeds"] if seeds is None else seeds)
             if block_name(row, s, n) in res["blocks"]]
    if not seeds:
        return np.zeros((0, 0)), np.zeros((0, 0)), [], []
    goals = [(t["object"], t["goal_index"]) for t in
             res["blocks"][block_name(row, seeds[0], n)]["trials"]]
    succ, miss = [], []
    for s in seeds:
        by = {(t["object"], t["goal_index"]): t
              for t in res["blocks"][block_name(row, s, n)]["trials"]}
        succ.append([by[g]["success"] for g in goals])
        miss.append([by[g]["miss_m"] for g in goals])
    return np.asarray(succ, float), np.asarray(miss, float), goals, seeds


def summarize_table2(res: dict[str, Any], n: int | None = None, n_boot: int = 2000,
                     seed: int = 0) -> dict[str, dict[str, Any]]:
    """Per row at context size ``n`` (default: the table's): success rate (%) and mean miss
    (cm), the success judged on the true end (``success_true``, where the trials recorded it),
    the success of the seed with the best validation MSE (``best_val_success``, the
    paper's protocol; where the blocks recorded it), both as the mean over seeds with a 95%
    bootstrap interval over goals (each goal's
    mean over seeds, resampled; the goals of one object are correlated, so read it as a lower
    bound on the uncertainty over objects), the per-seed values, and per-seed paired
    differences against DR on the seeds both rows have (``vs_dr_seeds``), with the number of
    seeds whose difference has the sign of the mean."""
    n = res["config"]["n_context"] if n is None else n
    rows = [*res["config"]["methods"], *REFERENCE_ROWS]
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, Any]] = {}
    for row in rows:
        succ, miss, goals, seeds = _trial_matrix(res, row, n)
        if not goals:
            continue
        per_goal_s, per_goal_m = succ.mean(axis=0), miss.mean(axis=0)
        within_2cm = (miss <= 0.02) & (succ > 0)  # a finer radius from the same trials
        entry = {"success": 100 * float(succ.mean()),
                 "success_2cm": 100 * float(within_2cm.mean()),
                 "success_ci": (100 * interval(per_goal_s, n_boot, rng)).tolist(),
                 "success_per_seed": (100 * succ.mean(axis=1)).tolist(),
                 "miss_cm": 100 * float(miss.mean()),
                 "miss_ci": (100 * interval(per_goal_m, n_boot, rng)).tolist(),
                 "miss_per_seed": (100 * miss.mean(axis=1)).tolist(),
                 "n_seeds": int(succ.shape[0]), "n_goals": len(goals)}
        trials = [t for s in seeds for t in res["blocks"][block_name(row, s, n)]["trials"]]
        if all("success_true" in t for t in trials):  # judged on the camera, the truth beside
            entry["success_true"] = 100 * float(np.mean([t["success_true"] for t in trials]))
        vals = {s: res["blocks"][block_name(row, s, n)].get("val_mse") for s in seeds}
        if seeds and all(v is not None for v in vals.values()):  # the paper's pick
            best = min(seeds, key=lambda s: vals[s])
            entry["best_val_seed"] = best
            entry["best_val_success"] = entry["success_per_seed"][seeds.index(best)]
        for base in ("dr", "imaml"):  # paired: the same seeds, the same goals
            entry.update(_paired(res, row, base, n, goals, seeds))
        out[row] = entry
    return out


def _paired(res: dict[str, Any], row: str, base: str, n: int, goals: list, seeds: list[int]
            ) -> dict[str, Any]:
    """``row``'s success minus ``base``'s, seed by seed on the seeds both have and the same
    goals: ``{"vs_<base>_seeds", "vs_<base>_per_seed" (points), "vs_<base>_agree" (seeds whose
    difference has the sign of the mean)}``; empty when ``row`` is ``base`` or nothing pairs."""
    _, _, _, base_seeds = _trial_matrix(res, base, n)
    both = [s for s in seeds if s in base_seeds]
    if row == base or not both:
        return {}
    base_succ, _, base_goals, _ = _trial_matrix(res, base, n, both)
    if base_goals != goals:
        return {}
    mine, _, _, _ = _trial_matrix(res, row, n, both)
    diff = 100 * (mine.mean(axis=1) - base_succ.mean(axis=1))
    sign = np.sign(diff.mean())
    return {f"vs_{base}_seeds": both, f"vs_{base}_per_seed": diff.tolist(),
            f"vs_{base}_agree": int(np.sum(np.sign(diff) == sign)) if sign else 0}


def per_object_table(res: dict[str, Any], n: int | None = None) -> dict[str, dict[str, Any]]:
    """``{object: {row: {"success": %, "miss_cm": cm}}}`` over every seed of each row."""
    n = res["config"]["n_context"] if n is None else n
    table: dict[str, dict[str, Any]] = {}
    for row in (*res["config"]["methods"], *REFERENCE_ROWS):
        trials = [t for s in res["config"]["seeds"] if block_name(row, s, n) in res["blocks"]
                  for t in res["blocks"][block_name(row, s, n)]["trials"]]
        for obj in dict.fromkeys(t["object"] for t in trials):
            mine = [t for t in trials if t["object"] == obj]
            table.setdefault(obj, {})[row] = {
                "success": 100 * float(np.mean([t["success"] for t in mine])),
                "miss_cm": 100 * float(np.mean([t["miss_m"] for t in mine]))}
    return table


def context_sweep(res: dict[str, Any]) -> dict[str, dict[int, float]]:
    """``{method: {N: success %}}`` on the first seed, for the swept methods and DR."""
    seed = res["config"]["seeds"][0]
    sizes = sorted({res["config"]["n_context"], *res["config"]["sweep_sizes"]})
    out: dict[str, dict[int, float]] = {}
    for row in ("dr", *res["config"]["sweep_methods"]):
        for n in sizes:
            block = res["blocks"].get(block_name(row, seed, n))
            if block is None and row == "dr":
                block = res["blocks"].get(block_name(row, seed, res["config"]["n_context"]))
            if block is not None:
                out.setdefault(row, {})[n] = 100 * float(np.mean([t["success"]
                                                                  for t in block["trials"]]))
    return out


def best_iida(summary: dict[str, dict[str, Any]]) -> str | None:
    """The IIDA row of a ``summarize_table2`` with the highest success (None: no IIDA row)."""
    iida = [m for m in paper.IIDA if m in summary]
    return max(iida, key=lambda m: summary[m]["success"]) if iida else None


def best_val(entry: dict[str, Any]) -> str:
    """The best-validation seed's success (%) of a ``summarize_table2`` row, or a dash."""
    v = entry.get("best_val_success")
    return "—" if v is None else f"{v:.1f} (s{entry['best_val_seed']})"
