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
from iida_lite.data.policies import POLICY_VARIANTS, policy_data_label, policy_variant
from iida_lite.experiments import paper
from iida_lite.experiments.results import block_key, load_results, shipped_files, shipped_results
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.table1 import _experiment_of
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.paths import DATA_DIR
from iida_lite.robot.dataset import task_datasets
from iida_lite.style import METHOD_LABELS, TASK_LABELS, count, method_color
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluate_subsets, evaluation_seed

CEILING_FORMAT = "iida-lite-ceiling"
CEILING_VERSION = 1
CEILING_FILE = ResultsKind(CEILING_FORMAT, CEILING_VERSION, "ceiling")
"""The ceiling file kind (``results_file``): header, blocks, locked writes."""
load_ceiling = CEILING_FILE.load
SHIPPED_CEILING = DATA_DIR / "results" / "ceiling.json"
"""The shipped ceiling file (``python -m iida_lite ceiling --out data/results/ceiling.json``)."""
MIN_ROOM = 0.05
"""Smallest possible gain (1 - ceiling, as a share of DR's error) for which the ledger and the
pages show shares of it: below it a share divides by almost nothing."""
METHOD_ORDER = tuple(m for m in paper.METHODS if m != "dr")  # the paper's order, DR the 0


def ceiling_sources(pattern: str = "table1-*.json") -> list[Path]:
    """The shipped Table I files the ceiling is measured on: those with DR runs, the course's
    (MjSpec) environments and no control variant (``config["variant"]``), not superseded. The
    data of another behaviour policy (``table1 --policy sac``, block variant ``sac-policy``)
    is measured too: other paths, so another ceiling."""
    out = []
    for path in shipped_files(pattern):
        res = load_results(path)
        if (res["config"].get("edits", "mjspec") == "mjspec" and not res["config"].get("variant")
                and not res.get("superseded_by")
                and any(r["method"] == "dr" for r in res["runs"])):
            out.append(path)
    return out


def entry_key(task: str, scale: str, variant: str = "") -> str:
    """Key of a (task, scale, block variant) entry in the file: ``"<task>/<scale>"``, or
    ``"<task>/<scale>/<variant>"`` for the data of another behaviour policy
    (``"humanoid/cpu/sac-policy"``)."""
    return "/".join([task, scale] + ([variant] if variant else []))


def entry_parts(key: str) -> tuple[str, str, str]:
    """``(task, scale, variant)`` of an ``entry_key`` (variant "" for the standing data)."""
    task, scale, *variant = key.split("/")
    return task, scale, (variant or [""])[0]


def entry_label(key: str, labels: dict[str, str] | None = None, sep: str = ", ") -> str:
    """A reader's name of an entry: ``"Slide Puck, cpu scale"``, and whose data it rests on
    where that needs saying (``"Humanoid, cpu scale, SAC-policy data"``;
    ``data.policies.policy_data_label``), ``sep`` between the parts."""
    task, scale, variant = entry_parts(key)
    policy = next((p for p in POLICY_VARIANTS if variant == policy_variant(p)), "linear")
    parts = [{**TASK_LABELS, **(labels or {})}.get(task, task), f"{scale} scale",
             policy_data_label(task, policy)]
    return sep.join(p for p in parts if p)


