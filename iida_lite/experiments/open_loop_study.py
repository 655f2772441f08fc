"""iida_lite.experiments.open_loop_study."""

from __future__ import annotations

from iida_lite.analysis.open_loop import open_loop_error
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES
from iida_lite.experiments import paper
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import task_datasets
from iida_lite.io import library_versions, read_json_file
from iida_lite.train.cached import train_method

OPEN_LOOP_FORMAT = "iida-lite-open-loop"
OPEN_LOOP_VERSION = 1


def run_open_loop_study(body: str, scale: str = "cpu", seeds: tuple[int, ...] = (0, 1, 2),
                        methods: tuple[str, ...] | None = None, horizon: int = 20,
                        n_starts: int = 64, steps: int | None = None, device: str = "auto",
                        progress: bool = True, command: str = "") -> dict:
    """Open-loop error curves of every Table I method on one body's test environments.

    The models are those of ``python -m iida_lite table1 --task body --scale scale`` (same
    settings -> the same cache entries, so nothing is retrained after a Table I run; missing
    models are trained). For every seed and method: ``open_loop_error`` on the seed's test split
    with the run's context size, ``n_starts`` starts per test environment.

    Returns ``{"format", "version", "command", "config", "versions", "curves", "wall_time_s"}``
    where ``curves[method]`` is a ``(n_seeds, horizon)`` list of MSEs (original units) after
    ``k = 1..horizon`` chained steps. Bad names and sizes raise before any work.
    """
    import time

    if body not in BODIES:
        raise ValueError(f"open-loop curves need a multi-step body {list(BODIES)}, not {body!r}")
    if horizon < 1 or n_starts < 1:
        raise ValueError(f"horizon and n_starts must be >= 1; got {horizon}, {n_starts}")
    cfg = ExperimentConfig(task=body, methods=tuple(methods or paper.METHODS),
                           seeds=tuple(seeds), scale=scale, steps=steps, device=device)
    t0 = time.perf_counter()
    family = get_body(body)
    curves: dict[str, list[list[float]]] = {m: [] for m in cfg.methods}
    for seed in cfg.seeds:
        data = task_datasets(body, scale, seed, progress)
        for method in cfg.methods:
            out = train_method(method, data["train"], data["val"],
                               cfg.train_config(method, seed).replace(progress=progress), seed,
                               cfg.method_overrides(method))
            err = open_loop_error(out.model, family, data["test"], horizon=horizon,
                                  n_starts=n_starts, n_context=cfg.context_size,
                                  seed=2000 + seed)
            curves[method].append([float(v) for v in err])
    return {"format": OPEN_LOOP_FORMAT, "version": OPEN_LOOP_VERSION, "command": command,
            "config": {**cfg.to_json(), "horizon": horizon, "n_starts": n_starts},
            "versions": library_versions(), "curves": curves,
            "wall_time_s": round(time.perf_counter() - t0, 1)}


def load_open_loop(path) -> dict:
    """A file written by ``python -m iida_lite openloop`` (format and version checked)."""
    return read_json_file(path, OPEN_LOOP_FORMAT, OPEN_LOOP_VERSION, "open-loop study")
