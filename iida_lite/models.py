"""Every dynamics model behind one interface, and the registry that builds them by name.

Common interface (``B`` queries, ``N`` context points, ``ds``/``da`` state/action dims):

* ``forward(s, a, context, params=None) -> s_next_pred`` ``(B, ds)`` in **original units**;
* ``loss(batch) -> scalar``: MSE in the normalised target space (the training loss);
* ``predict(batch) -> (B, ds)`` original units, eval mode, no gradients;
* ``fit_normalizer(dataset)``: set input/target statistics from training transitions;
* attributes ``state_dim``, ``action_dim``, ``name``, ``uses_context``, ``needs_params``,
  ``spec`` (how ``make_model`` built it, so ``load_model`` can rebuild it);
* IIDA models also have ``encode(context) -> z (B, latent_dim)`` (raw context in).

Models are built by name::

    model = make_model("iida-mean", state_dim=4, action_dim=2)
    model = make_model("iida-transformer", 4, 2, block="faithful", latent_dim=16)

Later modules add models with ``register_model("explicit", builder)``.
"""

from __future__ import annotations

import inspect
import operator
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from iida_lite.dynamics import DynamicsMLP, Normalizer
from iida_lite.encoder import ContextEncoder, LSTMEncoder, MeanEncoder, TransformerEncoder

if TYPE_CHECKING:
    from iida_lite.context import ContextBatch, ContextDataset


class DynamicsModel(nn.Module):
    """Base class of every model: normalisation, shape checks, loss and prediction.

    Subclasses implement ``normalized_output(s, a, context, params)``: the network output in
    normalised target space (standardised ``s' - s``, see ``iida_lite.dynamics``), ``(B, ds)``.
    """

    name: str = "model"
    uses_context: bool = False
    needs_params: bool = False

    def __init__(self, state_dim: int, action_dim: int, param_dim: int | None = None) -> None:
        super().__init__()
        self.state_dim, self.action_dim, self.param_dim = state_dim, action_dim, param_dim
        self.normalizer = Normalizer(state_dim, action_dim)
        self.spec: dict[str, Any] | None = None

    # ------------------------------------------------------------------ facts
    @property
    def context_dim(self) -> int:
        """Width of a context point ``[s, a, s']``: ``2 * ds + da``."""
        return 2 * self.state_dim + self.action_dim

    @property
    def device(self) -> torch.device:
        return self.normalizer.s_mean.device

    def check_dataset(self, dataset: ContextDataset, what: str = "dataset") -> None:
        """Raise ``ValueError`` unless ``dataset`` has this model's dims (and params if needed)."""
        if dataset.state_dim != self.state_dim or dataset.action_dim != self.action_dim:
            raise ValueError(f"{what} has state_dim={dataset.state_dim}, action_dim="
                             f"{dataset.action_dim} but model {self.name!r} was built for "
                             f"state_dim={self.state_dim}, action_dim={self.action_dim}")
        if self.needs_params:
            if dataset.params is None:
                raise ValueError(f"model {self.name!r} needs the true environment parameters "
                                 f"but {what} has none")
            if self.param_dim is not None and dataset.params.shape[1] != self.param_dim:
                raise ValueError(f"{what} has {dataset.params.shape[1]} parameters; model "
                                 f"{self.name!r} was built for param_dim={self.param_dim}")

    def fit_normalizer(self, dataset: ContextDataset) -> None:
        """Fit the normaliser's statistics on ``dataset`` (the training split only)."""
        self.check_dataset(dataset, "the normaliser's dataset")
        self.normalizer.fit(dataset)

    # ------------------------------------------------------------------ computation
    def _check_inputs(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                      params: torch.Tensor | None) -> None:
        if s.dim() != 2 or s.shape[1] != self.state_dim:
            raise ValueError(f"s must have shape (B, {self.state_dim}); got {tuple(s.shape)}")
        b = s.shape[0]
        if a.shape != (b, self.action_dim):
            raise ValueError(f"a must have shape ({b}, {self.action_dim}); got "
                             f"{tuple(a.shape)}")
        if self.uses_context:
            if context is None:
                raise ValueError(f"model {self.name!r} needs a context tensor (B, N, "
                                 f"{self.context_dim}); N may be 0")
            if context.dim() != 3 or context.shape[0] != b or context.shape[2] != self.context_dim:
                raise ValueError(f"context must have shape ({b}, N, {self.context_dim}); got "
                                 f"{tuple(context.shape)}")
        if self.needs_params and (params is None or params.shape[0] != b):
            got = None if params is None else tuple(params.shape)
            raise ValueError(f"model {self.name!r} needs params of shape ({b}, dp); got {got}")

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        """Network output in normalised target space, ``(B, ds)``; see the class docstring."""
        raise NotImplementedError

    def forward(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None = None,
                params: torch.Tensor | None = None) -> torch.Tensor:
        """Predict next states.

        Args:
            s: ``(B, ds)`` states, original units.
            a: ``(B, da)`` actions.
            context: ``(B, N, 2ds+da)`` raw context points (ignored by context-free models).
            params: ``(B, dp)`` true parameters (only for models with ``needs_params``).

        Returns:
            ``(B, ds)`` predicted ``s'`` in original units.
        """
        self._check_inputs(s, a, context, params)
        return self.normalizer.next_state(s, self.normalized_output(s, a, context, params))

    def loss(self, batch: ContextBatch) -> torch.Tensor:
        """Mean squared error in normalised target space (scalar; the training objective)."""
        self._check_inputs(batch.s, batch.a, batch.context, batch.params)
        y = self.normalized_output(batch.s, batch.a, batch.context, batch.params)
        return torch.mean((y - self.normalizer.target(batch.s, batch.s_next)) ** 2)

    def predict(self, batch: ContextBatch) -> torch.Tensor:
        """``(B, ds)`` predicted ``s'`` in original units, in eval mode (no dropout) without
        gradients; the previous train/eval mode is restored."""
        was_training = self.training
        self.eval()
        try:
            with torch.no_grad():
                return self(batch.s, batch.a, batch.context, batch.params)
        finally:
            self.train(was_training)


