"""Context encoders g_phi: a set of context points -> one latent z_e (paper: "Implicit
Identification").

Every encoder maps a context tensor of shape ``(B, N, c)`` -- ``B`` queries, ``N`` context points
``[s_i, a_i, s'_i]`` of width ``c = 2 * ds + da`` each -- to latents of shape ``(B, latent_dim)``.
The points arrive *normalised* (``IIDAModel`` normalises raw contexts before calling the encoder).

* ``MeanEncoder``        -- per-point MLP, then the average (Deep-Sets style; order invariant).
* ``LSTMEncoder``        -- an LSTM reads the points as a sequence in their (random) order and the
  last hidden state is projected to z (NOT order invariant; the paper relies on random order).
* ``TransformerEncoder`` -- self-attention without positional encoding, mean pooled (order
  invariant). ``block="faithful"`` reproduces the original code's block (no residual, no
  feed-forward); ``block="standard"`` is a proper pre-LN transformer block.

``N = 0`` is handled explicitly by every encoder: it returns a learned "no-context" vector
(paper, "Inference with IIDA": "Without any context, we pass in an arbitrary 'no-context'
vector"), expanded to the batch. ``N = 1`` works everywhere.

Evaluation's fast path (eval mode, no gradients): where part of the encoder acts on every point
alone, ``point_features(points (M, c)) -> (M, f)`` computes that part once per distinct
transition, and ``pool(features, index (B, N)) -> z (B, latent_dim)`` finishes the encoding of
contexts given as indices into those ``M`` points -- the same z as ``forward`` on the gathered
points, to float rounding. Average pooling does all of its per-point MLP once (only the mean
is left per query); the transformer projects every point's embedding, queries, keys and values
once (attention and what follows it stay per query); the LSTM reads its points in sequence and
has no such part (``point_features`` returns None: the plain path).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from iida_lite.checks import positive_int
from iida_lite.data.context import gather_rows

TRANSFORMER_BLOCKS = ("faithful", "standard")


class ContextEncoder(nn.Module):
    """Base class: shape checks and the learned no-context vector.

    Subclasses implement ``_encode(context)`` for ``N >= 1``.

    Attributes:
        context_dim: width ``c`` of one context point.
        latent_dim: width of z.
        no_context: learned ``(latent_dim,)`` vector returned when ``N = 0``.
        order_invariant: whether z is invariant to permutations of the points.
    """

    order_invariant: bool = True

    def __init__(self, context_dim: int, latent_dim: int = 8) -> None:
        super().__init__()
        self.context_dim = positive_int("context_dim", context_dim)
        self.latent_dim = positive_int("latent_dim", latent_dim)
        self.no_context = nn.Parameter(torch.zeros(latent_dim))

    def _check(self, context: torch.Tensor) -> None:
        if context.dim() != 3 or context.shape[-1] != self.context_dim:
            raise ValueError(f"{type(self).__name__} expects a context of shape (B, N, "
                             f"{self.context_dim}); got {tuple(context.shape)}")

    def forward(self, context: torch.Tensor) -> torch.Tensor:
        """Summarise a context set.

        Args:
            context: ``(B, N, context_dim)`` normalised context points; ``N`` may be 0.

        Returns:
            z: ``(B, latent_dim)``; the no-context vector for every row when ``N = 0``.
        """
        self._check(context)
        if context.shape[1] == 0:
            return self.no_context.expand(context.shape[0], -1)
        return self._encode(context)

    def _encode(self, context: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def point_features(self, points: torch.Tensor) -> torch.Tensor | None:
        """Per-point part of the encoder for ``(M, context_dim)`` normalised points, ``(M, f)``,
        or None when the encoder has none (see the module docstring). Eval mode only."""
        return None

    def pool(self, features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """z ``(B, latent_dim)`` of contexts given as ``index (B, N)`` into the rows of
        ``point_features``' output; the no-context vector when ``N = 0``."""
        if index.shape[1] == 0:
            return self.no_context.expand(index.shape[0], -1)
        return self._pool(features, index)

    def _pool(self, features: torch.Tensor, index: torch.Tensor
              ) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError


