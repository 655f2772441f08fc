"""Train a method on a task's datasets, evaluate it on test, and cache the trained model.

Notebooks compare methods with ``compare(...)``; each (method, overrides, training config, seed,
dataset) combination is trained once and saved in the cache (``cache_dir()/models``), so a
notebook run twice, or a later notebook that needs the same model, loads it instead of training.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite import __version__
from iida_lite.data.context import ContextDataset
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.registry import make_model
from iida_lite.paths import cache_dir
from iida_lite.train.checkpoints import load_model, save_model
from iida_lite.train.loop import TrainConfig, evaluate, evaluation_seed, fit, resolve_device


@dataclass(frozen=True)
class Trained:
    """A trained model and what we know about its training.

    Attributes:
        method: registry name (``"dr"``, ``"iida-mean"``...).
        seed: training seed (weights and batches).
        model: the model at its best-validation checkpoint, eval mode.
        history: ``step``, ``train_loss``, ``val_mse``, ``time_s`` lists from ``fit``.
        best_val_mse: validation MSE of the kept checkpoint (original units).
        wall_time_s: training wall time (of the run that produced the cached file).
    """

    method: str
    seed: int
    model: DynamicsModel
    history: dict[str, list[float]]
    best_val_mse: float
    wall_time_s: float


def _key(method: str, overrides: Mapping[str, Any], config: TrainConfig, seed: int,
         train: ContextDataset, val: ContextDataset) -> str:
    """Cache key of one trained model: method, overrides, training settings, seed, and the
    training and validation data by content (``ContextDataset.content_hash``), so no two
    different datasets ever share a model, whatever their metadata say."""
    fields = dataclasses.asdict(config)
    fields.pop("progress")  # a progress bar does not change the model
    fields["device"] = str(resolve_device(config.device))
    blob = json.dumps({"m": method, "o": dict(overrides), "c": fields, "s": seed,
                       "d": [train.content_hash(), val.content_hash()], "v": __version__},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cached_model_path(method: str, train: ContextDataset, val: ContextDataset,
                      config: TrainConfig, seed: int = 0,
                      overrides: Mapping[str, Any] | None = None) -> Path:
    """Where ``train_method`` keeps (or will keep) this model in the cache."""
    config = config.replace(seed=seed)
    key = _key(method, dict(overrides or {}), config, seed, train, val)
    return cache_dir() / "models" / f"{method}-{key}.pt"


def train_method(method: str, train: ContextDataset, val: ContextDataset, config: TrainConfig,
                 seed: int = 0, overrides: Mapping[str, Any] | None = None,
                 cache: bool = True) -> Trained:
    """Train ``method`` (weights and batches seeded by ``seed``), or load it from the cache.

    A cache entry that cannot be read (damaged, or from another version) is trained again. A
    cache that cannot be written warns and returns the trained model anyway: training is never
    lost to a full disk or a read-only folder.
    """
    overrides = dict(overrides or {})
    config = config.replace(seed=seed)
    model = make_model(method, train.state_dim, train.action_dim,
                       None if train.params is None else train.params.shape[1], seed=seed,
                       **overrides)  # bad names or fields fail here, before any work
    path = cached_model_path(method, train, val, config, seed, overrides)
    if cache and path.exists():
        try:
            loaded = load_model(path, device=config.device)
            extra = loaded.checkpoint_extra
            return Trained(method, seed, loaded, extra["history"], extra["best_val_mse"],
                           extra["wall_time_s"])
        except (ValueError, KeyError, TypeError) as err:
            warnings.warn(f"cached model {path.name} is unreadable ({err}); training again",
                          stacklevel=2)
    result = fit(model, train, val, config)
    if cache:
        try:
            save_model(result.model, path, extra={"history": result.history,
                                                   "best_val_mse": result.best_val_mse,
                                                   "wall_time_s": result.wall_time_s})
        except OSError as err:
            warnings.warn(f"could not write the model cache ({path}: {err}); the trained model "
                          "is returned but will be trained again next time", stacklevel=2)
    return Trained(method, seed, result.model, result.history, result.best_val_mse,
                   result.wall_time_s)


def compare(methods: Sequence[str] | Mapping[str, Mapping[str, Any]],
            datasets: Mapping[str, ContextDataset], config: TrainConfig,
            seeds: Sequence[int] = (0,), n_context: int | None = None,
            cache: bool = True) -> tuple[dict[str, np.ndarray], dict[str, list[Trained]]]:
    """Train every method on every seed and evaluate on ``datasets["test"]``.

    Args:
        methods: names, or ``{label: {"method": name, **overrides}}`` to compare variants.
        datasets: ``{"train", "val", "test"}`` ContextDatasets of one task.
        config: training configuration (its seed is replaced by each seed).
        seeds: training seeds (the paper reports 3).
        n_context: context size at test time (default: ``config.n_context``).

    Returns:
        ``(test_mse, trained)``: ``{label: array (len(seeds),)}`` test MSE in original units,
        and ``{label: [Trained per seed]}``.
    """
    for split in ("train", "val", "test"):
        if split not in datasets:
            raise KeyError(f"datasets needs a {split!r} split; got {sorted(datasets)}")
    if not isinstance(methods, Mapping):
        methods = {m: {"method": m} for m in methods}
    n_test = config.n_context if n_context is None else n_context
    mse: dict[str, np.ndarray] = {}
    trained: dict[str, list[Trained]] = {}
    for label, spec in methods.items():
        spec = dict(spec)
        method = spec.pop("method", label)
        runs = [train_method(method, datasets["train"], datasets["val"], config, s, spec, cache)
                for s in seeds]
        trained[label] = runs
        mse[label] = np.array([evaluate(r.model, datasets["test"], n_test,
                                        seed=evaluation_seed(r.seed)) for r in runs])
    return mse, trained


def format_table(mse: Mapping[str, np.ndarray], scale: float = 1.0, unit: str = "") -> str:
    """``label  mean ± std`` rows (MSE divided by ``scale``), best first marked with ``*``."""
    best = min(mse, key=lambda k: float(np.mean(mse[k])))
    what = " ".join(x for x in (f"x{scale:g}" if scale != 1 else "", unit) if x)
    rows = [f"{'method':<22} test MSE" + (f" ({what})" if what else "")]
    for label, v in mse.items():
        mark = "*" if label == best else " "
        rows.append(f"{label:<22}{mark} {np.mean(v) / scale:8.3f} ± {np.std(v) / scale:.3f}"
                    f"   (n={len(v)})")
    return "\n".join(rows)