class DRModel(DynamicsModel):
    """Domain randomisation: one ``f_theta(s, a)`` for all environments; ignores the context.

    Args:
        dynamics: ``DynamicsMLP`` with ``in_dim = ds + da`` and ``out_dim = ds``.
        action_dim: ``da``; inferred as ``in_dim - out_dim`` when omitted.
    """

    name = "dr"

    def __init__(self, dynamics: DynamicsMLP, action_dim: int | None = None) -> None:
        ds = dynamics.out_dim
        da = dynamics.in_dim - ds if action_dim is None else action_dim
        if da < 1 or dynamics.in_dim != ds + da:
            raise ValueError(f"DR dynamics needs in_dim = state_dim + action_dim; got in_dim="
                             f"{dynamics.in_dim}, out_dim={ds}, action_dim={action_dim}")
        super().__init__(ds, da)
        self.dynamics = dynamics

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        n = self.normalizer
        return self.dynamics(torch.cat([n.states(s), n.actions(a)], dim=-1))


class IIDAModel(DynamicsModel):
    """Implicit identification: ``f_theta(s, a, z)`` with ``z = g_phi(context)`` (paper §IV).

    The encoder's latent is appended to the dynamics input; both are trained end-to-end on the
    prediction loss only.

    Args:
        encoder: a ``ContextEncoder`` with ``context_dim = 2 ds + da``.
        dynamics: ``DynamicsMLP`` with ``in_dim = ds + da + latent_dim`` and ``out_dim = ds``.
    """

    name = "iida"
    uses_context = True

    def __init__(self, encoder: ContextEncoder, dynamics: DynamicsMLP) -> None:
        ds = dynamics.out_dim
        da = encoder.context_dim - 2 * ds
        if da < 1 or dynamics.in_dim != ds + da + encoder.latent_dim:
            raise ValueError(
                f"inconsistent IIDA parts: encoder context_dim={encoder.context_dim}, latent_dim="
                f"{encoder.latent_dim}; dynamics in_dim={dynamics.in_dim}, out_dim={ds}. Need "
                "context_dim = 2*ds + da and in_dim = ds + da + latent_dim")
        super().__init__(ds, da)
        self.encoder = encoder
        self.dynamics = dynamics

    @property
    def latent_dim(self) -> int:
        return self.encoder.latent_dim

    def encode(self, context: torch.Tensor) -> torch.Tensor:
        """Raw context ``(B, N, 2ds+da)`` (original units; ``N`` may be 0) -> ``z (B, latent)``."""
        if context.dim() != 3 or context.shape[-1] != self.context_dim:
            raise ValueError(f"context must have shape (B, N, {self.context_dim}); got "
                             f"{tuple(context.shape)}")
        return self.encoder(self.normalizer.context(context))

    def attention_weights(self, context: torch.Tensor, average_heads: bool = False
                          ) -> torch.Tensor:
        """Attention weights ``(B, heads, N, N)`` of a transformer encoder, raw context in."""
        if not hasattr(self.encoder, "attention_weights"):
            raise TypeError(f"encoder {type(self.encoder).__name__} has no attention weights; "
                            "only TransformerEncoder does")
        return self.encoder.attention_weights(self.normalizer.context(context), average_heads)

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        n = self.normalizer
        z = self.encode(context)
        return self.dynamics(torch.cat([n.states(s), n.actions(a), z], dim=-1))


