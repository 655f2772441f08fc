"""The full-mode latent study behind notebook 09 (paper §V-C, §V-D), run from the command line.

    python -m iida_lite latent --task slide_puck --scale paper --steps 10000 --seeds 0 1 2

For every seed it takes the Table I models of the three IIDA encoders (the very models the runner
trained, loaded from the model cache when present: same method, configuration, seed and data),
trains the same encoders once more with a *variable* context size, and measures on the seed's
test environments

* the context-size sweep: test MSE at ``N = 0, 1, 2, 4, 8, 16, 32`` (``latent.context_size_sweep``);
* latent self-consistency against ``N`` (``latent.self_consistency``; 10 environments x 20
  subsets, as the paper), the chance level and a randomly initialised encoder's score (the
  subset-overlap floor);
* the linear probe ``z -> e`` (R^2 per parameter on held-out training environments) with its
  random-init floor, also for the *contact* frictions (the mean of the two frictions a contact
  uses, which is what the dynamics see);

and, once (first seed), the train-N x test-N grid of one encoder. Results are appended to a JSON
file after every seed (an interrupted study resumes); ``plot_study`` draws its figures.

The test sets: a query needs ``N`` *other* transitions of its environment, so when the task's
test split has too few per environment for the largest ``N`` (Slide Puck: 10), a wider test set
of the same ribbons is simulated with ``wide_per_env`` transitions per environment.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from iida_lite.analysis.latent import DEFAULT_SIZES, context_size_sweep
from iida_lite.checks import UnknownNameError
from iida_lite.data.context import ContextDataset
from iida_lite.experiments.results_file import ResultsKind

if TYPE_CHECKING:

    from iida_lite.train.loop import TrainConfig
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

from iida_lite.analysis import latent
from iida_lite.analysis.latent_plots import plot_sweep
from iida_lite.data.single_step import DatasetConfig, build_datasets
from iida_lite.envs.registry import SINGLE_STEP_TASKS
from iida_lite.experiments import paper
from iida_lite.experiments.scales import SCALES, ExperimentConfig
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.robot.dataset import task_datasets
from iida_lite.style import method_label, panel_grid, short_label, variant_color
from iida_lite.train.cached import train_method


def train_test_grid(method: str, datasets: Mapping[str, ContextDataset], config: TrainConfig,
                    train_sizes: Sequence[int | tuple[int, int]] = (1, 2, 4, 8),
                    test_sizes: Sequence[int] = DEFAULT_SIZES, seed: int = 0,
                    test: ContextDataset | None = None, run: RunSettings | None = None
                    ) -> np.ndarray:
    """Train ``method`` once per training context size, test each model at every test size.

    Args:
        method: registry name (``"iida-mean"``...).
        datasets: ``{"train", "val", "test"}`` of one task.
        config: base ``TrainConfig``; each row uses ``config.replace(n_context=N)``, or for a
            ``(low, high)`` entry variable-N training (``variable_n=True``) on that range.
        train_sizes: training ``N`` per row (int, or a ``(low, high)`` range).
        test_sizes: testing ``N`` per column.
        seed: training seed (models come from ``experiment.train_method``, so they are cached).
        test: dataset to test on (default ``datasets["test"]``; a wider one allows larger N).
        run: the run settings (``train.cached.train_method``).

    Returns:
        ``(len(train_sizes), len(test_sizes))`` test MSE; NaN where the test set cannot provide
        that ``N`` (with a warning).
    """
    test = datasets["test"] if test is None else test
    grid = np.full((len(train_sizes), len(test_sizes)), np.nan)
    for i, n_train in enumerate(train_sizes):
        if isinstance(n_train, tuple | list):
            cfg = config.replace(variable_n=True, n_context_range=tuple(n_train))
        else:
            cfg = config.replace(n_context=int(n_train), variable_n=False, n_context_range=None)
        model = train_method(method, datasets["train"], datasets["val"], cfg, seed,
                             run=run).model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore" if i else "default")  # warn once, not per row
            sweep = context_size_sweep({method: model}, test, test_sizes, seed)
        for j, n in enumerate(test_sizes):
            if int(n) in sweep.sizes:
                grid[i, j] = sweep[method][sweep.sizes.index(int(n))]
    return grid

STUDY_FORMAT = "iida-lite-latent-study"
STUDY_VERSION = 1
STUDY_FILE = ResultsKind(STUDY_FORMAT, STUDY_VERSION, "latent study")
"""The latent study file kind (``results_file``): header, blocks, locked writes."""
load_study = STUDY_FILE.load
#: Derived probe targets: the friction a contact actually uses is the mean of its two geoms'.
CONTACT_FRICTIONS: dict[str, dict[str, tuple[str, str]]] = {
    "slide_puck": {"contact_friction": ("floor_friction", "puck_friction")},
    "push_box": {"box_floor_friction": ("box_friction", "floor_friction"),
                 "pusher_box_friction": ("pusher_friction", "box_friction")},
}


@dataclass(frozen=True)
class LatentStudyConfig:
    """What the latent study runs.

    Attributes:
        task: single-step task (``"slide_puck"``, ``"push_box"``).
        scale: ``"smoke"`` or ``"paper"`` (data sizes and training as ``runner.ExperimentConfig``).
        seeds: data and training seeds.
        steps: training steps override (None: the scale's default), as for ``table1``.
        encoders: IIDA encoders analysed (registry names).
        variable_n: encoders also trained with variable ``N ~ U{0..n_context+1}``.
        sizes: context sizes of the MSE sweep.
        sc_sizes: context sizes of the self-consistency curve.
        sc_envs: test environments of the self-consistency test (paper: 10).
        n_sets: context subsets per environment (paper: 20).
        grid_method: encoder of the train-N x test-N grid (first seed only); "" skips it.
        grid_train_sizes: its training sizes; a ``(low, high)`` pair is variable-N training.
        wide_per_env: transitions per test environment when a wider test set is needed.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
    """

    task: str = "slide_puck"
    scale: str = "paper"
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int | None = None
    encoders: tuple[str, ...] = paper.IIDA
    variable_n: tuple[str, ...] = paper.IIDA
    sizes: tuple[int, ...] = latent.DEFAULT_SIZES
    sc_sizes: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
    sc_envs: int = 10
    n_sets: int = 20
    grid_method: str = "iida-mean"
    grid_train_sizes: tuple[int | tuple[int, int], ...] = (1, 2, 4, 8, (0, 9))
    wide_per_env: int = 40
    device: str = "auto"

    def __post_init__(self) -> None:
        if self.task not in SINGLE_STEP_TASKS:
            raise UnknownNameError(f"the latent study runs on single-step tasks; got "
                                   f"{self.task!r}, allowed: {list(SINGLE_STEP_TASKS)}")
        if self.scale not in SCALES:
            raise ValueError(f"unknown scale {self.scale!r}; allowed: {list(SCALES)}")
        bad = [m for m in (*self.encoders, *self.variable_n) if m not in paper.IIDA]
        if bad:
            raise UnknownNameError(f"not IIDA encoders: {bad}; allowed: {list(paper.IIDA)}")
        if self.grid_method and self.grid_method not in paper.IIDA:
            raise UnknownNameError(f"grid_method {self.grid_method!r} is not one of "
                                   f"{list(paper.IIDA)}")
        if not self.seeds or not self.encoders:
            raise ValueError("need at least one seed and one encoder")
        if min(self.sizes) < 0 or min(self.sc_sizes) < 1:
            raise ValueError("sizes must be >= 0 and sc_sizes >= 1")
        needed = max(*self.sizes, *self.sc_sizes) + 1
        if self.wide_per_env < needed:
            raise ValueError(f"wide_per_env must be >= {needed} (largest N plus the query), "
                             f"got {self.wide_per_env}")
        if self.sc_envs < 2 or self.n_sets < 2:
            raise ValueError("self-consistency needs sc_envs >= 2 and n_sets >= 2")
        for name in ("seeds", "encoders", "variable_n", "sizes", "sc_sizes"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "grid_train_sizes", tuple(
            tuple(n) if isinstance(n, list | tuple) else int(n) for n in self.grid_train_sizes))

    def experiment(self):
        """The Table I configuration whose models this study analyses."""
        return ExperimentConfig(task=self.task, methods=self.encoders, seeds=self.seeds,
                                scale=self.scale, steps=self.steps, device=self.device)

    def to_json(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


def variable_name(method: str) -> str:
    """Display key of a variable-N model, e.g. ``"iida-lstm (variable N)"``."""
    return f"{method} (variable N)"


def contact_frictions(task: str, names: list[str]) -> dict[str, Any]:
    """``{derived name: f(params (E, dp)) -> (E,)}``: mean of each contact's two frictions."""
    out = {}
    for derived, (a, b) in CONTACT_FRICTIONS.get(task, {}).items():
        if a not in names or b not in names:
            continue
        ia, ib = names.index(a), names.index(b)
        out[derived] = (lambda p, ia=ia, ib=ib: 0.5 * (p[:, ia] + p[:, ib]))
    return out


def wide_test_set(config: LatentStudyConfig, seed: int, test: ContextDataset,
             progress: bool = False) -> ContextDataset:
    """``test`` if every environment has enough transitions for the largest ``N``; otherwise a
    wider test set of the same ribbons (``wide_per_env`` per environment, same environments
    count)."""
    needed = max(*config.sizes, *config.sc_sizes) + 1
    if int(test.env_counts().min()) >= needed:
        return test
    wide = DatasetConfig(config.task, (("test", test.n_envs, config.wide_per_env),), seed=seed)
    return build_datasets(wide, progress=progress)["test"]


def _models(config: LatentStudyConfig, data: dict[str, ContextDataset], seed: int,
            run: RunSettings | None = None) -> dict[str, Any]:
    """The fixed-N Table I models and the variable-N ones, ``{name: model}``."""
    exp = config.experiment()
    n = exp.context_size
    models = {}
    for method in config.encoders:
        cfg = exp.train_config(method, seed, data["val"])
        models[method] = train_method(method, data["train"], data["val"], cfg, seed,
                                      run=run).model
    for method in config.variable_n:
        cfg = exp.train_config(method, seed, data["val"]).replace(variable_n=True,
                                                                  n_context_range=(0, n + 1))
        models[variable_name(method)] = train_method(method, data["train"], data["val"], cfg,
                                                     seed, run=run).model
    return models


def analyse_seed(config: LatentStudyConfig, seed: int, progress: bool = False,
                 run: RunSettings | None = None) -> dict[str, Any]:
    """Every per-seed analysis of the module docstring; a JSON-ready dict."""
    t0 = time.perf_counter()
    data = task_datasets(config.task, config.scale, seed, progress)
    test = wide_test_set(config, seed, data["test"], progress)
    models = _models(config, data, seed, run)
    sweep = latent.context_size_sweep(models, test, config.sizes, seed=seed)
    envs = range(min(config.sc_envs, test.n_envs))
    floor_model = latent.random_init_like(models[config.encoders[0]], data["train"])
    sc: dict[str, list[float]] = {}
    for name, model in {**models, "random-init": floor_model}.items():
        sc[name] = [latent.self_consistency(*latent.collect_latents(
            model, test, n, config.n_sets, envs, seed=seed)) for n in config.sc_sizes]
    _, labels = latent.collect_latents(floor_model, test, 1, config.n_sets, envs, seed=seed)
    extra = contact_frictions(config.task, list(data["train"].param_names))
    n_probe = config.experiment().context_size
    probe, probe_floor = {}, {}
    for name in config.encoders:
        probe[name] = latent.probe_encoder(models[name], data["train"], n_context=n_probe,
                                           extra=extra, seed=seed)
        fresh = latent.random_init_like(models[name], data["train"])
        probe_floor[name] = latent.probe_encoder(fresh, data["train"], n_context=n_probe,
                                                 extra=extra, seed=seed)
    return {"seed": seed, "test_set": {"n_envs": test.n_envs,
                                       "per_env": int(test.env_counts().min())},
            "sweep": {"sizes": list(sweep.sizes),
                      "mse": {k: v.tolist() for k, v in sweep.items()}},
            "self_consistency": {"sizes": list(config.sc_sizes), "scores": sc,
                                 "chance": latent.chance_level(labels)},
            "probe": probe, "probe_floor": probe_floor,
            "wall_time_s": round(time.perf_counter() - t0, 1)}


def grid(config: LatentStudyConfig, seed: int, progress: bool = False,
         run: RunSettings | None = None) -> dict[str, Any]:
    """The train-N x test-N grid of ``config.grid_method`` on one seed."""
    t0 = time.perf_counter()
    data = task_datasets(config.task, config.scale, seed, progress)
    test = wide_test_set(config, seed, data["test"], progress)
    base = config.experiment().train_config(config.grid_method, seed, data["val"])
    mse = train_test_grid(config.grid_method, data, base, config.grid_train_sizes,
                                 config.sizes, seed=seed, test=test, run=run)
    return {"method": config.grid_method, "seed": seed,
            "train_sizes": [list(n) if isinstance(n, tuple) else n
                            for n in config.grid_train_sizes],
            "test_sizes": list(config.sizes),
            "mse": [[None if np.isnan(v) else float(v) for v in row] for row in mse],
            "wall_time_s": round(time.perf_counter() - t0, 1)}


def run_study(config: LatentStudyConfig, path: str | Path, resume: bool = True,
              progress: bool = True, command: str | None = None,
              run: RunSettings | None = None) -> dict[str, Any]:
    """Run (or resume) the study, writing ``path`` after every seed and after the grid;
    ``run``: the run settings its models are obtained with (``train_method``)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder; the study file needs a file name")
    check_writable(path.parent, "results")
    if resume and path.exists():
        res = load_study(path)
        if res["config"] != config.to_json():
            raise ValueError(f"{path} holds a study of another configuration; use another "
                             f"path or resume=False")
    else:
        res = {**STUDY_FILE.new(command, config.to_json()),
               "n_context": config.experiment().context_size, "seeds": {}, "grid": None}
    grid_seed = config.seeds[0]  # the grid is always the first seed's, resumed or not
    for seed in config.seeds:
        if str(seed) not in res["seeds"]:
            res["seeds"][str(seed)] = analyse_seed(config, seed, progress, run)
            STUDY_FILE.save(path, res)
            if progress:
                print(f"latent study {config.task} seed {seed}: "
                      f"{res['seeds'][str(seed)]['wall_time_s']:.0f} s")
        if config.grid_method and res["grid"] is None and seed == grid_seed:
            res["grid"] = grid(config, seed, progress, run)
            STUDY_FILE.save(path, res)
    return res


def summary(res: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    """Per-seed arrays stacked: ``{"sweep": {name: (seeds, sizes)}, "sc": {...},
    "probe": {name: {param: (seeds,)}}, "probe_floor": ...}``."""
    seeds = list(res["seeds"].values())
    out: dict[str, Any] = {"sweep": {}, "sc": {}, "probe": {}, "probe_floor": {}}
    for name in seeds[0]["sweep"]["mse"]:
        out["sweep"][name] = np.array([s["sweep"]["mse"][name] for s in seeds])
    for name in seeds[0]["self_consistency"]["scores"]:
        out["sc"][name] = np.array([s["self_consistency"]["scores"][name] for s in seeds])
    for key in ("probe", "probe_floor"):
        for enc in seeds[0][key]:
            out[key][enc] = {p: np.array([s[key][enc][p] for s in seeds])
                             for p in seeds[0][key][enc]}
    return out


def render_study(res: dict[str, Any]) -> str:
    """The study as text: sweep (with the paper's robot sweep for shape), self-consistency,
    probe and grid, mean ± std over seeds (the mean alone for one seed: a std over one seed is
    no spread, and "±0.00" would read as a measured zero)."""
    cfg = res["config"]
    one = len(res["seeds"]) == 1

    def pm(m: float, d: float) -> str:
        return f"{m:.2f}" if one else f"{m:.2f}±{d:.2f}"

    first = next(iter(res["seeds"].values()))
    s = summary(res)
    scale = paper.TABLE_I_SCALE[cfg["task"]]
    sizes, sc_sizes = first["sweep"]["sizes"], first["self_consistency"]["sizes"]
    n_train = res.get("n_context", 8)
    # Tables are transposed (one row per N, one column per model) to stay under ~100
    # characters: JupyterLab wraps a wider output line anywhere, mid-number.
    lines = [f"latent study: {cfg['task']}, {cfg['scale']} scale, steps={cfg['steps']}, "
             f"seeds {sorted(int(k) for k in res['seeds'])},",
             f"  test set {first['test_set']['n_envs']} envs x {first['test_set']['per_env']}",
             f"test MSE (x{scale:.0e}, {'one seed' if one else 'mean±std over seeds'}) "
             "against test context size N",
             f"  (trained at N={n_train}, or variable N):"]
    lines += _columns("N", sizes, s["sweep"], lambda m, d: pm(m / scale, d / scale))
    lines.append("  paper (robot, trained N=4, x1e-3), N=2/4/8/16:")
    lines += [f"    {method_label(m):<22}" + "/".join(f"{v:.1f}" for v in paper.CONTEXT_SWEEP[m])
              for m in paper.IIDA]
    lines.append(f"self-consistency against N (chance {first['self_consistency']['chance']:.3f}"
                 "; paper: above chance, rising with N):")
    lines += _columns("N", sc_sizes, s["sc"], pm)
    lines.append("linear probe z -> e, R^2 on held-out training environments (random-init "
                 "floor in brackets):")
    params = list(next(iter(s["probe"].values())))
    width = max(len(p) for p in params) + 2
    lines.append(f"  {'parameter':<{width}}" + "".join(f"{_short(e):>21}" for e in s["probe"]))
    for p in params:
        lines.append(f"  {p:<{width}}" + "".join(
            f"{pm(s['probe'][e][p].mean(), s['probe'][e][p].std())} "
            f"({s['probe_floor'][e][p].mean():+.2f})".rjust(21) for e in s["probe"]))
    g = res.get("grid")
    if g:
        lines.append(f"train N x test N grid, {method_label(g['method'])}, seed {g['seed']} "
                     f"(test MSE x{scale:.0e}):")
        lines.append(f"  {'train N':<12}" + "".join(f"{'N=' + str(n):>9}"
                                                    for n in g["test_sizes"]))
        for n, row in zip(g["train_sizes"], g["mse"], strict=True):
            label = f"{n[0]}-{n[1]} var" if isinstance(n, list) else str(n)
            lines.append(f"  {label:<12}" + "".join(
                f"{'n/a' if v is None else f'{v / scale:.2f}':>9}" for v in row))
    return "\n".join(lines)


def study_verdicts(res: dict[str, Any]) -> list[str]:
    """What a study's numbers say, as printed lines (means over its seeds): for every model how
    its error moves from the training size to the largest N and at N = 0
    (``latent.sweep_verdicts``), where each encoder's self-consistency clears chance and the
    random-init floor (``latent.sc_verdicts``), and which parameters the probe decodes above
    its floor (``latent.probe_verdicts``)."""
    first = next(iter(res["seeds"].values()))
    s = summary(res)
    n = len(res["seeds"])
    lines = [f"verdicts ({n} seeds, means over seeds):" if n > 1 else
             f"verdicts (seed {next(iter(res['seeds']))} only):"]
    lines += latent.sweep_verdicts({_short(k): v.mean(0) for k, v in s["sweep"].items()},
                                   first["sweep"]["sizes"], int(res.get("n_context", 8)))
    sc = first["self_consistency"]
    if "random-init" in s["sc"]:
        lines += latent.sc_verdicts({_short(k): v.mean(0) for k, v in s["sc"].items()
                                     if k != "random-init"}, s["sc"]["random-init"].mean(0),
                                    sc["sizes"], sc["chance"])
    mean = {k: {p: float(v.mean()) for p, v in r2.items()} for k, r2 in s["probe"].items()}
    floor = {k: {p: float(v.mean()) for p, v in r2.items()} for k, r2 in s["probe_floor"].items()}
    lines += latent.probe_verdicts({_short(k): v for k, v in mean.items()},
                                   {_short(k): v for k, v in floor.items()})
    return ["  " + line if i else line for i, line in enumerate(lines)]


def _short(name: str) -> str:
    """A model's column header: "average", "LSTM", "LSTM var. N", "random init"."""
    if name == "random-init":
        return "random init"
    base, _, variant = name.partition(" ")
    return f"{short_label(base)} var. N" if variant else short_label(base)


def _columns(key: str, sizes: list[int], table: dict[str, np.ndarray], cell,
             per_block: int = 4) -> list[str]:
    """Rows ``key=n``, one column per model of ``table`` (``{name: (seeds, len(sizes))}``),
    each cell ``cell(mean, std)``; at most ``per_block`` models side by side, further models
    in a block below (under 90 characters wide)."""
    names, out = list(table), []
    for b in range(0, len(names), per_block):
        block = names[b:b + per_block]
        out.append(f"  {key:<6}" + "".join(f"{_short(n):>20}" for n in block))
        for j, n in enumerate(sizes):
            out.append(f"  {n:<6}" + "".join(
                f"{cell(table[m][:, j].mean(), table[m][:, j].std()):>20}" for m in block))
    return out


def _name(name: str, label) -> str:
    if name.endswith(" (variable N)"):
        return label(name[: -len(" (variable N)")]) + " (variable N)"
    return "random-init encoder (floor)" if name == "random-init" else label(name)


def plot_study(res: dict[str, Any], axes: Any = None) -> Any:
    """Three panels: test MSE against N (mean over seeds, bars: min-max range over seeds),
    self-consistency against N (chance dashed, random init dotted), grid heat map. Returns the
    figure."""
    from matplotlib.colors import LogNorm

    cfg, s = res["config"], summary(res)
    first = next(iter(res["seeds"].values()))
    scale = paper.TABLE_I_SCALE[cfg["task"]]
    unit = "m²" if cfg["task"] == "slide_puck" else "state units²"
    own = axes is None
    if own:  # two panels per row: the figure fits a ~1000 px notebook column
        _, axes = panel_grid(3 if res.get("grid") else 2, panel_height=3.8)
    fig = axes[0].figure
    sizes = first["sweep"]["sizes"]
    plot_sweep(axes[0], {k: v.mean(0) for k, v in s["sweep"].items()}, sizes,
                      ylabel=f"test MSE (×{scale:.0e} {unit})", scale=scale,
                      title=f"{cfg['task']}: error against context size")
    for name, arr in s["sweep"].items():  # bars: the range over seeds (log axis: no std)
        mean = arr.mean(0)
        axes[0].errorbar(sizes, mean / scale, [(mean - arr.min(0)) / scale,
                                              (arr.max(0) - mean) / scale],
                         fmt="none", ecolor=variant_color(name), capsize=2, lw=0.8)
    axes[0].set_yscale("log")
    sc_sizes = first["self_consistency"]["sizes"]
    trained = {k: v.mean(0) for k, v in s["sc"].items() if k != "random-init"}
    plot_sweep(axes[1], trained, sc_sizes, ylabel="self-consistency (fraction)",
                      chance=first["self_consistency"]["chance"],
                      title="nearest other latent: same environment?")
    if "random-init" in s["sc"]:
        axes[1].plot(sc_sizes, s["sc"]["random-init"].mean(0), "k:", marker="x",
                     label="random-init encoder (overlap floor)")
        axes[1].legend(fontsize=7)
    axes[1].set_ylim(0, 1.02)
    g = res.get("grid")
    if g:
        arr = np.array([[np.nan if v is None else v for v in row] for row in g["mse"]]) / scale
        im = axes[2].imshow(arr, cmap="viridis_r", aspect="auto", norm=LogNorm())
        mid = np.sqrt(np.nanmin(arr) * np.nanmax(arr))
        for (i, j), v in np.ndenumerate(arr):
            if np.isfinite(v):
                axes[2].text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=7,
                             color="k" if v < mid else "w")
        axes[2].set_xticks(range(len(g["test_sizes"])), [str(n) for n in g["test_sizes"]])
        axes[2].set_yticks(range(len(g["train_sizes"])), [
            f"{n[0]}–{n[1]} (var.)" if isinstance(n, list) else str(n) for n in g["train_sizes"]])
        axes[2].set(xlabel="test context size N (points)",
                    ylabel="training context size N (points)",
                    title=f"{g['method']}: test MSE (×{scale:.0e} {unit}), seed {g['seed']}")
        axes[2].grid(False)
        fig.colorbar(im, ax=axes[2], label=f"test MSE (×{scale:.0e} {unit})")
    elif len(axes) > 2:
        axes[2].set_axis_off()
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    if own and isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
        # one legend below the figure: on the panels it covered the curves
        for ax in axes[:2]:
            if ax.get_legend() is not None:
                ax.get_legend().remove()
        fig.legend(*axes[1].get_legend_handles_labels(), loc="outside lower center", ncols=3,
                   fontsize=8)
    if fig.get_layout_engine() is None:  # the course style uses constrained layout already
        fig.tight_layout()
    return fig
