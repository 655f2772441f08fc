"""Results files of Table I: their format, reading (with migration), merging, tables, plots.

A results file (format ``iida-lite-results``, version 2) is one JSON object:

* ``config`` -- the ``ExperimentConfig`` (``to_json``); ``command``, ``versions``, ``created``,
  ``updated``, ``wall_time_s`` and an optional ``note``;
* ``runs`` -- one entry per finished (method, seed): ``method``, ``seed``, ``test_mse``,
  ``best_val_mse``, ``best_step``, ``steps_done``, ``wall_time_s``, ``torch_threads`` (the
  training process's torch threads, when known: on a CPU they can change a large model's
  last bits, so a rerun matches a run bit for bit only at the same count, on the same CPU
  and library versions), and ``metrics``, a dict
  for further measures of the run (MSE at rest, per-split status counts, success rates...);
* ``data`` -- ``{seed: {...}}`` facts about each seed's datasets (status counts per split).

Version 1 files (no ``metrics``, no ``data``) load through ``migrate``; a file with two runs of
one (method, seed), or without ``config`` or ``runs``, is refused with the reason, and so is
one whose fields have the wrong types (``check_config``, ``check_run``: a string seed, a NaN,
negative or null test MSE, ``metrics`` that is not an object), naming the file, the run and the
field. Paired
per-seed comparisons are computed when a table is rendered, never stored.
"""

from __future__ import annotations

import textwrap
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import is_int, is_num
from iida_lite.data.policies import policy_data_label, policy_variant
from iida_lite.experiments import paper
from iida_lite.experiments.results_file import ResultsFileError, ResultsKind
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.paths import DATA_DIR
from iida_lite.style import count, method_color, method_label, readable_log_axis

RESULTS_FORMAT = "iida-lite-results"
RESULTS_VERSION = 2


#: Config fields that may differ between a results file and a run that extends it.
EXTENSIBLE: tuple[str, ...] = ("methods", "seeds")




#: ``config`` fields every results file has: ``{field: (check, what is allowed)}``.
_CONFIG_REQUIRED: dict[str, tuple[Any, str]] = {
    "task": (lambda v: isinstance(v, str) and bool(v), "a task name (str)"),
    "scale": (lambda v: isinstance(v, str) and bool(v), "a scale name (str)"),
    "methods": (lambda v: isinstance(v, list) and all(isinstance(m, str) and m for m in v),
                "a list of method names (str)"),
    "seeds": (lambda v: isinstance(v, list) and all(is_int(k) and k >= 0 for k in v),
              "a list of seeds (ints >= 0)"),
}
#: ``config`` fields a file may have (older files lack some).
_CONFIG_OPTIONAL: dict[str, tuple[Any, str]] = {
    "n_context": (lambda v: v is None or (is_int(v) and v >= 0), "an int >= 0 or null"),
    "steps": (lambda v: v is None or (is_int(v) and v >= 1), "an int >= 1 or null"),
    "device": (lambda v: isinstance(v, str), "a device name (str)"),
    "overrides": (lambda v: isinstance(v, list), "a list of [method, [[field, value], ...]]"),
    "edits": (lambda v: isinstance(v, str), "an edits name (str)"),
    "select_on": (lambda v: v is None or isinstance(v, str), "a subset name (str) or null"),
    "variant": (lambda v: isinstance(v, str), "a label (str)"),
    "policy": (lambda v: isinstance(v, str), "a behaviour-policy name (str)"),
    "label": (lambda v: isinstance(v, str) and bool(v), "a scale label (str)"),
    "train": (lambda v: isinstance(v, list), "a list of [field, value] training settings"),
}
#: Config fields that say how a file is shown, not how its runs were made: a run that extends a
#: file never needs them (``same_settings``).
_DISPLAY: tuple[str, ...] = ("label",)


def _mse(v: Any) -> bool:
    return is_num(v) and v >= 0


#: Run fields beyond ``method``, ``seed``, ``test_mse`` and ``metrics`` that a run may have.
_RUN_OPTIONAL: dict[str, tuple[Any, str]] = {
    "best_val_mse": (lambda v: v is None or _mse(v), "a finite number >= 0 or null"),
    "best_step": (lambda v: is_int(v) and v >= 0, "an int >= 0"),
    "steps_done": (lambda v: is_int(v) and v >= 0, "an int >= 0"),
    "wall_time_s": (lambda v: is_num(v) and v >= 0, "a finite number of seconds >= 0"),
    "torch_threads": (lambda v: v is None or (is_int(v) and v >= 1), "an int >= 1 or null"),
}
#: ``metrics`` entries that tables read (``_measure``), checked like ``test_mse``.
_METRIC_MSES = ("test_mse_at_rest", "best_val_mse_all", "best_val_mse_at_rest")


