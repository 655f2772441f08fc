"""The open-loop study: k-step error curves of every Table I method on a body's test split,
written to a JSON file after every (seed, method) and resumed from it."""

from __future__ import annotations

import time
from pathlib import Path

from iida_lite.analysis.open_loop import open_loop_error
from iida_lite.checks import is_int
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES
from iida_lite.experiments import paper
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.robot.dataset import task_datasets
from iida_lite.train.cached import train_method

OPEN_LOOP_FORMAT = "iida-lite-open-loop"
OPEN_LOOP_VERSION = 1
OPEN_LOOP_FILE = ResultsKind(OPEN_LOOP_FORMAT, OPEN_LOOP_VERSION, "open-loop study")
"""The open-loop study file kind (``results_file``): header, blocks, locked writes."""
load_open_loop = OPEN_LOOP_FILE.load


def run_open_loop_study(body: str, scale: str = "cpu", seeds: tuple[int, ...] = (0, 1, 2),
                        methods: tuple[str, ...] | None = None, horizon: int = 20,
                        n_starts: int = 64, steps: int | None = None, device: str = "auto",
                        progress: bool = True, command: str = "",
                        path: str | Path | None = None, policy: str = "linear",
                        run: RunSettings | None = None) -> dict:
    """Open-loop error curves of every Table I method on one body's test environments
    (``run``: the run settings of its models, ``train_method``).

    The models are those of ``python -m iida_lite table1 --task body --scale scale`` (same
    settings -> the same cache entries, so nothing is retrained after a Table I run; missing
    models are trained). For every seed and method: ``open_loop_error`` on the seed's test split
    with the run's context size, ``n_starts`` starts per test environment.

    With ``path``, the file is written after every (seed, method) (its finished curves under
    ``partial``) and an interrupted study resumes from it, computing exactly what is missing;
    a file of other settings is refused.

    Returns ``{"format", "version", "command", "config", "versions", "curves", "wall_time_s"}``
    where ``curves[method]`` is a ``(n_seeds, horizon)`` list of MSEs (original units) after
    ``k = 1..horizon`` chained steps. ``policy`` is the behaviour policy of the data, as
    ``table1 --policy`` (``ExperimentConfig.policy``). Bad names and sizes raise before any
    work.
    """
    if body not in BODIES:
        raise ValueError(f"open-loop curves need a multi-step body {list(BODIES)}, not {body!r}")
    if not is_int(horizon) or not is_int(n_starts) or horizon < 1 or n_starts < 1:
        raise ValueError(f"horizon and n_starts must be ints >= 1; got {horizon!r}, "
                         f"{n_starts!r}")
    cfg = ExperimentConfig(task=body, methods=tuple(methods or paper.METHODS),
                           seeds=tuple(seeds), scale=scale, steps=steps, device=device,
                           policy=policy)
    config = {**cfg.to_json(), "horizon": horizon, "n_starts": n_starts}
    if config["policy"] == "linear":  # as the files made before the field existed read
        del config["policy"]
    done: dict[str, list[float]] = {}
    wall = 0.0
    if path is not None:
        path = Path(path)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder; the study file needs a file name")
        check_writable(path.parent, "results")
        if path.exists():
            old = load_open_loop(path)
            if old["config"] != config:
                raise ValueError(f"{path} holds an open-loop study of other settings "
                                 f"({old['config']}); use another path")
            done = dict(old.get("partial", {}))
            for m, rows in old.get("curves", {}).items():  # a finished (or version-1) file
                for s, row in zip(old["config"]["seeds"], rows, strict=False):
                    done.setdefault(f"{s}:{m}", row)
            wall = float(old.get("wall_time_s", 0.0))
    t0 = time.perf_counter()
    family = get_body(body)

    def result(final: bool) -> dict:
        out = OPEN_LOOP_FILE.new(command, config,
                                 wall_time_s=round(wall + time.perf_counter() - t0, 1))
        if final:
            out["curves"] = {m: [done[f"{s}:{m}"] for s in cfg.seeds] for m in cfg.methods}
        else:
            out["partial"] = dict(done)
        return out

    for seed in cfg.seeds:
        todo = [m for m in cfg.methods if f"{seed}:{m}" not in done]
        if not todo:
            continue
        data = task_datasets(body, scale, seed, progress, policy=cfg.policy)
        for method in todo:
            train_cfg = cfg.train_config(method, seed, data["val"]).replace(progress=progress)
            out = train_method(method, data["train"], data["val"], train_cfg, seed,
                               cfg.method_overrides(method), run=run)
            err = open_loop_error(out.model, family, data["test"], horizon=horizon,
                                  n_starts=n_starts, n_context=cfg.context_size,
                                  seed=2000 + seed)
            done[f"{seed}:{method}"] = [float(v) for v in err]
            if path is not None:
                OPEN_LOOP_FILE.save(path, result(final=False))
    res = result(final=True)
    if path is not None:
        OPEN_LOOP_FILE.save(path, res)
    return res


