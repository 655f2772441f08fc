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

import dataclasses
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite import paper
from iida_lite.training import TrainConfig

RESULTS_FORMAT = "iida-lite-results"
RESULTS_VERSION = 1
SCALES = ("smoke", "cpu", "paper")

#: Gradient steps and LR schedule per task at paper scale (the original: Slide Puck 4000 epochs
#: of ~16 iterations with a x0.1 step at half; Push Box 20000 epochs of 2 iterations, step at
#: 15000 epochs).
PAPER_TRAINING: dict[str, dict[str, Any]] = {
    "slide_puck": {"steps": 64000, "lr_decay_step": 32000, "eval_every": 1000},
    "push_box": {"steps": 40000, "lr_decay_step": 30000, "eval_every": 1000},
    # multi-step bodies: the original trained 30 / 4 / 4 "epochs" of one step per transition
    # (millions of steps); we use a fixed budget with the same x0.1 decay near the end
    "hopper": {"steps": 20000, "lr_decay_step": 15000, "eval_every": 1000},
    "swimmer": {"steps": 20000, "lr_decay_step": 15000, "eval_every": 1000},
    "humanoid": {"steps": 20000, "lr_decay_step": 15000, "eval_every": 1000},
}
SINGLE_STEP_TASKS: tuple[str, ...] = ("slide_puck", "push_box")
BODIES: tuple[str, ...] = ("hopper", "swimmer", "humanoid")
#: Context points at train and test time (paper: 8 single-step, 128 multi-step); smoke-mode
#: multi-step data has as few as 40 transitions per environment, so smoke uses 32 there.
PAPER_N_CONTEXT: dict[str, int] = {"slide_puck": 8, "push_box": 8, "hopper": 128,
                                   "swimmer": 128, "humanoid": 128}
SMOKE_N_CONTEXT: dict[str, int] = {**PAPER_N_CONTEXT, "hopper": 32, "swimmer": 32,
                                   "humanoid": 32}
SMOKE_TRAINING: dict[str, Any] = {"steps": 1500, "eval_every": 250}
#: The CPU scale: the largest runs that finish on 2 CPU cores in about an hour per table block.
#: Single-step tasks: the paper's data, 10 000 steps (x0.1 LR at 5 000). Multi-step bodies: the
#: ``MultiStepConfig.cpu`` data (20/5/5 paths of <= 200 steps, Humanoid 10/3/3; 10 environments
#: per split), N = 32 context points, 2 000 steps (x0.1 LR at 1 500). Paper scale stays one flag
#: away (``--scale paper``) and runs unchanged on a GPU.
CPU_TRAINING: dict[str, dict[str, Any]] = {
    **{t: {"steps": 10000, "lr_decay_step": 5000, "eval_every": 1000}
       for t in ("slide_puck", "push_box")},
    **{b: {"steps": 2000, "lr_decay_step": 1500, "eval_every": 250}
       for b in ("hopper", "swimmer", "humanoid")},
}
CPU_N_CONTEXT: dict[str, int] = SMOKE_N_CONTEXT
#: CPU-scale iMAML: the 128-wide network and 16-task meta-batches of the smoke scale, 1 000
#: meta-steps on single-step tasks, 300 on the bodies (whose inner loops see 32 points).
CPU_METHOD: dict[str, dict[str, Any]] = {
    "imaml": {"overrides": {"hidden": (128, 128)},
              "train": {"steps": 1000, "lr_decay_step": 500, "eval_every": 500,
                        "batch_size": 16},
              "train_bodies": {"steps": 300, "lr_decay_step": 225, "eval_every": 100,
                               "batch_size": 16}},
}
#: Smoke-mode model and training changes. iMAML adapts a weight copy per task, ~100x the cost of
#: an IIDA step at the paper's sizes on a CPU: smoke mode uses 16 tasks per meta-batch, a 128-wide
#: network and 100 steps (stated wherever its numbers are shown); ``steps`` does not override it.
SMOKE_METHOD: dict[str, dict[str, Any]] = {
    "imaml": {"overrides": {"hidden": (128, 128)},
              "train": {"steps": 100, "batch_size": 16, "eval_every": 50}},
}
#: Paper-scale training changes per method: iMAML meta-batches of 16 tasks (the paper does not
#: state its meta-batch; 16 is the iMAML authors' script default).
PAPER_METHOD: dict[str, dict[str, Any]] = {"imaml": {"train": {"batch_size": 16}}}
#: Method-specific learning rates (paper: iMAML's outer LR 2.5e-3; everything else 1e-3).
METHOD_LR: dict[str, float] = {"imaml": 2.5e-3}


