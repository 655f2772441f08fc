"""Building the single-step context datasets from simulation, with a cache.

``DatasetConfig`` says how many environments of each split and how many actions per environment
to simulate; ``build_datasets(config)`` draws the environment parameters from the ribbon split,
the initial states and actions from the task's data-collection distribution, simulates every
(environment, action) pair in one batched call per split, and returns a ``ContextDataset`` per
split. Each split is saved to the cache as soon as it is simulated, keyed by the configuration, so
running a notebook twice simulates once, and a crash never loses a finished split.

Paper scale (appendix): Slide Puck 1000 train environments x 10 actions, 100 val and 100 test
x 10; Push Box 100 train x 2000 actions, 20 val and 20 test x 100.
"""

from __future__ import annotations

import hashlib
import json
import time
import zlib
from dataclasses import asdict, dataclass, replace

import numpy as np

from iida_lite import __version__
from iida_lite.checks import UnknownNameError
from iida_lite.data.context import FORMAT_VERSION, ContextDataset, load_or_build
from iida_lite.data.ribbons import SPLITS, make_ribbon_split, split_index
from iida_lite.envs import get_task
from iida_lite.paths import cache_dir

#: (envs, actions per env) per split at paper scale.
PAPER_SIZES: dict[str, dict[str, tuple[int, int]]] = {
    "slide_puck": {"train": (1000, 10), "val": (100, 10), "test": (100, 10)},
    "push_box": {"train": (100, 2000), "val": (20, 100), "test": (20, 100)},
}
#: Load-mode sizes (a reader's default, who sees shipped models and needs no paper-scale
#: training set): the paper's, but Push Box's training split simulates 50 of the paper's 2000
#: actions in each of its 100 environments (the same environments: their parameters come from
#: their own generator): 27 s measured on 2 cores (busy) instead of about 12 min (estimated
#: from 3.6 ms per push, measured on 2 000 pushes).
LOAD_SIZES: dict[str, dict[str, tuple[int, int]]] = {
    "slide_puck": PAPER_SIZES["slide_puck"],
    "push_box": {**PAPER_SIZES["push_box"], "train": (100, 50)},
}
#: Smoke-mode sizes: small enough for a notebook to build its data in seconds.
SMOKE_SIZES: dict[str, dict[str, tuple[int, int]]] = {
    "slide_puck": {"train": (200, 10), "val": (30, 10), "test": (30, 10)},
    "push_box": {"train": (20, 60), "val": (8, 20), "test": (8, 20)},
}