def check_config(config: Any, where: str) -> None:
    """``ResultsFileError`` unless a results file's ``config`` has ``task``, ``scale``,
    ``methods`` and ``seeds`` of the right types and its other known fields are well typed
    (unknown fields are allowed: later versions add some)."""
    if not isinstance(config, dict):
        raise ResultsFileError(f"{where}: config is {type(config).__name__}, not an object")
    for k in _CONFIG_REQUIRED:
        if k not in config:
            raise ResultsFileError(f"{where}: its config lacks {k!r}")
    for k, (ok, allowed) in {**_CONFIG_REQUIRED, **_CONFIG_OPTIONAL}.items():
        if k in config and not ok(config[k]):
            raise ResultsFileError(f"{where}: config field {k!r} is {config[k]!r}; allowed: "
                                   f"{allowed}")


def check_run(run: Any, index: int, where: str) -> None:
    """``ResultsFileError`` unless ``run`` (entry ``index`` of a file's runs) has a ``method``
    (non-empty str), a ``seed`` (int >= 0, not a string: ``"0"`` would never match seed 0, so a
    resumed experiment would run it again), a ``test_mse`` (finite number >= 0) and, if present,
    ``metrics`` (an object whose MSE entries are finite numbers >= 0 or null) and well-typed
    ``best_val_mse``, ``best_step``, ``steps_done``, ``wall_time_s``, ``torch_threads``."""
    if not isinstance(run, dict) or not {"method", "seed", "test_mse"} <= set(run):
        raise ResultsFileError(f"{where}: run {index} lacks method, seed or test_mse")
    method, seed = run["method"], run["seed"]
    name = f"run {index} ({method!r}, seed {seed!r})"
    if not isinstance(method, str) or not method:
        raise ResultsFileError(f"{where}: {name}: field 'method' is {method!r}; allowed: a "
                               "method name (str)")
    if not is_int(seed) or seed < 0:
        raise ResultsFileError(f"{where}: {name}: field 'seed' is {seed!r} "
                               f"({type(seed).__name__}); allowed: an int >= 0")
    if not _mse(run["test_mse"]):
        raise ResultsFileError(f"{where}: {name}: field 'test_mse' is {run['test_mse']!r}; "
                               "allowed: a finite number >= 0")
    for k, (ok, allowed) in _RUN_OPTIONAL.items():
        if k in run and not ok(run[k]):
            raise ResultsFileError(f"{where}: {name}: field {k!r} is {run[k]!r}; allowed: "
                                   f"{allowed}")
    metrics = run.get("metrics", {})
    if not isinstance(metrics, dict):
        raise ResultsFileError(f"{where}: {name}: field 'metrics' is {metrics!r}; allowed: an "
                               "object of further measures ({name: value})")
    for k in _METRIC_MSES:
        if metrics.get(k) is not None and not _mse(metrics[k]):
            raise ResultsFileError(f"{where}: {name}: field 'metrics.{k}' is {metrics[k]!r}; "
                                   "allowed: a finite number >= 0 or null")


def check_runs(runs: Any, where: str) -> None:
    """``check_run`` on every entry of ``runs`` (a list), and each (method, seed) once."""
    if not isinstance(runs, list):
        raise ResultsFileError(f"{where}: runs is {type(runs).__name__}, not a list")
    seen = set()
    for i, r in enumerate(runs):
        check_run(r, i, where)
        key = (r["method"], r["seed"])
        if key in seen:
            raise ResultsFileError(f"{where}: run {key} is recorded twice; a results file "
                                   "holds each (method, seed) once")
        seen.add(key)


def migrate(res: Any, where: str = "results") -> dict[str, Any]:
    """A results dict of any known version as version ``RESULTS_VERSION`` (new dict), after
    checking its structure; ``ValueError`` saying what is wrong otherwise."""
    if not isinstance(res, dict) or res.get("format") != RESULTS_FORMAT:
        raise ValueError(f"{where} is not an iida-lite results file (format "
                         f"{RESULTS_FORMAT!r})")
    version = res.get("version")
    if version not in (1, RESULTS_VERSION):
        raise ValueError(f"{where} has results version {version!r}; this iida-lite reads "
                         f"versions 1 and {RESULTS_VERSION}")
    missing = [k for k in ("config", "runs") if k not in res]
    if missing or not isinstance(res.get("runs"), list) or not isinstance(res.get("config"),
                                                                            dict):
        raise ValueError(f"{where} lacks {missing or 'a valid config and runs list'}: it is "
                         "not a complete results file")
    check_config(res["config"], where)
    check_runs(res["runs"], where)
    if not isinstance(res.get("data", {}), dict):
        raise ResultsFileError(f"{where}: field 'data' is {res['data']!r}; allowed: an object "
                               "{seed: facts}")
    out = {**res, "version": RESULTS_VERSION, "data": dict(res.get("data", {}))}
    out["runs"] = [{**r, "metrics": dict(r.get("metrics", {}))} for r in res["runs"]]
    return out


RESULTS = ResultsKind(RESULTS_FORMAT, RESULTS_VERSION, "results", accepts=(1,),
                      migrate=migrate)
