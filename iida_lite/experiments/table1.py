"""The experiment runner behind Table I: datasets -> training -> test MSE -> results file.

``run_experiment(ExperimentConfig(...), path)`` builds (or loads) the datasets of every seed,
trains every method on every seed with model selection on validation, evaluates the kept
best-validation checkpoint on test, and records each finished run in the JSON results file at
once (``results.record_run``: locked, re-read, merged, atomic), so many processes may share one
file. Interrupted runs resume: a (method, seed) already in the file is neither lost nor redone;
a run with the same settings and more seeds or methods extends the file.

As in the paper, the seed is also the data seed: seed ``k`` generates its own ribbon split,
environments and actions.

Single-step runs keep the checkpoint of the best *at-rest* validation MSE by default
(``ExperimentConfig.select_on``; ``--select all`` restores the old rule) and record, per run,
the test MSE over all transitions (``test_mse``) and over those at rest
(``metrics["test_mse_at_rest"]``), and per seed the end-status counts of every split
(``data[seed]["status"]``), so that every shipped number says how many slides never stopped.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.data.single_step import DatasetConfig
from iida_lite.envs.registry import ROBOT_TASKS
from iida_lite.experiments import paper
from iida_lite.experiments.results import (
    load_results,
    new_results,
    record_run,
    same_settings,
    selection_rule,
)
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.io import check_writable, this_command
from iida_lite.modes import RunSettings
from iida_lite.robot.dataset import task_datasets
from iida_lite.style import count
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluate_subsets, evaluation_seed, per_transition_mse


def run_experiment(config: ExperimentConfig, path: str | Path, resume: bool = True,
                   progress: bool = True, command: str | None = None,
                   cache: bool = True, run: RunSettings | None = None) -> dict[str, Any]:
    """Run (or resume) every (method, seed) of ``config``, writing ``path`` after each run;
    ``run``: the run settings its models are obtained with (``train_method``).

    Trained models go through ``experiment.train_method``: with ``cache=True`` a model already
    trained with the same method, overrides, configuration, seed and data (by a notebook, say)
    is loaded instead of retrained.

    Returns the results dict (also on disk): ``runs`` is a list of
    ``{method, seed, test_mse, best_val_mse, best_step, steps_done, wall_time_s,
    torch_threads, metrics}``.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder; the results file needs a file name, e.g. "
                                f"{path / ('table1-' + config.task + '.json')}")
    check_writable(path.parent, "results")
    command = command or this_command()
    if path.exists():
        if not resume:
            raise FileExistsError(f"{path} exists; resume it, or choose another path (its "
                                  "runs are never overwritten)")
        res = load_results(path)
        if not same_settings(res["config"], config.to_json()):
            raise ValueError(f"{path} holds results of another configuration "
                             f"({res['config']}); use another path")
    else:
        res = new_results(config.to_json(), command)
    start = time.perf_counter()
    for seed in config.seeds:
        done = {(r["method"], r["seed"]) for r in res["runs"]}
        if all((m, seed) in done for m in config.methods):
            continue
        data = task_datasets(config.task, config.scale, seed, progress, config.edits,
                            policy=config.policy)
        facts = dataset_facts(data, config.policy)
        for method in config.methods:
            if path.exists():  # another process may have finished it meanwhile
                res = load_results(path)
            if (method, seed) in {(r["method"], r["seed"]) for r in res["runs"]}:
                continue
            train_cfg = config.train_config(method, seed, data["val"]).replace(progress=progress)
            out = train_method(method, data["train"], data["val"], train_cfg, seed,
                               config.method_overrides(method), cache=cache, run=run)
            test = evaluate_subsets(out.model, data["test"], config.context_size,
                                    seed=evaluation_seed(seed))
            test_mse = test["mse"]
            record = {"method": method, "seed": seed, "test_mse": test_mse,
                   "best_val_mse": out.best_val_mse,
                   "best_step": selected_step(out.history, train_cfg.select_on),
                   "steps_done": out.history["step"][-1],
                   "wall_time_s": round(out.wall_time_s, 2),
                   "command": command,  # a resumed file gains runs from other commands
                   **({"torch_threads": out.torch_threads} if out.torch_threads else {}),
                   "metrics": {**run_metrics(out.history, train_cfg.select_on, test),
                               **extra_metrics(config, out.model, data["test"], seed)}}
            res = record_run(path, config.to_json(), record, command,
                             data={seed: facts} if facts else None)
            if progress:
                print(f"{config.task} {method} seed {seed}: test MSE {test_mse:.3e} "
                      f"(best val {out.best_val_mse:.3e} at step {record['best_step']}, "
                      f"{out.wall_time_s:.0f} s)")
    res.setdefault("session_seconds", round(time.perf_counter() - start, 1))
    return res