@dataclass(frozen=True)
class DatasetConfig:
    """What to simulate for one single-step task.

    Attributes:
        task: task name (``"slide_puck"`` or ``"push_box"``).
        sizes: ``((split, n_envs, n_actions), ...)`` for the splits to build.
        seed: data seed: the ribbon split, parameters, states and actions all derive from it
            (the paper generates data on 3 seeds).
        n_ribbons: stripes per parameter (paper: 30).
        train_fraction: share of stripes for training (paper: 0.8).
    """

    task: str = "slide_puck"
    sizes: tuple[tuple[str, int, int], ...] = ()
    seed: int = 0
    n_ribbons: int = 30
    train_fraction: float = 0.8

    def __post_init__(self) -> None:
        get_task(self.task)  # unknown names fail here, naming the allowed ones
        for split, n_envs, n_actions in self.sizes:
            split_index(split)
            if n_envs < 1 or n_actions < 1:
                raise ValueError(f"split {split!r}: need >= 1 environment and >= 1 action, got "
                                 f"{n_envs} x {n_actions}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @classmethod
    def paper(cls, task: str, seed: int = 0) -> DatasetConfig:
        """The paper's sizes for ``task``."""
        return cls(task, _sizes(PAPER_SIZES, task), seed)

    @classmethod
    def smoke(cls, task: str, seed: int = 0) -> DatasetConfig:
        """Small sizes for smoke mode."""
        return cls(task, _sizes(SMOKE_SIZES, task), seed)

    @classmethod
    def for_mode(cls, task: str, smoke: bool, seed: int = 0) -> DatasetConfig:
        return cls.smoke(task, seed) if smoke else cls.paper(task, seed)

    @classmethod
    def for_run_mode(cls, task: str, mode: str, seed: int = 0) -> DatasetConfig:
        """The sizes a notebook simulates in run mode ``mode`` (``"smoke"``, ``"load"``,
        ``"full"``): ``SMOKE_SIZES``, ``LOAD_SIZES`` or the paper's."""
        tables = {"smoke": SMOKE_SIZES, "load": LOAD_SIZES, "full": PAPER_SIZES}
        if mode not in tables:
            raise ValueError(f"unknown run mode {mode!r}; allowed: {list(tables)}")
        return cls(task, _sizes(tables[mode], task), seed)

    def with_seed(self, seed: int) -> DatasetConfig:
        return replace(self, seed=seed)

    def recipe(self, split: str) -> dict:
        """What makes one split, as plain values: the task and its simulation version
        (``SingleStepTask.version``), its parameter space (``ParameterSpace.digest``: names,
        units, ranges), the split, its size, the seed and the ribbon split. A
        split's content is a function of these alone (each split draws from its own seed), so
        a configuration that builds only the test split gives the test split the same recipe.
        Shipped checkpoints are found by the recipes of their training and validation data
        (``train.cached.shipped_recipe``), not by the bytes a simulator build produced."""
        sizes = {name: (n_envs, n_actions) for name, n_envs, n_actions in self.sizes}
        if split not in sizes:
            raise UnknownNameError(f"split {split!r} is not in this configuration "
                                   f"({sorted(sizes)})")
        task = get_task(self.task)
        return {"kind": "single_step", "task": self.task, "task_version": task.version,
                "space": task.space.digest(), "split": split, "n_envs": sizes[split][0],
                "n_actions": sizes[split][1], "seed": self.seed, "n_ribbons": self.n_ribbons,
                "train_fraction": self.train_fraction}

    def key(self, split: str) -> str:
        """Cache key of one split (changes with anything that changes its content)."""
        blob = json.dumps({"cfg": asdict(self), "split": split, "format": FORMAT_VERSION,
                           "version": __version__}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _sizes(table: dict, task: str) -> tuple[tuple[str, int, int], ...]:
    if task not in table:
        raise UnknownNameError(f"no dataset sizes for task {task!r}; single-step tasks: "
                               f"{sorted(table)}")
    return tuple((s, *table[task][s]) for s in SPLITS)


def _rngs(config: DatasetConfig, split: str) -> list[np.random.Generator]:
    """Three independent generators (params, states, actions) for one split."""
    root = np.random.SeedSequence([config.seed, zlib.crc32(config.task.encode()),
                                   split_index(split)])
    return [np.random.default_rng(s) for s in root.spawn(3)]


def simulate_split(config: DatasetConfig, split: str, n_envs: int, n_actions: int,
                   progress: bool = False, nthread: int | None = None) -> ContextDataset:
    """Simulate one split: ``n_envs`` environments from the split's ribbons, ``n_actions`` each."""
    task = get_task(config.task)
    ribbons = make_ribbon_split(task.space, seed=config.seed, n_ribbons=config.n_ribbons,
                                train_fraction=config.train_fraction)
    rng_p, rng_s, rng_a = _rngs(config, split)
    params = ribbons.sample(split, n_envs, rng_p)
    states = task.sample_states(n_envs * n_actions, rng_s)
    actions = task.sample_actions(states, rng_a)
    start = time.perf_counter()
    result = task.simulate(params, states.reshape(n_envs, n_actions, -1),
                           actions.reshape(n_envs, n_actions, -1), nthread=nthread,
                           progress=progress)
    seconds = time.perf_counter() - start
    env_ids = np.repeat(np.arange(n_envs), n_actions)
    return ContextDataset.from_arrays(
        states, actions, result.next_states.reshape(n_envs * n_actions, -1), env_ids,
        params=params, param_names=task.space.names, family=config.task, split=split,
        seed=config.seed, state_names=list(task.state_names),
        action_names=list(task.action_names), status=result.status.reshape(-1).tolist(),
        duration_s=np.round(result.duration_s.reshape(-1), 6).tolist(),
        sim_seconds=round(seconds, 3), config=asdict(config))


def build_datasets(config: DatasetConfig, progress: bool = True, cache: bool = True,
                   nthread: int | None = None) -> dict[str, ContextDataset]:
    """Build (or load from the cache) every split of ``config``; returns ``{split: dataset}``."""
    out = {}
    for split, n_envs, n_actions in config.sizes:
        path = cache_dir() / "datasets" / f"{config.task}-{split}-{config.key(split)}.npz"

        def build(split=split, n_envs=n_envs, n_actions=n_actions) -> ContextDataset:
            if progress:
                print(f"simulating {config.task} {split}: {n_envs} environments x "
                      f"{n_actions} actions")
            return simulate_split(config, split, n_envs, n_actions, progress, nthread)

        identity = {"family": config.task, "split": split, "seed": config.seed,
                    "config": asdict(config)}
        out[split] = load_or_build(path, build, cache, f"{config.task} {split} split",
                                   config.recipe(split), identity)
    return out