# ---------------------------------------------------------------------- registry
Builder = Callable[..., DynamicsModel]

#: model name -> builder ``(state_dim, action_dim, param_dim=None, **fields) -> DynamicsModel``
MODEL_REGISTRY: dict[str, Builder] = {}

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
        raise KeyError(f"unknown model {name!r}; allowed names: {sorted(MODEL_REGISTRY)} "
                       "(models registered by other modules appear once those are imported)")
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


def _hidden(hidden: Sequence[int]) -> tuple[int, ...]:
    try:
        out = tuple(hidden)
    except TypeError:
        raise ValueError(f"hidden must be a sequence of positive ints; got {hidden!r}") from None
    return out


def build_dr(state_dim: int, action_dim: int, param_dim: int | None = None, *,
             hidden: Sequence[int] = (256, 256)) -> DRModel:
    """DR: ``[s, a] -> hidden -> ds``."""
    return DRModel(DynamicsMLP(state_dim + action_dim, state_dim, _hidden(hidden)), action_dim)


def _iida(encoder: ContextEncoder, state_dim: int, action_dim: int,
          hidden: Sequence[int]) -> IIDAModel:
    mlp = DynamicsMLP(state_dim + action_dim + encoder.latent_dim, state_dim, _hidden(hidden))
    return IIDAModel(encoder, mlp)


def build_iida_mean(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                    latent_dim: int = 8, encoder_hidden: int = 256,
                    hidden: Sequence[int] = (256, 256)) -> IIDAModel:
    """IIDA with average pooling: per point ``c -> encoder_hidden -> latent_dim``, mean."""
    enc = MeanEncoder(2 * state_dim + action_dim, latent_dim, encoder_hidden)
    return _iida(enc, state_dim, action_dim, hidden)


def build_iida_lstm(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                    latent_dim: int = 8, encoder_hidden: int = 256, num_layers: int = 2,
                    hidden: Sequence[int] = (256, 256)) -> IIDAModel:
    """IIDA with an LSTM encoder: 2 layers of 256 (paper); ``num_layers=1`` as the code."""
    enc = LSTMEncoder(2 * state_dim + action_dim, latent_dim, encoder_hidden, num_layers)
    return _iida(enc, state_dim, action_dim, hidden)


def build_iida_transformer(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                           latent_dim: int = 8, block: str = "standard", d_model: int = 120,
                           n_heads: int = 5, dropout: float = 0.1, n_layers: int = 1,
                           dim_feedforward: int = 256,
                           hidden: Sequence[int] = (256, 256)) -> IIDAModel:
    """IIDA with a self-attention encoder (width 120, 5 heads, no positional encoding).

    Default ``block="standard"``: the paper describes "a Transformer" (Vaswani et al.), whose
    block has residual connections and a feed-forward layer. The original code's block
    (``block="faithful"``) has neither, so each point's output is only a convex mix of linear
    value projections between two LayerNorms -- kept to reproduce the original code, not as
    the reference transformer.
    """
    enc = TransformerEncoder(2 * state_dim + action_dim, latent_dim, block, d_model, n_heads,
                             dropout, n_layers, dim_feedforward)
    return _iida(enc, state_dim, action_dim, hidden)


register_model("dr", build_dr)
register_model("iida-mean", build_iida_mean)
register_model("iida-lstm", build_iida_lstm)
register_model("iida-transformer", build_iida_transformer)

# The baselines register themselves ("explicit", "osi", "imaml") on import.
from iida_lite import explicit, imaml  # noqa: E402, F401