def run_ceiling_study(sources: list[Path] | None = None, command: str = "",
                      path: str | Path | None = None, max_train_envs: int = MAX_TRAIN_ENVS,
                      progress: bool = True, run: RunSettings | None = None) -> dict[str, Any]:
    """Measure the ceiling of every (task, scale, seed) of ``sources`` (default
    ``ceiling_sources()``), writing ``path`` after each seed and resuming from it (``run``: the
    run settings of DR's models, ``train_method``).

    Every entry records the command that measured it; the file's ``reproduce`` names the one
    command that remakes the whole file.

    Returns ``{"format", "version", "command", "config", "versions", "created", "entries":
    {"<task>/<scale>": {"source", "seeds": {seed: {"dr_mse", "dr_mse_table", "oracle_mse",
    "ceiling", "sim_residual_ms", "mean_bias", "n_train_envs", "methods": {method:
    {"test_mse"}}}}}}, "wall_time_s"}`` (squared original units; the shares of the possible gain
    are derived from these by ``ceiling_summary``).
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
        out = {**CEILING_FILE.new(command, config), "entries": {}}
    start = time.perf_counter()
    shifts: dict[tuple[str, str], dict[str, Any]] = {}
    for src in sources:
        res = load_results(src)
        block = next(b for b in shipped_results(f"table1-{res['config']['task']}-*.json")
                     if block_key(b) == block_key(res))  # the file with its companions
        exp = _experiment_of(res["config"])
        # keyed as the tables name the block: the scale a reader sees (a single-step --scale
        # paper --steps 10000 file is "cpu") and the variant of another behaviour policy
        task, scale_name, _, _, variant = block_key(res)
        entry = out["entries"].setdefault(entry_key(task, scale_name, variant),
                                          {"source": src.name, "command": command,
                                           "seeds": {}})
        table = {(r["method"], r["seed"]): r["test_mse"] for r in block["runs"]}
        for seed in exp.seeds:
            if str(seed) in entry["seeds"] or ("dr", seed) not in table:
                continue
            t0 = time.perf_counter()
            data = task_datasets(exp.task, exp.scale, seed, progress, exp.edits,
                                 policy=exp.policy)
            cfg = exp.train_config("dr", seed, data["val"]).replace(progress=progress)
            trained = train_method("dr", data["train"], data["val"], cfg, seed,
                                   exp.method_overrides("dr"), cache=True, run=run)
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
            methods = {m: {"test_mse": v} for (m, s), v in sorted(table.items()) if s == seed}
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
                CEILING_FILE.save(path, out)
    out.setdefault("wall_time_s", round(time.perf_counter() - start, 1))
    if path is not None:
        # the file grows task by task; this one command remakes all of it (resumable)
        out["reproduce"] = f"python -m iida_lite ceiling --out {path}"
        CEILING_FILE.save(path, out)
    return out


def ceiling_summary(res: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per ``"<task>/<scale>"``: ``{"ceiling": (n,), "oracle": (n,), "dr": (n,), "seeds",
    "dr_mismatch": (n,), "gain_share": {method: (n,)}}`` over the entry's seeds (arrays in seed
    order).

    DR is retrained for the oracle (the table keeps no models); a retrained DR can differ from
    the table's run in the last digits of its training (another thread count), which
    ``dr_mismatch`` (retrained / table - 1) records. The ceiling is a ratio of the retrained
    model's own errors, so the gain shares apply it to the table's DR: the oracle of a seed is
    ``ceiling * DR_table`` and a method's share ``gain_share(DR_table, that, method)``."""
    out = {}
    order = list(TASK_LABELS)  # the tables' order of tasks, then scale, then variant

    def rank(key: str) -> tuple:
        task, scale, variant = entry_parts(key)
        return (order.index(task) if task in order else len(order), scale, variant)

    for key in sorted(res["entries"], key=rank):
        entry = res["entries"][key]
        seeds = sorted(entry["seeds"], key=int)
        rows = [entry["seeds"][s] for s in seeds]
        methods = sorted({m for r in rows for m in r["methods"]})
        shares = {m: np.array([gain_share(r["dr_mse_table"], r["ceiling"] * r["dr_mse_table"],
                                          r["methods"][m]["test_mse"])
                               for r in rows if m in r["methods"]]) for m in methods}
        out[key] = {"seeds": [int(s) for s in seeds],
                    "ceiling": np.array([r["ceiling"] for r in rows]),
                    "oracle": np.array([r["ceiling"] * r["dr_mse_table"] for r in rows]),
                    "dr": np.array([r["dr_mse_table"] for r in rows]),
                    "dr_mismatch": np.array([r["dr_mse"] / r["dr_mse_table"] - 1 for r in rows]),
                    "gain_share": shares}
    return out


def shipped_ceiling(tasks: tuple[str, ...] | None = None,
                    variant: str | None = None) -> dict[str, dict[str, Any]]:
    """``ceiling_summary`` of the shipped file, keeping the entries of ``tasks`` (None: all)
    and of block ``variant`` (None: all; "" : the standing data only; ``"sac-policy"``); {}
    when the file is not shipped."""
    if not SHIPPED_CEILING.exists():
        return {}
    out = ceiling_summary(load_ceiling(SHIPPED_CEILING))
    return {k: v for k, v in out.items()
            if (tasks is None or entry_parts(k)[0] in tasks)
            and (variant is None or entry_parts(k)[2] == variant)}