"""Table I's results files (``results_file``): version 1 files migrate on read."""
load_results = RESULTS.load


def new_results(config: dict[str, Any], command: str) -> dict[str, Any]:
    """An empty version-2 results dict for ``config`` (``ExperimentConfig.to_json()``)."""
    return RESULTS.new(command, config, runs=[], data={})


def record_run(path: str | Path, config: dict[str, Any], run: dict[str, Any],
               command: str = "", data: dict[str, Any] | None = None) -> dict[str, Any]:
    """Add one finished run to the results file at ``path`` without losing anyone else's.

    Under the file's lock: re-read it (many processes may write one file), check that it holds
    the same settings (methods and seeds may differ), add ``run`` unless that (method, seed) is
    already there (then the file is left as it is and ``run`` is dropped: the first finished
    copy wins), merge ``data`` (``{seed: facts}``), and write it back atomically.
    Returns the file's new content.
    """
    check_run(run, 0, f"{path} (the run to record)")  # before the file is touched

    def change(old: Any) -> dict[str, Any]:
        res = new_results(config, command) if old is None else old  # migrated on read
        if not same_settings(res["config"], config):
            raise ValueError(f"{path} holds results of another configuration "
                             f"({res['config']}); use another path")
        for key in EXTENSIBLE:
            res["config"][key] = list(res["config"][key]) + [
                v for v in config[key] if v not in res["config"][key]]
        if (run["method"], run["seed"]) not in {(r["method"], r["seed"]) for r in res["runs"]}:
            res["runs"].append({**run, "metrics": dict(run.get("metrics", {}))})
            res["wall_time_s"] = round(res.get("wall_time_s", 0.0) +
                                       float(run.get("wall_time_s", 0.0)), 2)
        for seed, facts in (data or {}).items():
            res["data"].setdefault(str(seed), {}).update(facts)
        res["updated"] = time.strftime("%Y-%m-%d %H:%M:%S")
        return res

    return RESULTS.update(path, change)