def extra_metrics(config: ExperimentConfig, model: Any, test: Any, seed: int) -> dict[str, float]:
    """Measures of a run beside its test MSE. Robot tasks: the mean Euclidean error of the
    predicted end position (m; the paper's second robot measure), on the same contexts as the
    test MSE."""
    if config.task not in ROBOT_TASKS:
        return {}
    err = per_transition_mse(model, test, config.context_size, seed=evaluation_seed(seed))
    return {"mean_euclidean_m": float(np.sqrt(2.0 * err).mean())}  # err: mean over x and y


def rms_euclidean_m(run: dict[str, Any]) -> float:
    """RMS Euclidean error of a robot run's predicted end positions, m:
    ``sqrt(mean ||s'_pred - s'||^2) = sqrt(2 * test MSE)``, since the test MSE averages the
    squared error over x and y on the same transitions and contexts (``extra_metrics``'s mean
    Euclidean error is the mean of the square roots instead, never larger). The paper's robot
    "average Euclidean errors" equal the square root of its Robot row's MSE (7.9 cm and
    sqrt(6.30e-3 m^2) for DR): an RMS, of the distance if its MSE sums x and y, per axis (ours
    divided by sqrt(2)) if it averages them as ours does; the paper does not say which."""
    return float(np.sqrt(2.0 * run["test_mse"]))


