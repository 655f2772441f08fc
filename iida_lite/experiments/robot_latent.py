"""The latent on robot objects (paper Fig. 5 and the appendix's t-SNE figure).

On the Table I robot models (``table1 --task robot_slide``: the same settings give the same
cache entries, nothing is retrained after a Table I run):

* **Self-consistency against context size.** For every test object, its slides are subsampled
  20 times with ``N`` points each; each latent's nearest other latent should belong to the same
  object (``analysis.self_consistency``; chance: about 1 / 10 with ten objects). Its floor is
  the same score of a randomly initialised encoder of each seed (``random_init_like`` of the
  first encoder): subsets of one object's few slides overlap, so even an untrained encoder
  finds some neighbours, and only the margin above the floor is identification.
* **t-SNE of test latents** (the transformer encoder of the first seed at the training size,
  ``N = 4``), with each latent's object and surface (table, cloth, foam), and of the *training*
  latents, coloured by whether the object slid on cloth (the appendix's figure).

``run_robot_latent(...)`` writes one JSON file (``data/results/robot-latent-cpu.json``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.analysis.latent import (
    chance_level,
    collect_latents,
    embed,
    random_init_like,
    self_consistency,
)
from iida_lite.experiments import paper
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.robot.catalogue import task_spec
from iida_lite.robot.dataset import task_datasets
from iida_lite.style import method_color, method_label
from iida_lite.train.cached import train_method

ROBOT_LATENT_FORMAT = "iida-lite-robot-latent"
ROBOT_LATENT_VERSION = 1
ROBOT_LATENT_FILE = ResultsKind(ROBOT_LATENT_FORMAT, ROBOT_LATENT_VERSION, "robot latent study")
"""The robot latent study file kind (``results_file``): header, blocks, locked writes."""
load_robot_latent = ROBOT_LATENT_FILE.load


@dataclass(frozen=True)
class RobotLatentConfig:
    """Settings of the robot latent study (see the module docstring)."""

    encoders: tuple[str, ...] = paper.IIDA
    seeds: tuple[int, ...] = (0, 1, 2)
    scale: str = "cpu"
    sizes: tuple[int, ...] = (1, 2, 4, 8, 12)
    n_sets: int = 20
    tsne_encoder: str = "iida-transformer"
    steps: int | None = None
    device: str = "auto"

    def __post_init__(self) -> None:
        for name in ("encoders", "seeds", "sizes"):
            object.__setattr__(self, name, tuple(dict.fromkeys(getattr(self, name))))
        self.experiment()
        if self.tsne_encoder not in self.encoders:
            raise ValueError(f"tsne_encoder {self.tsne_encoder!r} is not among the encoders "
                             f"{list(self.encoders)}")
        # the shipped log's 20 slides per object, fewer where the task says (tupperware_8oz)
        fewest = min((n for _, n in task_spec().slide_counts), default=20)
        if any(n < 1 or n >= fewest for n in self.sizes):
            raise ValueError(f"sizes must lie in [1, {fewest - 1}] (the task's fewest slides of "
                             f"one object: {fewest}); got {list(self.sizes)}")

    def experiment(self) -> ExperimentConfig:
        return ExperimentConfig(task="robot_slide", methods=self.encoders, seeds=self.seeds,
                                scale=self.scale, steps=self.steps, device=self.device)

    def to_json(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def run_robot_latent(config: RobotLatentConfig, path: str | Path | None = None,
                     progress: bool = True, command: str | None = None,
                     run: RunSettings | None = None) -> dict[str, Any]:
    """Self-consistency of every encoder and seed at every size, and the t-SNE maps (``run``:
    the run settings of its models, ``train_method``).

    Returns ``{"sc": {encoder: [[score per size] per seed]}, "sc_floor": {encoder: [[score per
    size] per seed]} (a random-init copy of the first encoder), "chance", "sizes", "tsne":
    {"test": {"xy", "object", "surface"}, "train": {"xy", "object", "surface"}}, ...}``."""
    if path is not None:
        path = Path(path)
        check_writable(path.parent, "results")
    t0 = time.perf_counter()
    exp = config.experiment()
    data = task_datasets("robot_slide", config.scale, 0, progress)
    test, train = data["test"], data["train"]
    sc: dict[str, list[list[float]]] = {}
    floor: dict[str, list[list[float]]] = {}
    tsne: dict[str, Any] = {}
    chance = None
    for enc in config.encoders:
        for seed in config.seeds:
            cfg = exp.train_config(enc, seed).replace(progress=progress)
            model = train_method(enc, train, data["val"], cfg, seed,
                                 exp.method_overrides(enc), run=run).model
            row = []
            for n in config.sizes:
                z, labels = collect_latents(model, test, n, config.n_sets, seed=seed)
                row.append(float(self_consistency(z, labels)))
                chance = float(chance_level(labels))
            sc.setdefault(enc, []).append(row)
            if enc == config.encoders[0]:
                untrained = random_init_like(model, train, seed=seed)
                floor.setdefault(enc, []).append([
                    float(self_consistency(*collect_latents(untrained, test, n, config.n_sets,
                                                            seed=seed)))
                    for n in config.sizes])
            if enc == config.tsne_encoder and seed == config.seeds[0]:
                for split, d in (("test", test), ("train", train)):
                    z, labels = collect_latents(model, d, exp.context_size, config.n_sets,
                                                seed=seed)
                    names, surfaces = d.meta["object_names"], d.meta["surfaces"]
                    tsne[split] = {"xy": embed(z, "tsne", seed=seed).tolist(),
                                   "object": [names[i] for i in labels],
                                   "surface": [surfaces[i] for i in labels]}
    res = {**ROBOT_LATENT_FILE.new(command, config.to_json()),
           "sizes": list(config.sizes), "sc": sc, "sc_floor": floor, "chance": chance,
           "tsne": tsne,
           "wall_time_s": round(time.perf_counter() - t0, 1)}
    if path is not None:
        ROBOT_LATENT_FILE.save(path, res)
    return res


def plot_robot_latent(res: dict[str, Any], axes: Any = None) -> Any:
    """Three panels: self-consistency against N (mean over seeds, bars: min-max), the test
    latents' t-SNE by object, the training latents' t-SNE by surface (cloth or not)."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    for enc, rows in res["sc"].items():
        a = np.asarray(rows)
        mean = a.mean(axis=0)
        ax.errorbar(res["sizes"], mean, yerr=[mean - a.min(0), a.max(0) - mean], marker="o",
                    capsize=3, color=method_color(enc), label=method_label(enc))
    for enc, rows in res.get("sc_floor", {}).items():  # files before the floor lack it
        ax.plot(res["sizes"], np.asarray(rows).mean(axis=0), "k:", marker="x",
                label=f"random-init {method_label(enc)} (overlap)")
    if res["chance"] is not None:
        ax.axhline(res["chance"], color="0.5", ls=":", label="chance")
    ax.set(xscale="log", xlabel="context points N (trained with 4)",
           ylabel="self-consistency", title="test objects (Fig. 5)", ylim=(0, 1.02))
    ax.set_xticks(res["sizes"], [str(n) for n in res["sizes"]])
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2,
              frameon=False)  # under the axes: the chance line runs along the bottom
    for ax, split, key, title in ((axes[1], "test", "object", "test latents by object"),
                                  (axes[2], "train", "surface", "training latents by surface")):
        part = res["tsne"].get(split)
        if not part:
            ax.set_axis_off()
            continue
        xy = np.asarray(part["xy"])
        groups = list(dict.fromkeys(part[key]))
        cmap = plt.get_cmap("tab10" if len(groups) <= 10 else "tab20")
        for k, g in enumerate(groups):
            m = np.array([v == g for v in part[key]])
            ax.scatter(*xy[m].T, s=10, color=cmap(k % cmap.N), label=g.replace("_", " "))
        ax.set(title=title, xticks=[], yticks=[], xlabel="t-SNE 1", ylabel="t-SNE 2")
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    return axes