def same_settings(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """True when two experiment configs differ at most in their methods and seeds."""
    def strip(c: dict[str, Any]) -> dict[str, Any]:
        c = {"edits": "mjspec", "variant": "", "policy": "linear", "train": [],
             **c}  # older files lack them
        if c.get("select_on") is None:  # files before the field: the old rule, "all"
            c["select_on"] = ("all" if "select_on" not in c else
                              ExperimentConfig(task=c["task"], scale=c["scale"]).selection)
        if c.get("n_context") is None:  # the default, as the file or the command spells it
            c["n_context"] = ExperimentConfig(task=c["task"], scale=c["scale"]).context_size
        return {k: v for k, v in c.items() if k not in EXTENSIBLE + _DISPLAY}
    return strip(old) == strip(new)


#: What ``summarize`` and ``paired`` can read from a run: its test MSE over all transitions,
#: or over those at rest (``metrics["test_mse_at_rest"]``, single-step files since issue 14).
MEASURES: tuple[str, ...] = ("all", "at_rest")


def _measure(run: dict[str, Any], measure: str) -> float | None:
    if measure not in MEASURES:
        raise ValueError(f"measure must be one of {list(MEASURES)}; got {measure!r}")
    if measure == "all":
        return float(run["test_mse"])
    value = run.get("metrics", {}).get("test_mse_at_rest")
    return None if value is None else float(value)


def summarize(res: dict[str, Any], measure: str = "all") -> dict[str, np.ndarray]:
    """``{method: array of test MSE over seeds}`` in the file's method order (seeds in the
    order of the runs); ``measure="at_rest"`` reads the at-rest test MSE and leaves out
    methods whose runs do not all record it."""
    out: dict[str, list[float | None]] = {}
    for r in res["runs"]:
        out.setdefault(r["method"], []).append(_measure(r, measure))
    return {m: np.asarray(v, dtype=float) for m, v in out.items()
            if all(x is not None for x in v)}


def _paired(res: dict[str, Any], measure: str, method: str, reference: str
            ) -> tuple[dict[str, dict[int, float]], list[int]] | None:
    """``per_seed`` values and the seeds both methods ran, sorted; None when either method is
    missing or they share no seed."""
    table = per_seed(res, measure)
    if method not in table or reference not in table:
        return None
    seeds = sorted(set(table[method]) & set(table[reference]))
    return (table, seeds) if seeds else None


def per_seed(res: dict[str, Any], measure: str = "all") -> dict[str, dict[int, float]]:
    """``{method: {seed: test MSE}}`` (``measure`` as in ``summarize``)."""
    out: dict[str, dict[int, float]] = {}
    for r in res["runs"]:
        value = _measure(r, measure)
        if value is not None:
            out.setdefault(r["method"], {})[int(r["seed"])] = value
    return out


def paired(res: dict[str, Any], method: str, reference: str,
           measure: str = "all") -> dict[str, Any] | None:
    """Per-seed paired comparison of ``method`` against ``reference`` on the seeds both ran.

    Returns ``{"seeds", "diff" (method - reference per seed, original units), "ratio"
    (method / reference per seed), "n_lower" (seeds where method is lower), "n", "all_agree"
    (every seed has the same sign), "sign" ("lower", "higher" or "mixed")}``, or None when they
    share no seed. Seeds are data seeds: seed k of both methods saw the same datasets.
    """
    paired = _paired(res, measure, method, reference)
    if paired is None:
        return None
    table, seeds = paired
    diff = [table[method][k] - table[reference][k] for k in seeds]
    ratio = [table[method][k] / table[reference][k] for k in seeds]
    lower = sum(d < 0 for d in diff)
    higher = sum(d > 0 for d in diff)
    sign = "lower" if lower == len(seeds) else "higher" if higher == len(seeds) else "mixed"
    return {"seeds": seeds, "diff": diff, "ratio": ratio, "n_lower": lower, "n": len(seeds),
            "all_agree": sign != "mixed", "sign": sign}


def best_baseline(mse: dict[str, np.ndarray]) -> str | None:
    """The context-free baseline (DR or iMAML) of lowest mean test MSE, or None."""
    base = [m for m in paper.CONTEXT_FREE if m in mse]
    return min(base, key=lambda m: mse[m].mean()) if base else None


def status_lines(res: dict[str, Any]) -> list[str]:
    """One line per seed with the end-status counts of each split (files since issue 14)."""
    lines = []
    for seed, facts in sorted(res.get("data", {}).items(), key=lambda kv: int(kv[0])):
        status = facts.get("status")
        if not status:
            continue
        parts = []
        for split, counts in status.items():
            total = sum(counts.values())
            not_rest = total - counts.get("ok", 0)
            parts.append(f"{split} {not_rest}/{total} not at rest "
                         f"({counts.get('not_stopped', 0)} never stopped, "
                         f"{counts.get('off_table', 0)} off the table)")
        lines.append(f"  seed {seed}: " + "; ".join(parts))
    return lines


def best_reduction(mse: dict[str, np.ndarray]) -> tuple[str, str, float] | None:
    """(best IIDA method, best context-free baseline, 1 - IIDA/baseline) on mean test MSE."""
    iida = [m for m in paper.IIDA if m in mse]
    base = [m for m in paper.CONTEXT_FREE if m in mse]
    if not iida or not base:
        return None
    bi = min(iida, key=lambda m: mse[m].mean())
    bb = min(base, key=lambda m: mse[m].mean())
    return bi, bb, float(1.0 - mse[bi].mean() / mse[bb].mean())


def in_method_order(mse: dict[str, Any]) -> dict[str, Any]:
    """``mse`` with its methods in the paper's order (``paper.METHODS``), others after them in
    their own order: every table and figure of the course lists methods the same way."""
    known = [m for m in paper.METHODS if m in mse]
    return {m: mse[m] for m in known + [m for m in mse if m not in known]}


def seed_verdict(values: Sequence[float], reference: Sequence[float], name: str, ref_name: str,
                 smoke: bool = False) -> str:
    """One sentence comparing two methods' test errors paired by seed (same seeds, same order).

    Says the change of the mean, on how many seeds ``name`` is lower, and when the comparison
    carries no information: a single seed (no spread) or seeds that disagree; ``smoke`` adds
    that smoke-mode models are tiny. ``values``, ``reference``: ``(n_seeds,)`` errors."""
    a, b = np.asarray(values, dtype=float), np.asarray(reference, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"seed_verdict needs two 1-D arrays of one error per seed, paired by "
                         f"seed; got shapes {a.shape} and {b.shape}")
    change = describe_change(float(1.0 - a.mean() / b.mean()))
    lower = int((a < b).sum())
    text = f"{method_label(name)} vs {method_label(ref_name)}: {change}"
    if a.size == 1:
        text += " on one seed (no spread: not evidence of an ordering)"
    elif lower in (0, a.size):
        text += f", {'lower' if lower else 'higher'} on all {a.size} seeds"
    else:
        text += f", lower on {lower} of {a.size} seeds: the seeds disagree, not resolved"
    if smoke:
        text += " [smoke mode: tiny models, a check of the mechanics only]"
    return text


def bootstrap_mean(values: Sequence[float], n_boot: int = 10_000, seed: int = 0
                   ) -> tuple[float, float]:
    """95% percentile bootstrap interval ``(low, high)`` of the mean of ``values (n,)``
    (resampling the values with replacement; ``n_boot`` resamples from ``seed``)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"bootstrap_mean needs a non-empty 1-D array; got shape {v.shape}")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def paired_interval(res: dict[str, Any], method: str, reference: str,
                    measure: str = "all") -> dict[str, Any] | None:
    """Paired per-seed relative differences ``method / reference - 1`` on the seeds both ran,
    their mean and a 95% bootstrap interval over seeds (``bootstrap_mean``; NaN with fewer
    than ``MIN_INTERVAL_SEEDS`` seeds).

    Returns ``{"seeds", "rel_diff" (n,), "mean", "low", "high", "n", "n_lower",
    "distinguishable" (the interval excludes zero)}``, or None when they share no seed."""
    p = paired(res, method, reference, measure)
    if p is None:
        return None
    rel = np.asarray(p["ratio"]) - 1.0
    lo, hi = bootstrap_mean(rel) if rel.size >= MIN_INTERVAL_SEEDS else (np.nan, np.nan)
    return {"seeds": p["seeds"], "rel_diff": rel, "mean": float(rel.mean()), "low": lo,
            "high": hi, "n": p["n"], "n_lower": p["n_lower"],
            "distinguishable": bool(hi < 0 or lo > 0)}  # NaN compares False: not shown


MIN_INTERVAL_SEEDS = 3
"""Fewest seeds a bootstrap interval over seeds is computed from (fewer: no interval)."""

OUTLIER_FACTOR = 10.0
"""A seed whose test MSE is over this many times the median of the method's other seeds is
named an outlier seed (``outlier_seeds``): one such seed can decide a mean over ten."""


def outlier_seeds(res: dict[str, Any], methods: Sequence[str],
                  factor: float = OUTLIER_FACTOR) -> dict[int, dict[str, float]]:
    """``{seed: {method: test MSE / median test MSE of the method's other seeds}}`` for the
    seeds where any of ``methods`` exceeds ``factor`` (needs three seeds of a method)."""
    table = per_seed(res)
    ratios: dict[int, dict[str, float]] = {}
    for m in methods:
        vals = table.get(m, {})
        if len(vals) < 3:
            continue
        for seed, v in vals.items():
            rest = float(np.median([w for k, w in vals.items() if k != seed]))
            if rest > 0:  # a zero median has no "times"
                ratios.setdefault(seed, {})[m] = v / rest
    return {s: r for s, r in sorted(ratios.items()) if max(r.values()) > factor}


def without_seeds(res: dict[str, Any], seeds: Sequence[int]) -> dict[str, Any]:
    """A copy of a results dict (or block) without the runs of ``seeds`` (a sensitivity
    check: what a mean says without the seeds that decide it)."""
    drop = {int(s) for s in seeds}
    return {**res, "runs": [r for r in res["runs"] if int(r["seed"]) not in drop]}


def outlier_lines(res: dict[str, Any], method: str, reference: str,
                  test_facts: dict[int, dict[str, Any]] | None = None) -> list[str]:
    """Sentences on the outlier seeds of ``method`` and ``reference`` (``outlier_seeds``): how
    far each is above the median, and, from ``test_facts`` (``{seed: floors entry}`` with
    ``analysis.floors.extrapolation``'s keys), how far its test states reach outside its
    training states against the other seeds; then the paired interval without them."""
    out_seeds = outlier_seeds(res, (reference, method))
    if not out_seeds:
        return []
    lines = []
    facts = test_facts or {}
    others = {k: f for k, f in facts.items() if k not in out_seeds and "max_z" in f}
    for seed, ratios in out_seeds.items():
        parts = [f"{r:.0f} times for {method_label(m)}" for m, r in ratios.items()]
        parts[0] = parts[0].replace(" times for", " times the median of the other seeds for")
        text = f"seed {seed} is an outlier: its test MSE is " + " and ".join(parts)
        fact = facts.get(seed, {})
        if "max_z" in fact and others:
            text += (f"; its test states reach {fact['max_z']:.0f} training standard deviations "
                     f"from the training mean (the other seeds at most "
                     f"{max(f['max_z'] for f in others.values()):.0f})")
            shortest = min(f.get("shortest_path", -1) for f in others.values())
            if 0 <= fact.get("shortest_path", -1) < shortest:  # only where it sets it apart
                text += (f", and its shortest test path ends after {fact['shortest_path']} "
                         f"steps (the other seeds' after at least {shortest})")
        lines.append(text)
    rest = paired_interval(without_seeds(res, list(out_seeds)), method, reference)
    if rest is not None:
        lines.append("without " + ("it" if len(out_seeds) == 1 else "them") + ": "
                     + interval_sentence(method, reference, rest))
    return lines


def interval_sentence(name: str, ref_name: str, iv: dict[str, Any]) -> str:
    """One sentence of a ``paired_interval``: the mean change, the interval, the seeds, and
    "not distinguishable from zero" where the interval covers zero."""
    if not np.isfinite(iv["low"]):
        return (f"{method_label(name)} vs {method_label(ref_name)} over {count(iv['n'], 'seed')}: "
                f"{100 * iv['mean']:+.0f}%, too few seeds for an interval")
    text = (f"{method_label(name)} vs {method_label(ref_name)} over {iv['n']} seeds: "
            f"{100 * iv['mean']:+.0f}% (95% bootstrap interval {100 * iv['low']:+.0f}% to "
            f"{100 * iv['high']:+.0f}%; lower on {iv['n_lower']} of {iv['n']} seeds)")
    return text + (": not distinguishable from zero" if not iv["distinguishable"] else "")


def block_verdict(res: dict[str, Any], method: str, reference: str,
                  measure: str = "all", smoke: bool = False) -> str | None:
    """``seed_verdict`` of two methods of a results file (or merged block) on the seeds both
    ran, paired by seed number (a file's runs need not be in seed order: ``summarize`` arrays
    must not be paired position by position); None when they share no seed."""
    paired = _paired(res, measure, method, reference)
    if paired is None:
        return None
    table, seeds = paired
    return seed_verdict([table[method][k] for k in seeds], [table[reference][k] for k in seeds],
                        method, reference, smoke)


def describe_change(reduction: float) -> str:
    """``0.81`` -> ``"81% less error"``, ``-0.03`` -> ``"3% more error"``."""
    word = "less" if reduction >= 0 else "more"
    return f"{100 * abs(reduction):.0f}% {word} error"


def _paired_text(pair: dict[str, Any], scale: float) -> str:
    diffs = " ".join(f"{d / scale:+.2f}" for d in pair["diff"])
    return f"{diffs} ({pair['n_lower']}/{pair['n']} lower)"


#: Tasks whose state is a position in metres, so their MSE is in m^2 (RMSE printed in cm).
METRE_TASKS = ("slide_puck", "robot_slide")


def _mean_std(v: np.ndarray) -> str:
    """``mean ± std`` in 18 characters; one value prints its mean only (a std over one seed is
    no spread, and "± 0.00" would read as a measured zero)."""
    if v.size == 1:
        return f"{v.mean():>10.2f}{'':8}"
    return f"{v.mean():>10.2f} ± {v.std():<6.2f}"


def render_table(results: dict[str, Any] | Sequence[dict[str, Any]], *,
                 details: bool = True) -> str:
    """Ours beside the paper's Table I, one block per task, in the paper's scale.

    Each block: mean ± std over seeds of the test MSE on all transitions and, where the file
    records it, at rest; the paper's value; the best IIDA model's reduction against the best
    context-free baseline. With ``details`` (the default) each block goes on with what
    ``block_details`` lists (the per-seed bookkeeping); ``details=False`` leaves it for
    ``render_details`` to print elsewhere (a chapter's collapsed details cell)."""
    lines = []
    for res in _blocks(results):
        lines += _table_lines(res)
        if details:
            lines += block_details(res)
    return "\n".join(lines)


def render_details(results: dict[str, Any] | Sequence[dict[str, Any]]) -> str:
    """The bookkeeping behind ``render_table(..., details=False)``, one block per task: its
    heading line, ``block_details``, then the commands and notes of the files it was read
    from, the commands that added runs to a resumed file (files since runs record their
    command) and the training time (for a merged block, see ``merge_results``)."""
    lines = []
    for res in _blocks(results):
        lines.append(_heading(res))
        lines += block_details(res)
        sources = res.get("sources") or [{"command": res.get("command"),
                                          "note": res.get("note")}]
        known = {src.get("command") for src in sources}
        added: dict[str, list[str]] = {}  # runs a resumed file gained from other commands
        for r in res["runs"]:
            if r.get("command") and r["command"] not in known:
                added.setdefault(r["command"], []).append(f"{r['method']} seed {r['seed']}")
        texts = [(label, text) for src in sources
                 for label, text in (("from", src.get("command")), ("note", src.get("note")))]
        texts += [(f"{', '.join(runs)} from", cmd) for cmd, runs in added.items()]
        for label, text in texts:
            if text:  # wrapped between words: JupyterLab would cut them anywhere
                lines += textwrap.wrap(f"{label}: {text}", 96, initial_indent="  ",
                                       subsequent_indent="    ", break_long_words=False)
        if res.get("wall_time_s"):
            lines.append(f"  {_duration(res['wall_time_s'])} of training in all")
        lines.append("")
    return "\n".join(lines).rstrip("\n")


def _duration(seconds: float) -> str:
    """A training time as people say it: ``"40 s"``, ``"12 min"``, ``"2.5 h"`` (never ``"0.0 h"``
    for a short run)."""
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _blocks(results: dict[str, Any] | Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``results`` as a list of blocks, each checked for unfinished or NaN runs."""
    blocks = [results] if isinstance(results, dict) else list(results)
    for res in blocks:  # a NaN would print "nan% more error"
        check_runs(res["runs"], f"results of {res['config']['task']}")
    return blocks


def _heading(res: dict[str, Any]) -> str:
    """A block's first line: task, scale, seeds finished, selection rule, edits, variant."""
    task, edits = res["config"]["task"], res["config"].get("edits", "mjspec")
    n_seeds = len({r["seed"] for r in res["runs"]})  # finished, not only configured
    variant = variant_label(res)
    return (f"{task} (test MSE x{paper.TABLE_I_SCALE[task]:g}; ours: {block_key(res)[1]} "
            f"scale, {count(n_seeds, 'seed')}, selected on "
            f"{selection_rule(res).replace('_', '-')} validation MSE"
            f"{'' if edits == 'mjspec' else f', {edits} edits'}"
            f"{f', {variant}' if variant else ''})")


def _table_lines(res: dict[str, Any]) -> list[str]:
    """The heading, one row per method beside the paper's, the RMSE per coordinate (tasks in
    metres) and the best-IIDA reduction."""
    task = res["config"]["task"]
    scale = paper.TABLE_I_SCALE[task]
    mse = in_method_order(summarize(res))
    rest = in_method_order(summarize(res, "at_rest"))
    n_seeds = len({r["seed"] for r in res["runs"]})  # finished, not only configured
    lines = [_heading(res),
             f"  {'method':<18}{'ours, all':>18}{'ours, at rest':>18}{'seeds':>7}"
             f"{'paper':>18}"]
    for m, v in mse.items():
        ref = paper.TABLE_I.get(task, {}).get(m)
        ref_s = f"{ref[0]:.2f} ± {ref[1]:.2f}" if ref else "n/a"
        r = rest.get(m)
        rest_s = "—" if r is None else _mean_std(r / scale).strip()
        lines.append(f"  {m:<18}{_mean_std(v / scale)}{rest_s:>18}{len(v):>7}{ref_s:>18}")
    if task in METRE_TASKS:  # an MSE in m^2 read as a distance
        lines += textwrap.wrap("RMSE per coordinate, ours, all (cm): " + ", ".join(
            f"{m} {np.mean(100 * np.sqrt(v)):.2f}" for m, v in mse.items()), 90,
            initial_indent="  ", subsequent_indent="    ")
    # only methods that finished every seed of the block: means over one set of seeds
    red = best_reduction({m: v for m, v in mse.items() if len(v) == n_seeds})
    if red:
        lines.append(f"  best IIDA ({red[0]}) vs best context-free ({red[1]}): "
                     f"{describe_change(red[2])} (paper: "
                     f"{100 * paper.REDUCTION.get(task, float('nan')):.0f}% less)")
    return lines


def block_details(res: dict[str, Any]) -> list[str]:
    """A block's bookkeeping lines: per method, the paired per-seed differences against DR and
    against the best context-free baseline with how many seeds are lower (a claim "as the
    paper" needs every seed to agree); then the end-status counts per seed."""
    task = res["config"]["task"]
    scale = paper.TABLE_I_SCALE[task]
    mse = in_method_order(summarize(res))
    rest = in_method_order(summarize(res, "at_rest"))
    lines = []
    for measure, table in (("all", mse), ("at rest", rest)):
        refs = [x for x in dict.fromkeys(["dr", best_baseline(table)]) if x in table]
        if not refs or len(table) < 2:
            continue
        lines.append(f"  paired per-seed differences, {measure} (x{scale:g}; method - "
                     "reference, seed order):")
        for m in table:
            parts = []
            for ref in refs:
                pair = None if m == ref else paired(res, m, ref, measure.replace(" ", "_"))
                if pair:
                    parts.append(f"vs {ref} {_paired_text(pair, scale)}")
            if parts:
                lines.append(f"    {m:<18}" + "; ".join(parts))
    return lines + status_lines(res)


def selection_rule(res: dict[str, Any]) -> str:
    """The validation MSE a results file's runs were selected on: ``"all"`` for files made
    before the field existed (and bodies), else its ``config["select_on"]`` or the task's
    default."""
    config = res["config"]
    if "select_on" not in config:
        return "all"
    if config["select_on"] is not None:
        return str(config["select_on"])
    used = {r.get("metrics", {}).get("select_on") for r in res.get("runs", [])} - {None}
    if len(used) == 1:
        return used.pop()
    return ExperimentConfig(task=config["task"], scale=config["scale"]).selection


def block_key(res: dict[str, Any]) -> tuple[str, ...]:
    """(task, scale label, edits, selection rule, variant): files that share it form one
    table block. The scale label is the config's ``scale``, or its ``label`` where a file
    records one (the four single-step files made with ``--scale paper --steps 10000``, iMAML's
    with ``--steps 1000``: the CPU scale's data and training, labelled ``"cpu"`` once by
    ``scripts/migrate_scale_labels.py``). Data from another behaviour policy than the standing
    one (``config["policy"]``) is a variant of its own: ``"<variant>-<policy>-policy"``
    (``"sac-policy"`` alone); so are changed training settings (``config["train"]``, ``--set
    train.FIELD=...``): ``"train-lr=0.002"``."""
    if "block" in res:  # a merged block keeps the key of its files
        return tuple(res["block"])
    config = res["config"]
    train = "+".join(f"{k}={v}" for k, v in config.get("train", []))
    variant = "-".join(filter(None, (str(config.get("variant", "")),
                                     policy_variant(config.get("policy", "linear")),
                                     f"train-{train}" if train else "")))
    return (config["task"], config.get("label", config["scale"]), config.get("edits", "mjspec"),
            selection_rule(res), variant)


def variant_label(res: dict[str, Any]) -> str:
    """The variant part of a block's name as a reader sees it: the control variant
    (``config["variant"]``), then whose policy collected the data where that needs saying
    (``data.policies.policy_data_label``); "" for the course's own rows of every other task."""
    config = res["config"]
    parts = [str(config.get("variant", "")),
             policy_data_label(config["task"], config.get("policy", "linear"))]
    return ", ".join(p for p in parts if p)


def merge_results(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One results dict per ``block_key`` (task, scale label, edits, selection rule, variant):
    the runs of every file of that block joined, in order of first appearance.

    Files of one block may differ in other settings (the shipped iMAML rows were trained with
    fewer steps, say): the merged dict keeps the first file's ``config`` with the union of
    methods and seeds, lists every file's ``command`` and ``note`` under ``sources``, and sums
    the wall time. A (method, seed) present in two files of one block is an error; CPU-scale and
    paper-scale files of a body, or MjSpec and original-code environments, stay apart.
    """
    merged: dict[tuple[str, ...], dict[str, Any]] = {}
    for res in results:
        task = res["config"]["task"]
        key = block_key(res)
        if key not in merged:
            merged[key] = {**res, "config": dict(res["config"]), "runs": [], "sources": [],
                           "data": {}, "wall_time_s": 0.0, "block": list(key)}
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
                               "config": res["config"],
                               "made_before": list(res.get("made_before", []))})
        for seed, facts in res.get("data", {}).items():
            out.setdefault("data", {}).setdefault(str(seed), {}).update(facts)
        out["wall_time_s"] += float(res.get("wall_time_s", 0.0))
    return list(merged.values())


def course_blocks(blocks: Sequence[dict[str, Any]], variant: str = "",
                  edits: str = "mjspec") -> dict[tuple[str, str], dict[str, Any]]:
    """The blocks of one ``variant`` ("" : the course's own rows) and ``edits``, keyed by
    (task, scale label)."""
    out = {}
    for block in blocks:
        task, scale, e, _, v = block_key(block)
        if e == edits and v == variant:
            out[(task, scale)] = block
    return out


def shipped_files(pattern: str) -> list[Path]:
    """The files shipped in ``data/results/`` whose names match ``pattern`` (sorted)."""
    return sorted((DATA_DIR / "results").glob(pattern))


def shipped_results(pattern: str = "table1-*.json", tasks: Sequence[str] | None = None,
                    superseded: bool = False) -> list[dict[str, Any]]:
    """The results files shipped in ``data/results/`` whose names match ``pattern``, merged into
    blocks (``merge_results``), keeping the blocks of ``tasks`` (None: all). Files marked
    ``superseded_by`` another (made before a change that the other file's runs include) are
    left out unless ``superseded``."""
    files = [load_results(p) for p in shipped_files(pattern)]
    blocks = merge_results([r for r in files if superseded or not r.get("superseded_by")])
    return [b for b in blocks if tasks is None or b["config"]["task"] in tasks]


def plot_table(ax: Any, res: dict[str, Any], show_paper: bool = True, log: bool = False) -> None:
    """Bar chart of one task's results in the paper's scale and method order: the mean test MSE
    over seeds as a bar, every seed as a dot on it (an error bar of one std would reach below
    zero, and below a log axis, where seeds differ by several times), one fixed colour per
    method; the paper's means as black diamonds. ``log``: a log axis, with the mean as a short
    line instead of a bar (a bar on a log axis starts at an arbitrary bottom)."""
    task = res["config"]["task"]
    scale = paper.TABLE_I_SCALE[task]
    mse = in_method_order(summarize(res))
    names = list(mse)
    x = np.arange(len(names))
    means = [mse[n].mean() / scale for n in names]
    if log:
        ax.hlines(means, x - 0.35, x + 0.35, colors=[method_color(n) for n in names], lw=3,
                  label="ours (mean)")
        ax.set_yscale("log")
    else:
        ax.bar(x, means, color=[method_color(n) for n in names], label="ours (mean)")
    dots = [(i, v / scale) for i, n in enumerate(names) for v in mse[n]]
    ax.scatter([d[0] for d in dots], [d[1] for d in dots], s=12, color="0.15", zorder=3,
               label="ours (each seed)")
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
    _, label, edits, _, _ = block_key(res)  # a control block says which one it is
    extra = "".join(f", {x}" for x in (variant_label(res),
                                       f"{edits} edits" if edits != "mjspec" else "")
                    if x)
    ax.set_title(f"{task} ({label} scale, {count(n_seeds, 'seed')}{extra})", pad=20)
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=3)
    if log:  # after everything is drawn: the limits are final
        readable_log_axis(ax, "y")