@dataclass(frozen=True)
class ExperimentConfig:
    """One Table I experiment on one task.

    Attributes:
        task: single-step task name (``"slide_puck"``, ``"push_box"``).
        methods: model registry names.
        seeds: data and training seeds (the paper: 3).
        scale: ``"smoke"`` (small data, short training), ``"cpu"`` (the largest runs that
            fit 2 CPU cores, see ``CPU_TRAINING``) or ``"paper"`` (the paper's data sizes and
            training lengths).
        n_context: context points at training and test time; None: the task's default
            (paper: 8 single-step, 128 multi-step; smoke multi-step: 32).
        steps: override the number of gradient steps (None: the scale's default).
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        overrides: ``((method, ((field, value), ...)), ...)`` model overrides.
        edits: multi-step bodies only: ``"mjspec"`` (ours) or ``"original"`` (Hopper and
            Swimmer environments edited as the original code did, ``envs.original_edits``).
    """

    task: str = "slide_puck"
    methods: tuple[str, ...] = paper.METHODS
    seeds: tuple[int, ...] = (0, 1, 2)
    scale: str = "paper"
    n_context: int | None = None
    steps: int | None = None
    device: str = "auto"
    overrides: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = field(default=())
    edits: str = "mjspec"

    def __post_init__(self) -> None:
        from iida_lite.models import MODEL_REGISTRY
        from iida_lite.multistep_data import EDITS

        if self.scale not in SCALES:
            raise ValueError(f"unknown scale {self.scale!r}; allowed: {list(SCALES)}")
        if self.task not in PAPER_TRAINING:
            raise KeyError(f"unknown task {self.task!r}; the runner knows "
                           f"{sorted(PAPER_TRAINING)}")
        unknown = [m for m in self.methods if m not in MODEL_REGISTRY]
        if unknown:
            raise KeyError(f"unknown method(s) {unknown}; allowed: {sorted(MODEL_REGISTRY)}")
        if not self.methods or not self.seeds:
            raise ValueError("need at least one method and one seed")
        if self.edits not in EDITS:
            raise ValueError(f"unknown edits {self.edits!r}; allowed: {list(EDITS)}")
        if self.edits != "mjspec" and self.task not in BODIES:
            raise ValueError(f"edits={self.edits!r} applies to the multi-step bodies, not "
                             f"{self.task!r}")
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"steps must be a positive int or None, got {self.steps}")
        if self.n_context is not None and self.n_context < 0:
            raise ValueError(f"n_context must be >= 0 or None, got {self.n_context}")
        object.__setattr__(self, "methods", tuple(self.methods))
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))

    @property
    def context_size(self) -> int:
        """``n_context``, or the task's default at this scale."""
        if self.n_context is not None:
            return self.n_context
        table = {"smoke": SMOKE_N_CONTEXT, "cpu": CPU_N_CONTEXT}.get(self.scale,
                                                                      PAPER_N_CONTEXT)
        return table[self.task]

    def method_overrides(self, method: str) -> dict[str, Any]:
        """Model fields of ``method``: the scale's defaults, then ``overrides``."""
        table = {"smoke": SMOKE_METHOD, "cpu": CPU_METHOD}.get(self.scale, {})
        out = dict(table.get(method, {}).get("overrides", {}))
        out.update(dict(dict(self.overrides).get(method, ())))
        return out

    def train_config(self, method: str, seed: int) -> TrainConfig:
        """The ``TrainConfig`` of one run.

        ``steps`` overrides every method's steps except where the scale fixes a method's own
        (smoke and CPU iMAML)."""
        if self.scale == "paper":
            t = dict(PAPER_TRAINING[self.task])
            t.update(PAPER_METHOD.get(method, {}).get("train", {}))
            own = {}
        elif self.scale == "cpu":
            t = dict(CPU_TRAINING[self.task])
            own = CPU_METHOD.get(method, {}).get(
                "train_bodies" if self.task in BODIES else "train", {})
            t.update(own)
        else:
            t = dict(SMOKE_TRAINING)
            own = SMOKE_METHOD.get(method, {}).get("train", {})
            t.update(own)
        decay = ({"lr_decay_gamma": 0.1, "lr_decay_step": t.pop("lr_decay_step")}
                 if "lr_decay_step" in t else {})
        if self.steps is not None and "steps" not in own:
            t["steps"] = self.steps
            if decay and decay["lr_decay_step"] >= self.steps:
                decay = {"lr_decay_gamma": 0.1, "lr_decay_step": max(1, self.steps // 2)}
        return TrainConfig(lr=METHOD_LR.get(method, 1e-3), n_context=self.context_size,
                           seed=seed, device=self.device, **t, **decay)

    def to_json(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


def library_versions() -> dict[str, str]:
    """Versions recorded in every results file (iida_lite, python, torch, mujoco, numpy)."""
    import mujoco
    import torch

    from iida_lite import __version__

    return {"iida_lite": __version__, "python": platform.python_version(),
            "torch": torch.__version__, "mujoco": mujoco.__version__, "numpy": np.__version__}


def read_json_file(path: str | Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """Read a JSON file of ``format == fmt`` and ``version``; clear errors for a missing,
    damaged or foreign file (``what`` names the kind in messages)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no {what} file at {path}")
    try:
        res = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON (damaged {what} file?): {err}") from err
    if not isinstance(res, dict) or res.get("format") != fmt or res.get("version") != version:
        raise ValueError(f"{path} is not an iida-lite {what} file of version {version}")
    return res


def load_results(path: str | Path) -> dict[str, Any]:
    """Read a results file; refuses files of another format or version."""
    return read_json_file(path, RESULTS_FORMAT, RESULTS_VERSION, "results")


def write_json(path: Path, res: dict[str, Any]) -> None:
    """Write ``res`` to ``path`` atomically (temporary file, then rename): never half a file."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(res, indent=1) + "\n")
    os.replace(tmp, path)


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
    from iida_lite.experiment import train_method
    from iida_lite.training import evaluate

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
            test_mse = evaluate(out.model, data["test"], config.context_size, seed=1000 + seed)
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


#: Config fields that may differ between a results file and a run that extends it.
EXTENSIBLE: tuple[str, ...] = ("methods", "seeds")


def _same_settings(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """True when two experiment configs differ at most in their methods and seeds."""
    def strip(c: dict[str, Any]) -> dict[str, Any]:
        c = {"edits": "mjspec", **c}  # files written before the field existed
        return {k: v for k, v in c.items() if k not in EXTENSIBLE}
    return strip(old) == strip(new)


def task_datasets(task: str, scale: str, seed: int, progress: bool,
                  edits: str = "mjspec") -> dict[str, Any]:
    """``{split: ContextDataset}`` of a single-step task or a relabelled multi-step body at
    ``scale`` (single-step tasks use the paper's data at the CPU scale); ``edits`` as in
    ``ExperimentConfig``."""
    if task in BODIES:
        from iida_lite.multistep_data import MultiStepConfig, build_multistep

        cfg = MultiStepConfig.for_scale(task, scale, seed).with_edits(edits)
        return build_multistep(cfg, progress=progress)
    from iida_lite.datasets import DatasetConfig, build_datasets

    return build_datasets(DatasetConfig.for_mode(task, scale == "smoke", seed),
                          progress=progress)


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


def shipped_results(pattern: str = "table1-*.json",
                    tasks: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The results files shipped in ``data/results/`` whose names match ``pattern``, merged into
    blocks (``merge_results``), keeping the blocks of ``tasks`` (None: all)."""
    from iida_lite.paths import DATA_DIR

    files = sorted((DATA_DIR / "results").glob(pattern))
    blocks = merge_results([load_results(p) for p in files])
    return [b for b in blocks if tasks is None or b["config"]["task"] in tasks]


def plot_table(ax: Any, res: dict[str, Any], show_paper: bool = True) -> None:
    """Bar chart of one task's results: mean test MSE over seeds with std error bars (one fixed
    colour per method), in the paper's scale; the paper's means as black diamonds."""
    from iida_lite.style import method_color, method_label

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
    ax.set(ylabel=f"test MSE (×{scale:.0e})",
           title=f"{task} ({res['config']['scale']} scale, {n_seeds} seed(s))")
    ax.legend(fontsize=8)
