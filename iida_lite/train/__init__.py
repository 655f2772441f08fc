"""Training: ``TrainConfig``, ``fit`` (best-validation checkpoint), ``evaluate`` (original
units), checkpoints, and the cached train-and-compare of the notebooks (``compare``)."""

from __future__ import annotations

from iida_lite.train.cached import Trained, compare, format_table, load_shipped, train_method
from iida_lite.train.checkpoints import load_model, save_model
from iida_lite.train.loop import (
    TrainConfig,
    TrainResult,
    evaluate,
    evaluation_seed,
    fit,
    per_env_mse,
    resolve_device,
)

__all__ = [
    "evaluation_seed",
    "TrainConfig",
    "TrainResult",
    "Trained",
    "compare",
    "evaluate",
    "fit",
    "format_table",
    "load_model",
    "load_shipped",
    "per_env_mse",
    "resolve_device",
    "save_model",
    "train_method",
]
