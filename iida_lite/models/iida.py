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

The registry (``iida_lite.models.registry``) names these builders.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch

from iida_lite.checks import widths
from iida_lite.models.dynamics import DynamicsMLP, DynamicsModel
from iida_lite.models.encoders import (
    ContextEncoder,
    LSTMEncoder,
    MeanEncoder,
    TransformerEncoder,
)

if TYPE_CHECKING:
    pass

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

    # ------------------------------------------------------------------ evaluation fast path
    @property
    def order_invariant(self) -> bool:
        """Whether the prediction ignores the order of the context points."""
        return self.encoder.order_invariant

    def point_features(self, points: torch.Tensor) -> torch.Tensor | None:
        """The encoder's per-point part (``ContextEncoder.point_features``) of raw points
        ``(M, 2ds+da)`` (original units), or None when the encoder has none. Call in eval mode
        without gradients (``train.loop.per_transition_mse`` does)."""
        if points.dim() != 2 or points.shape[1] != self.context_dim:
            raise ValueError(f"points must have shape (M, {self.context_dim}); got "
                             f"{tuple(points.shape)}")
        return self.encoder.point_features(self.normalizer.context(points[:, None])[:, 0])

    def predict_indexed(self, features: torch.Tensor, s: torch.Tensor, a: torch.Tensor,
                        index: torch.Tensor) -> torch.Tensor:
        """``(B, ds)`` predicted ``s'`` (original units) of queries ``s (B, ds)``, ``a (B, da)``
        whose contexts are ``index (B, N)`` into the points behind ``features``
        (``point_features``): ``predict`` on the gathered points, to float rounding."""
        n = self.normalizer
        z = self.encoder.pool(features, index)
        y = self.dynamics(torch.cat([n.states(s), n.actions(a), z], dim=-1))
        return n.next_state(s, y)


def build_dr(state_dim: int, action_dim: int, param_dim: int | None = None, *,
             hidden: Sequence[int] = (256, 256)) -> DRModel:
    """DR: ``[s, a] -> hidden -> ds``."""
    mlp = DynamicsMLP(state_dim + action_dim, state_dim, widths("hidden", hidden))
    return DRModel(mlp, action_dim)


def _iida(encoder: ContextEncoder, state_dim: int, action_dim: int,
          hidden: Sequence[int]) -> IIDAModel:
    mlp = DynamicsMLP(state_dim + action_dim + encoder.latent_dim, state_dim,
                      widths("hidden", hidden))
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