class MeanEncoder(ContextEncoder):
    """Average pooling (paper): ``z = mean_i W2 relu(W1 x_i)``.

    One hidden layer of ``hidden`` units (256 in the paper) applied to every point, an output
    layer of ``latent_dim``, then the mean over the ``N`` points. Order invariant.
    """

    def __init__(self, context_dim: int, latent_dim: int = 8, hidden: int = 256) -> None:
        super().__init__(context_dim, latent_dim)
        self.hidden = positive_int("hidden", hidden)
        self.net = nn.Sequential(nn.Linear(context_dim, hidden), nn.ReLU(),
                                 nn.Linear(hidden, latent_dim))

    def _encode(self, context: torch.Tensor) -> torch.Tensor:
        return self.net(context).mean(dim=1)

    def point_features(self, points: torch.Tensor) -> torch.Tensor:
        """``W2 relu(W1 x_i)`` of every point, ``(M, latent_dim)``: z is their mean."""
        return self.net(points)

    def _pool(self, features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        return gather_rows(features, index).mean(dim=1)


class LSTMEncoder(ContextEncoder):
    """LSTM over the context points read as a sequence in the order given (random by sampler).

    The top layer's last hidden state ``(B, hidden)`` goes through a Linear layer to z. The paper
    uses 2 layers of 256; the original code used 1 (``num_layers=1`` reproduces it). NOT order
    invariant: the LSTM must learn to be robust to the random order.
    """

    order_invariant = False

    def __init__(self, context_dim: int, latent_dim: int = 8, hidden: int = 256,
                 num_layers: int = 2) -> None:
        super().__init__(context_dim, latent_dim)
        self.hidden = positive_int("hidden", hidden)
        self.num_layers = positive_int("num_layers", num_layers)
        self.lstm = nn.LSTM(context_dim, hidden, num_layers=num_layers, batch_first=True)
        self.head = nn.Linear(hidden, latent_dim)

    def _encode(self, context: torch.Tensor) -> torch.Tensor:
        _, (h_n, _) = self.lstm(context)  # h_n: (num_layers, B, hidden)
        return self.head(h_n[-1])


class _FaithfulBlock(nn.Module):
    """The original code's block: ``LN(MHA(LN(x)))`` -- pre-LN attention, no residual, no FFN."""

    def __init__(self, d_model: int, n_heads: int, dropout: float) -> None:
        super().__init__()
        self.norm_in = nn.LayerNorm(d_model)
        self.attn = nn.MultiheadAttention(d_model, n_heads, dropout=dropout, batch_first=True)
        self.norm_out = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor, need_weights: bool = False
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        y = self.norm_in(x)
        out, w = self.attn(y, y, y, need_weights=need_weights, average_attn_weights=False)
        return self.norm_out(out), w


class _StandardBlock(nn.Module):
    """A proper pre-LN transformer block (residual + feed-forward), then a final LayerNorm.

    ``nn.TransformerEncoderLayer(norm_first=True)`` does ``x + SA(LN(x))`` then ``x + FF(LN(x))``;
    pre-LN stacks need one LayerNorm at the end.
    """

    def __init__(self, d_model: int, n_heads: int, dropout: float, dim_feedforward: int,
                 n_layers: int) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            nn.TransformerEncoderLayer(d_model, n_heads, dim_feedforward=dim_feedforward,
                                       dropout=dropout, batch_first=True, norm_first=True)
            for _ in range(n_layers))
        self.norm_out = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor, need_weights: bool = False
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        w = None
        for layer in self.layers:
            if need_weights:
                y = layer.norm1(x)
                _, w = layer.self_attn(y, y, y, need_weights=True, average_attn_weights=False)
            x = layer(x)
        return self.norm_out(x), w


