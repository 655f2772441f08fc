"""The model registry: every method of Table I by name, built by ``make_model(name, ...)``.

The registry imports the model modules and names their builders; model modules never import the
registry. Names: ``"dr"``, ``"iida-mean"``, ``"iida-lstm"``, ``"iida-transformer"`` (paper §IV),
``"explicit"`` and ``"imaml"`` (the baselines of §V). ``register_model`` adds a builder of your
own (a student's encoder, say) under a new name.
"""

from __future__ import annotations

import inspect
import operator
from collections.abc import Callable
from contextlib import nullcontext
from typing import Any

import torch

from iida_lite.checks import UnknownNameError
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.explicit import build_explicit
from iida_lite.models.iida import build_dr, build_iida_lstm, build_iida_mean, build_iida_transformer
from iida_lite.models.imaml import build_imaml

# ---------------------------------------------------------------------- registry
Builder = Callable[..., DynamicsModel]

#: model name -> builder ``(state_dim, action_dim, param_dim=None, **fields) -> DynamicsModel``
MODEL_REGISTRY: dict[str, Builder] = {
    "dr": build_dr,
    "iida-mean": build_iida_mean,
    "iida-lstm": build_iida_lstm,
    "iida-transformer": build_iida_transformer,
    "explicit": build_explicit,
    "imaml": build_imaml,
}

_FIXED_ARGS = ("state_dim", "action_dim", "param_dim")


def register_model(name: str, builder: Builder, overwrite: bool = False) -> Builder:
    """Add a builder under ``name``.

    ``builder(state_dim, action_dim, param_dim=None, **fields)`` must return a
    ``DynamicsModel``; its keyword arguments after the first three are the model's fields
    (overridable through ``make_model``). Re-registering a name needs ``overwrite=True``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"model name must be a non-empty string; got {name!r}")
    if name in MODEL_REGISTRY and not overwrite:
        raise ValueError(f"model {name!r} is already registered; pass overwrite=True to "
                         "replace it")
    params = list(inspect.signature(builder).parameters)
    if tuple(params[:3]) != _FIXED_ARGS:
        raise TypeError(f"builder for {name!r} must take (state_dim, action_dim, param_dim, "
                        f"**fields) first; its parameters are {params}")
    MODEL_REGISTRY[name] = builder
    return builder


def model_fields(name: str) -> dict[str, Any]:
    """The overridable fields of a registered model and their defaults."""
    builder = _builder(name)
    out = {}
    for p in list(inspect.signature(builder).parameters.values())[3:]:
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            out[p.name] = p.default
    return out


def _builder(name: str) -> Builder:
    if name not in MODEL_REGISTRY:
        raise UnknownNameError(f"unknown model {name!r}; allowed names: {sorted(MODEL_REGISTRY)}")
    return MODEL_REGISTRY[name]


def _dim(name: str, value: Any, optional: bool = False) -> int | None:
    if value is None and optional:
        return None
    try:
        if isinstance(value, bool):
            raise TypeError
        v = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be a positive int; got {value!r}") from None
    if v < 1:
        raise ValueError(f"{name} must be a positive int; got {value!r}")
    return v


def make_model(name: str, state_dim: int, action_dim: int, param_dim: int | None = None, *,
               seed: int | None = None, **overrides: Any) -> DynamicsModel:
    """Build a registered model.

    Args:
        name: one of ``MODEL_REGISTRY`` (``"dr"``, ``"iida-mean"``, ``"iida-lstm"``,
            ``"iida-transformer"`` built in).
        state_dim, action_dim: ``ds``, ``da`` of the task.
        param_dim: number of true environment parameters (Explicit ID only).
        seed: when given, the weights are initialised under ``torch.manual_seed(seed)`` without
            touching the caller's global torch RNG (reproducible builds).
        **overrides: the model's fields (see ``model_fields(name)``).

    Raises:
        KeyError: unknown ``name`` (the message lists the allowed names).
        TypeError: an override that is not a field of the model (lists the allowed fields).
        ValueError: bad dims or field values.
    """
    builder = _builder(name)
    ds = _dim("state_dim", state_dim)
    da = _dim("action_dim", action_dim)
    dp = _dim("param_dim", param_dim, optional=True)
    allowed = model_fields(name)
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise TypeError(f"model {name!r} has no field(s) {unknown}; allowed fields: "
                        f"{sorted(allowed)}")
    if seed is None:
        ctx = nullcontext()
    else:
        ctx = torch.random.fork_rng(devices=[])
    with ctx:
        if seed is not None:
            torch.manual_seed(int(seed))
        model = builder(ds, da, dp, **overrides)
    if not isinstance(model, DynamicsModel):
        raise TypeError(f"builder for {name!r} returned {type(model).__name__}, not a "
                        "DynamicsModel")
    model.name = name
    model.spec = {"name": name, "state_dim": ds, "action_dim": da, "param_dim": dp,
                  "seed": seed, "overrides": dict(overrides)}
    return model