def robot_errors(res: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    """The Euclidean errors of a robot results file's (or block's) runs, cm, seed by seed in
    file order: ``{method: {"rms": (seeds,), "mean": (seeds,)}}`` (``rms_euclidean_m`` and the
    recorded ``mean_euclidean_m``; runs without the latter are left out)."""
    out: dict[str, dict[str, list[float]]] = {}
    for r in res["runs"]:
        if "mean_euclidean_m" in r.get("metrics", {}):
            e = out.setdefault(r["method"], {"rms": [], "mean": []})
            e["rms"].append(100 * rms_euclidean_m(r))
            e["mean"].append(100 * r["metrics"]["mean_euclidean_m"])
    return {m: {k: np.asarray(v) for k, v in e.items()} for m, e in out.items()}


def render_robot_errors(res: dict[str, Any]) -> str:
    """One line per method of ``robot_errors``: RMS and mean Euclidean error (mean ± std over
    seeds, the mean alone for one seed; cm) beside the paper's stated error (an RMS;
    ``paper.ROBOT_EUCLIDEAN_CM``)."""

    def spread(v: np.ndarray) -> str:  # one seed has no spread: "± 0.00" would read as one
        return f"{v.mean():5.2f}" if v.size == 1 else f"{v.mean():5.2f} ± {v.std():.2f}"

    lines = []
    for m, e in robot_errors(res).items():
        ref = paper.ROBOT_EUCLIDEAN_CM.get(m)
        lines.append(f"  {m:<18} RMS {spread(e['rms'])} cm, mean {spread(e['mean'])} cm over "
                     f"{count(len(e['rms']), 'seed')}   paper (RMS): "
                     + ("n/a (no true parameters)" if ref is None else f"{ref:.1f} cm"))
    return "\n".join(lines)


def _experiment_of(config: dict[str, Any]) -> ExperimentConfig:
    """The ``ExperimentConfig`` a results file's ``config`` describes."""
    fields = {k: v for k, v in config.items() if k in ExperimentConfig.__dataclass_fields__}
    fields["methods"] = tuple(fields.get("methods", ()))
    fields["seeds"] = tuple(fields.get("seeds", ()))
    fields["overrides"] = tuple((m, tuple((f, tuple(v) if isinstance(v, list) else v)
                                          for f, v in fv))
                                for m, fv in fields.get("overrides", ()))
    fields["train"] = tuple((f, tuple(v) if isinstance(v, list) else v)
                            for f, v in fields.get("train", ()))
    return ExperimentConfig(**fields)


def reuse_identical_runs(config: ExperimentConfig, path: str | Path, old_path: str | Path,
                         command: str = "", progress: bool = True) -> list[tuple[str, int]]:
    """Copy into the results file at ``path`` the runs of an older file (``old_path``, made with
    the old selection rule) whose results the at-rest rule *cannot* change, instead of training
    them again; returns the copied (method, seed) pairs.

    A run qualifies when the older file selected on all transitions, ``config`` selects at rest,
    both describe the same training of that method (``train_config`` and model fields equal up
    to the selection rule; the same datasets), and the seed's validation *and* test splits hold
    only slides at rest: then the at-rest validation MSE equals the all-slides one at every
    evaluation, so the same checkpoint is kept, and the at-rest test MSE equals the test MSE.
    Training is deterministic under its seed, so a rerun would reproduce the number bit for bit
    (``tests/test_readme_numbers.py`` checks this on the runs that were trained again). Copied
    runs carry ``metrics["reused_from"]``.
    """
    old = load_results(old_path)
    old_exp = _experiment_of(old["config"])
    if selection_rule(old) != "all" or config.selection != "at_rest":
        raise ValueError("reuse copies runs of an all-slides-selected file into an at-rest-"
                         f"selected one; {old_path} / this configuration do not fit")
    if old_exp.task != config.task or DatasetConfig.for_mode(
            old_exp.task, old_exp.scale == "smoke") != DatasetConfig.for_mode(
            config.task, config.scale == "smoke"):
        raise ValueError(f"{old_path} was made on other datasets ({old_exp.task}, "
                         f"{old_exp.scale}); nothing can be reused")
    copied = []
    for r in old["runs"]:
        method, seed = r["method"], int(r["seed"])
        if method not in config.methods or seed not in config.seeds:
            continue
        if Path(path).exists() and (method, seed) in {
                (x["method"], x["seed"]) for x in load_results(path)["runs"]}:
            continue
        data = task_datasets(config.task, config.scale, seed, progress)
        if not all(d.status is not None and bool(d.at_rest().all())
                   for d in (data["val"], data["test"])):
            continue  # a slide not at rest in val or test: the rule can change the result
        same_training = (old_exp.train_config(method, seed).replace(select_on="all")
                         == config.train_config(method, seed, data["val"]).replace(
                             select_on="all"))
        if not same_training or old_exp.method_overrides(method) != config.method_overrides(
                method) or old_exp.context_size != config.context_size:
            continue
        n = data["test"].n_transitions
        run = {**{k: r[k] for k in ("method", "seed", "test_mse", "best_val_mse", "best_step",
                                    "steps_done", "wall_time_s") if k in r},
               "metrics": {"select_on": "at_rest", "best_val_mse_all": r["best_val_mse"],
                           "best_val_mse_at_rest": r["best_val_mse"], "n_test": n,
                           "test_mse_at_rest": r["test_mse"], "n_test_at_rest": n,
                           "reused_from": Path(old_path).name}}
        record_run(path, config.to_json(), run, command,
                   data={seed: dataset_facts(data, config.policy)})
        copied.append((method, seed))
        if progress:
            print(f"{config.task} {method} seed {seed}: reused from {Path(old_path).name} "
                  "(every val and test slide at rest: the at-rest rule keeps the same "
                  "checkpoint)")
    return copied


def selected_step(history: dict[str, list[float]], select_on: str) -> int:
    """The step of the checkpoint ``fit`` kept under ``select_on`` (first minimum)."""
    key = "val_mse" if select_on == "all" else "val_mse_at_rest"
    return int(history["step"][int(np.nanargmin(history[key]))])


def run_metrics(history: dict[str, list[float]], select_on: str,
                test: dict[str, Any]) -> dict[str, Any]:
    """The ``metrics`` of one run: the selection rule, the validation MSE (all and at rest)
    of the kept checkpoint, and the test MSE at rest with the counts behind both test MSEs."""
    i = history["step"].index(selected_step(history, select_on))
    out: dict[str, Any] = {"select_on": select_on, "best_val_mse_all": history["val_mse"][i],
                           "n_test": test["n"]}
    if "val_mse_at_rest" in history:
        out.update(best_val_mse_at_rest=history["val_mse_at_rest"][i],
                   test_mse_at_rest=test["mse_at_rest"], n_test_at_rest=test["n_at_rest"])
    return out


def dataset_facts(data: dict[str, Any], policy: str = "linear") -> dict[str, Any]:
    """What a results file records of a seed's datasets: ``{"status": {split: {status name:
    count}}}`` of datasets with end statuses, and ``"policy_sha256"`` (the behaviour-policy
    manifest the paths were collected with, from the training split's recipe) for data of
    another policy than the standing one, so a re-exported actor is caught
    (``tests/test_sac_policy.py``); {} when neither applies."""
    facts: dict[str, Any] = {}
    counts = {split: d.status_counts() for split, d in data.items()}
    if all(c is not None for c in counts.values()):
        facts["status"] = counts
    if policy != "linear":
        facts["policy_sha256"] = data["train"].recipe["policy_sha256"]
    return facts