class TransformerEncoder(ContextEncoder):
    """Self-attention set encoder without positional encoding (order invariant).

    ``x_i = Linear(c -> d_model)(point_i)``, one attention block of width ``d_model`` (120) with
    ``n_heads`` (5) heads, the mean over points, then ``Linear(d_model -> latent_dim)``.

    Blocks:
        ``"faithful"``: as the original code -- pre-LayerNorm, attention (dropout 0.1) with no
            residual and no feed-forward, then LayerNorm. ``n_layers`` and ``dim_feedforward``
            must stay at their defaults.
        ``"standard"``: ``n_layers`` pre-LN ``nn.TransformerEncoderLayer`` blocks (residual +
            feed-forward of ``dim_feedforward``), a final LayerNorm.

    Dropout (attention and, for ``"standard"``, the block's) is active in train mode only, so
    invariance and determinism of z hold exactly in eval mode.
    """

    def __init__(self, context_dim: int, latent_dim: int = 8, block: str = "standard",
                 d_model: int = 120, n_heads: int = 5, dropout: float = 0.1,
                 n_layers: int = 1, dim_feedforward: int = 256) -> None:
        super().__init__(context_dim, latent_dim)
        if block not in TRANSFORMER_BLOCKS:
            raise ValueError(f"block must be one of {TRANSFORMER_BLOCKS}; got {block!r}")
        positive_int("d_model", d_model)
        positive_int("n_heads", n_heads)
        positive_int("n_layers", n_layers)
        positive_int("dim_feedforward", dim_feedforward)
        if d_model % n_heads:
            raise ValueError(f"d_model ({d_model}) must be divisible by n_heads ({n_heads})")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout must lie in [0, 1); got {dropout}")
        if block == "faithful" and n_layers != 1:
            raise ValueError("block='faithful' has exactly one attention layer; use "
                             "block='standard' for n_layers > 1")
        self.block_type = block
        self.d_model, self.n_heads = d_model, n_heads
        self.embed = nn.Linear(context_dim, d_model)
        if block == "faithful":
            self.block: nn.Module = _FaithfulBlock(d_model, n_heads, dropout)
        else:
            self.block = _StandardBlock(d_model, n_heads, dropout, dim_feedforward, n_layers)
        self.head = nn.Linear(d_model, latent_dim)

    def _attention(self) -> nn.MultiheadAttention:
        if self.block_type == "faithful":
            return self.block.attn
        return self.block.layers[0].self_attn

    def point_features(self, points: torch.Tensor) -> torch.Tensor:
        """Every point's embedding ``x_i`` and its attention inputs ``[q_i, k_i, v_i]`` (the
        first layer's input projection of ``LN(x_i)``), ``(M, 4 d_model)``; the faithful block
        needs no ``x_i`` (no residual) and gets ``(M, 3 d_model)``."""
        x = self.embed(points)
        attn = self._attention()
        norm = self.block.norm_in if self.block_type == "faithful" else self.block.layers[0].norm1
        qkv = F.linear(norm(x), attn.in_proj_weight, attn.in_proj_bias)
        return qkv if self.block_type == "faithful" else torch.cat([x, qkv], dim=-1)

    def _pool(self, features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        d, h = self.d_model, self.n_heads
        f = gather_rows(features, index)  # (B, N, 3d or 4d)
        b, n = index.shape
        x, qkv = (None, f) if self.block_type == "faithful" else (f[..., :d], f[..., d:])
        q, k, v = (t.reshape(b, n, h, d // h).transpose(1, 2) for t in qkv.split(d, dim=-1))
        att = F.scaled_dot_product_attention(q, k, v)  # eval mode: no dropout
        attn = self._attention()
        out = attn.out_proj(att.transpose(1, 2).reshape(b, n, d))
        if self.block_type == "faithful":
            y = self.block.norm_out(out)
        else:
            first = self.block.layers[0]
            x = x + out  # x + SA(LN(x)); then the feed-forward half of the layer
            x = x + first.linear2(first.activation(first.linear1(first.norm2(x))))
            for layer in self.block.layers[1:]:
                x = layer(x)
            y = self.block.norm_out(x)
        return self.head(y.mean(dim=1))

    def _encode(self, context: torch.Tensor) -> torch.Tensor:
        h, _ = self.block(self.embed(context))  # (B, N, d_model)
        return self.head(h.mean(dim=1))  # mean over the point axis, also for N = 1

    def attention_weights(self, context: torch.Tensor, average_heads: bool = False
                          ) -> torch.Tensor:
        """Attention weights of the (last) attention layer, for figures.

        Args:
            context: ``(B, N, context_dim)`` normalised context points.
            average_heads: average over heads.

        Returns:
            ``(B, n_heads, N, N)`` (or ``(B, 1, N, N)`` when averaged); row ``i`` is how much
            point ``i`` attends to every point. Empty ``(B, H, 0, 0)`` when ``N = 0``. Dropout is
            applied as in the current mode; call ``eval()`` first for clean weights.
        """
        self._check(context)
        b, n = context.shape[:2]
        if n == 0:
            return context.new_zeros(b, 1 if average_heads else self.n_heads, 0, 0)
        _, w = self.block(self.embed(context), need_weights=True)
        return w.mean(dim=1, keepdim=True) if average_heads else w
