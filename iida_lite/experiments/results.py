"""The experiment runner behind Table I: datasets -> training -> test MSE -> results file.

``run_experiment(ExperimentConfig(...), path)`` builds (or loads) the datasets of every seed,
trains every method on every seed with model selection on validation, evaluates the kept
best-validation checkpoint on test, and appends each finished run to a JSON results file at once
(atomically). Interrupted runs resume: a (method, seed) already in the file is neither lost nor
redone; a run with the same settings and more seeds or methods extends the file.
``render_table`` prints mean ± std in the paper's scale beside the paper's numbers and the
reduction of the best IIDA model's error against the best context-free baseline.

As in the paper, the seed is also the data seed: seed ``k`` generates its own ribbon split,
environments and actions.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.experiments import paper
from iida_lite.io import read_json_file
from iida_lite.paths import DATA_DIR
from iida_lite.style import method_color, method_label

RESULTS_FORMAT = "iida-lite-results"
RESULTS_VERSION = 1


#: Config fields that may differ between a results file and a run that extends it.
EXTENSIBLE: tuple[str, ...] = ("methods", "seeds")


def load_results(path: str | Path) -> dict[str, Any]:
    """Read a results file; refuses files of another format or version."""
    return read_json_file(path, RESULTS_FORMAT, RESULTS_VERSION, "results")


def summarize(res: dict[str, Any]) -> dict[str, np.ndarray]:
    """``{method: array of test MSE over seeds}`` in the file's method order."""
    out: dict[str, list[float]] = {}
    for r in res["runs"]:
        out.setdefault(r["method"], []).append(r["test_mse"])
    return {m: np.asarray(v) for m, v in out.items()}


def best_reduction(mse: dict[str, np.ndarray]) -> tuple[str, str, float] | None:
    """(best IIDA method, best context-free baseline, 1 - IIDA/baseline) on mean test MSE."""
    iida = [m for m in paper.IIDA if m in mse]
    base = [m for m in paper.CONTEXT_FREE if m in mse]
    if not iida or not base:
        return None
    bi = min(iida, key=lambda m: mse[m].mean())
    bb = min(base, key=lambda m: mse[m].mean())
    return bi, bb, float(1.0 - mse[bi].mean() / mse[bb].mean())


def describe_change(reduction: float) -> str:
    """``0.81`` -> ``"81% less error"``, ``-0.03`` -> ``"3% more error"``."""
    word = "less" if reduction >= 0 else "more"
    return f"{100 * abs(reduction):.0f}% {word} error"


def render_table(results: dict[str, Any] | Sequence[dict[str, Any]]) -> str:
    """Ours beside the paper's Table I, one block per task, in the paper's scale."""
    if isinstance(results, dict):
        results = [results]
    lines = []
    for res in results:
        task = res["config"]["task"]
        scale = paper.TABLE_I_SCALE[task]
        mse = summarize(res)
        n_seeds = len({r["seed"] for r in res["runs"]})  # finished, not only configured
        edits = res["config"].get("edits", "mjspec")
        lines.append(f"{task} (test MSE x{scale:g}; ours: {res['config']['scale']} scale, "
                     f"{n_seeds} seed(s)"
                     f"{'' if edits == 'mjspec' else f', {edits} edits'})")
        lines.append(f"  {'method':<18}{'ours':>18}{'seeds':>7}{'paper':>18}")
        for m, v in mse.items():
            ref = paper.TABLE_I.get(task, {}).get(m)
            ref_s = f"{ref[0]:.2f} ± {ref[1]:.2f}" if ref else "n/a"
            lines.append(f"  {m:<18}{v.mean() / scale:>10.2f} ± {v.std() / scale:<6.2f}"
                         f"{len(v):>7}{ref_s:>18}")
        red = best_reduction(mse)
        if red:
            lines.append(f"  best IIDA ({red[0]}) vs best context-free ({red[1]}): "
                         f"{describe_change(red[2])} (paper: "
                         f"{100 * paper.REDUCTION.get(task, float('nan')):.0f}% less)")
    return "\n".join(lines)


def merge_results(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One results dict per (task, scale, edits): the runs of every file of that block joined,
    in order of first appearance.

    Files of one block may differ in other settings (the shipped iMAML rows were trained with
    fewer steps, say): the merged dict keeps the first file's ``config`` with the union of
    methods and seeds, lists every file's ``command`` and ``note`` under ``sources``, and sums
    the wall time. A (method, seed) present in two files of one block is an error; CPU-scale and
    paper-scale files of a body, or MjSpec and original-code environments, stay apart.
    """
    merged: dict[tuple[str, str, str], dict[str, Any]] = {}
    for res in results:
        task = res["config"]["task"]
        key = (task, res["config"]["scale"], res["config"].get("edits", "mjspec"))
        if key not in merged:
            merged[key] = {**res, "config": dict(res["config"]), "runs": [], "sources": [],
                           "wall_time_s": 0.0}
        out = merged[key]
        have = {(r["method"], r["seed"]) for r in out["runs"]}
        twice = [k for k in ((r["method"], r["seed"]) for r in res["runs"]) if k in have]
        if twice:
            raise ValueError(f"{task}: runs {twice} appear in more than one results file")
        out["runs"] += res["runs"]
        for key in EXTENSIBLE:
            out["config"][key] = list(out["config"][key]) + [
                v for v in res["config"][key] if v not in out["config"][key]]
        out["sources"].append({"command": res.get("command", ""), "note": res.get("note", ""),
                               "config": res["config"]})
        out["wall_time_s"] += float(res.get("wall_time_s", 0.0))
    return list(merged.values())


def shipped_files(pattern: str) -> list[Path]:
    """The files shipped in ``data/results/`` whose names match ``pattern`` (sorted)."""
    return sorted((DATA_DIR / "results").glob(pattern))


def shipped_results(pattern: str = "table1-*.json",
                    tasks: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The results files shipped in ``data/results/`` whose names match ``pattern``, merged into
    blocks (``merge_results``), keeping the blocks of ``tasks`` (None: all)."""
    files = shipped_files(pattern)
    blocks = merge_results([load_results(p) for p in files])
    return [b for b in blocks if tasks is None or b["config"]["task"] in tasks]


def plot_table(ax: Any, res: dict[str, Any], show_paper: bool = True) -> None:
    """Bar chart of one task's results: mean test MSE over seeds with std error bars (one fixed
    colour per method), in the paper's scale; the paper's means as black diamonds."""
    task = res["config"]["task"]
    scale = paper.TABLE_I_SCALE[task]
    mse = summarize(res)
    names = list(mse)
    x = np.arange(len(names))
    ax.bar(x, [mse[n].mean() / scale for n in names], yerr=[mse[n].std() / scale for n in names],
           capsize=4, color=[method_color(n) for n in names], label="ours (mean ± std)")
    ref = paper.TABLE_I.get(task, {})
    if show_paper and any(ref.get(n) for n in names):
        ax.scatter([i for i, n in enumerate(names) if ref.get(n)],
                   [ref[n][0] for n in names if ref.get(n)], marker="D", color="k", zorder=3,
                   label="paper")
    ax.set_xticks(x, [method_label(n) for n in names], rotation=30, ha="right")
    n_seeds = max(len(v) for v in mse.values())
    ax.set_ylabel(f"test MSE (×{scale:.0e})")
    # the legend in one row between the bars and the title, never on the bars (ours can fill
    # the whole height, as in smoke mode)
    ax.set_title(f"{task} ({res['config']['scale']} scale, {n_seeds} seed(s))", pad=20)
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=2)