def ceiling_lines(summary: dict[str, dict[str, Any]],
                  labels: dict[str, str] | None = None) -> list[str]:
    """One sentence per (task, scale) of a ``ceiling_summary``: the ceiling per seed, what
    identification can remove at most, and per method the share of that possible gain reached
    per seed (``analysis.ceiling.gain_share``)."""
    out = []
    for key, entry in summary.items():
        per = ", ".join(f"{c:.2f}" for c in entry["ceiling"])
        n = len(entry["seeds"])
        line = (f"{entry_label(key, labels)} ({count(n, 'seed')}): the "
                f"identification oracle leaves {per} of DR's test MSE (per seed), so "
                f"identification can remove at most {100 * (1 - entry['ceiling'].mean()):.0f}% "
                "of it")
        worst = float(np.max(np.abs(entry["dr_mismatch"]))) if "dr_mismatch" in entry else 0.0
        if worst > 0:
            line += (f" (DR retrained for the oracle within {100 * worst:.1f}% of the table's "
                     "test MSE)")
        shares = [f"{METHOD_LABELS.get(m, m)} " + "/".join(f"{100 * x:.0f}%" for x in v)
                  for m in METHOD_ORDER if (v := entry["gain_share"].get(m)) is not None
                  and v.size]
        if 1 - entry["ceiling"].mean() < MIN_ROOM:
            line += (f"; under {100 * MIN_ROOM:.0f}% to gain, so shares of it are not shown: "
                     "any difference from DR here is fitting, not identification")
        elif shares:
            line += "; share of that possible gain reached per seed: " + ", ".join(shares)
            if any((v > 1).any() for v in entry["gain_share"].values()):
                line += (" (above 100%: the method also fits the dynamics better than DR, "
                         "whose fit the oracle keeps)")
        out.append(line + ".")
    return out


def plot_ceiling(ax: Any, summary: dict[str, dict[str, Any]],
                 labels: dict[str, str] | None = None, floor_pct: float = -100.0) -> None:
    """Share of the possible gain, ``(DR - method) / (DR - oracle)`` in %, per (task, scale)
    and method: one dot per seed, a bar at the mean; 0% is DR, 100% the oracle (dashed).
    Entries with under ``MIN_ROOM`` to gain are left out (named in the legend). The axis
    stops at ``floor_pct``: a bar or seed below it (a method far worse than DR, which would
    squash every other bar) is cut there, hatched, with its mean written beside the cut, and
    its seeds drawn as down-pointing triangles on the floor."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    keys = [k for k in summary if 1 - summary[k]["ceiling"].mean() >= MIN_ROOM]
    skipped = [k for k in summary if k not in keys]
    width = 0.8 / len(METHOD_ORDER)
    shown, any_cut = [], False
    for j, m in enumerate(METHOD_ORDER):
        for i, key in enumerate(keys):
            v = summary[key]["gain_share"].get(m)
            if v is None or not v.size:
                continue
            shown += [m] * (m not in shown)
            x, pct = i - 0.4 + (j + 0.5) * width, 100 * v
            low = pct < floor_pct
            mean = pct.mean()
            ax.bar(x, max(mean, floor_pct), width * 0.9, color=method_color(m), alpha=0.55,
                   hatch="//" if mean < floor_pct else None)
            ax.plot(np.full((~low).sum(), x), pct[~low], "o", ms=3.5, color=method_color(m))
            ax.plot(np.full(low.sum(), x), np.full(low.sum(), floor_pct), "v", ms=5,
                    color=method_color(m))
            if mean < floor_pct:
                ax.annotate(f"mean {mean:.0f}%\n(off the axis)", (x, floor_pct),
                            xytext=(0, 8), textcoords="offset points", ha="center",
                            va="bottom", fontsize=8,
                            bbox={"facecolor": "white", "edgecolor": "none", "pad": 1})
            any_cut |= bool(low.any())
    if any_cut:
        ax.set_ylim(bottom=floor_pct - 8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axhline(100.0, color="k", lw=0.8, ls="--")
    ax.set_xticks(range(len(keys)))
    ax.set_xticklabels([entry_label(k, labels, sep="\n") for k in keys])
    ax.set_ylabel("share of the possible gain (%)\n0 = DR, 100 = oracle")
    # legend patches drawn here: a hatched (cut) bar must not stand for its method
    handles = [Patch(color=method_color(m), alpha=0.55, label=METHOD_LABELS.get(m, m))
               for m in shown]
    if skipped:  # a legend line: a corner title would collide with the figure's own title
        handles.append(Line2D([], [], ls="none", label=f"not shown (under "
                              f"{100 * MIN_ROOM:.0f}% to gain):\n" + ", ".join(skipped)))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
