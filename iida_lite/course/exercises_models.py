"""Checks of the model chapters' exercises: 03 (average-pooling encoder, IIDA's loss), 04 (order
spread, the LSTM encoder's forward), 05 (attention weights, a set-attention encoder) and 06
(conjugate gradient, iMAML's inner loop).

How each check knows the right answer without holding it (see ``exercise_kit``):

* ``mean-encoder``: properties only -- shape, parameter count of one hidden layer, permutation
  invariance, z of a set = the mean of the z of its single points, a nonlinear point network.
* ``iida-loss``: the loss rebuilt point by point, query by query, through the prediction in
  original units and from the normaliser's raw statistics.
* ``order-spread``: the model handed to the answer records every order it is shown and every
  prediction it returns; the expected spread is computed from exactly those.
* ``lstm-encoder``: the same weights stepped one point at a time through ``nn.LSTMCell``s.
* ``attention-weights``: rows sum to one and the log-ratio of two weights of a row equals the
  difference of their scores, for several widths ``d``.
* ``set-attention``: each query's latent computed separately in float64 numpy from the layers'
  weights; invariance under a random permutation of the points.
* ``conjugate-gradient``: an opaque operator that counts its products and refuses matrices;
  the k-th CG iterate is the Galerkin solution on the Krylov space of dimension k, and a matrix
  with m distinct eigenvalues is solved exactly after m steps.
* ``imaml-inner``: on quadratic losses the proximal gradient steps are a linear recursion solved
  in closed form by eigendecomposition; on a small network one step equals a step along the
  central finite-difference gradient.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from iida_lite.course.exercise_kit import (
    ExerciseError,
    as_array,
    close,
    fresh_rng,
    guarded,
    refuse_package,
    register,
    scalar,
    torch_gen,
)
from iida_lite.models.dynamics import DynamicsModel, Normalizer
from iida_lite.models.encoders import (
    ContextEncoder,
    LSTMEncoder,
    MeanEncoder,
    TransformerEncoder,
)
from iida_lite.models.iida import IIDAModel
from iida_lite.models.imaml import (
    IMAMLModel,
    conjugate_gradient,
    implicit_meta_gradient,
    inner_adapt,
)
from iida_lite.models.registry import make_model

#: torch's own attention: the exercises ask for the computation it hides
_TORCH_ATTENTION = (torch.nn.functional.scaled_dot_product_attention,
                    torch.nn.functional.multi_head_attention_forward, nn.MultiheadAttention,
                    nn.TransformerEncoderLayer)


def _randn(gen: torch.Generator, *shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.randn(*shape, generator=gen, dtype=dtype)


def _shuffle(n: int, gen: torch.Generator) -> torch.Tensor:
    """A random permutation of ``n`` items that moves every one of them (when ``n > 1``): an
    answer that reads one particular point cannot pass as order invariant."""
    while True:
        perm = torch.randperm(n, generator=gen)
        if n < 2 or not torch.any(perm == torch.arange(n)):
            return perm


def _init(module: nn.Module, gen: torch.Generator) -> nn.Module:
    """Random weights from the hidden generator (not the global torch RNG)."""
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(0.6 * torch.randn(p.shape, generator=gen, dtype=p.dtype))
    return module


def _mlp(sizes: list[int], gen: torch.Generator) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return _init(nn.Sequential(*layers), gen)


def _np_mlp(net: nn.Sequential, x: np.ndarray) -> np.ndarray:
    """The same ReLU MLP applied in float64 numpy to ``x (..., in)``."""
    for layer in net:
        if isinstance(layer, nn.Linear):
            x = x @ as_array(layer.weight).T + as_array(layer.bias)
        else:
            x = np.maximum(x, 0.0)
    return x


# ---------------------------------------------------------------------- 03 mean encoder
_MEAN_FORBIDDEN = (MeanEncoder, ContextEncoder.forward)


@register("mean-encoder")
def _check_mean_encoder(cls: Callable[..., nn.Module]) -> str:
    refuse_package(cls, (MeanEncoder,), "your encoder")
    rng = fresh_rng()
    gen = torch_gen(rng)
    for _ in range(3):
        c, latent, hidden = (int(rng.integers(2, 10)), int(rng.integers(2, 11)),
                             int(rng.integers(3, 41)))
        b, n = int(rng.integers(1, 6)), int(rng.integers(2, 10))
        what = f"context_dim={c}, latent_dim={latent}, hidden={hidden}, context ({b}, {n}, {c})"
        enc = guarded(cls, c, latent, hidden, forbidden=_MEAN_FORBIDDEN, what=what)
        if not isinstance(enc, nn.Module):
            raise ExerciseError(f"{what}: the class must build an nn.Module")
        count = sum(p.numel() for p in enc.parameters())
        one_layer = c * hidden + hidden + hidden * latent + latent
        if count not in (one_layer, one_layer + latent):
            raise ExerciseError(f"{what}: your encoder has {count} parameters, not the size of "
                                "a network with one hidden layer of `hidden` units from "
                                "context_dim inputs to latent_dim outputs")
        context = _randn(gen, b, n, c)

        def encode(x: torch.Tensor, enc=enc, what=what) -> torch.Tensor:
            return guarded(enc, x, forbidden=_MEAN_FORBIDDEN, what=what)

        z = _invariant_latent(encode, context, b, latent, n, gen, what)
        singles = torch.stack([encode(context[:, i:i + 1]) for i in range(n)])  # (n, B, L)
        pooled = singles.mean(dim=0)
        if torch.allclose(singles.sum(dim=0), z, rtol=1e-4, atol=1e-5):
            raise ExerciseError(f"{what}: z grows with the number of points: the pooling adds "
                                "the points' features instead of averaging them")
        close(z, pooled, f"{what}: z of a set must be the average of the z of its single "
              "points (pool the per-point features, nothing else)", rtol=1e-4, atol=1e-5)
        x = 4.0 * _randn(gen, 32, 1, c)  # far from 0: x and -x switch every ReLU
        y = -x
        if torch.allclose(encode(x) + encode(y), 2 * encode((x + y) / 2), rtol=1e-4, atol=1e-5):
            raise ExerciseError(f"{what}: your per-point network is linear: it needs a "
                                "nonlinear hidden layer")
        enc.zero_grad()
        z.pow(2).sum().backward()
        if not all(p.grad is not None for p in enc.parameters() if p.numel() != latent or
                   p.dim() != 1) or not any(p.grad is not None and p.grad.abs().sum() > 0
                                            for p in enc.parameters()):
            raise ExerciseError(f"{what}: gradients do not reach the encoder's weights")
    return "Per-point network, then the mean: permutation invariant for any N."


# ---------------------------------------------------------------------- 03 IIDA's loss
_LOSS_FORBIDDEN = (IIDAModel, DynamicsModel.loss, DynamicsModel.forward, MeanEncoder,
                   ContextEncoder.forward)


def _invariant_latent(encode: Callable[[torch.Tensor], Any], context: torch.Tensor, b: int,
                      latent: int, n: int, gen: torch.Generator, what: str) -> torch.Tensor:
    """``z = encode(context)``, checked to be a ``(b, latent)`` tensor that a random shuffle
    of the ``n`` points leaves unchanged; ``ExerciseError`` otherwise."""
    z = encode(context)
    if not isinstance(z, torch.Tensor) or tuple(z.shape) != (b, latent):
        got = tuple(z.shape) if isinstance(z, torch.Tensor) else type(z).__name__
        raise ExerciseError(f"{what}: z must have shape (B, latent_dim) = ({b}, {latent}); "
                            f"got {got}")
    perm = _shuffle(n, gen)
    close(encode(context[:, perm]), z, f"{what}: z must not change when the points are "
          "shuffled", rtol=1e-4, atol=1e-5)
    return z


def _random_normalizer(ds: int, da: int, rng: np.random.Generator) -> Normalizer:
    norm = Normalizer(ds, da)
    with torch.no_grad():
        for name, dim in (("s", ds), ("a", da), ("d", ds)):
            getattr(norm, f"{name}_mean").copy_(torch.as_tensor(rng.normal(size=dim) * 2.0))
            getattr(norm, f"{name}_std").copy_(torch.as_tensor(rng.uniform(0.2, 3.0, size=dim)))
        norm.fitted.fill_(True)
    return norm


def _loss_by_hand(g: nn.Sequential, f: nn.Sequential, norm: Normalizer, s: np.ndarray,
                  a: np.ndarray, s_next: np.ndarray, context: np.ndarray,
                  pool: str = "mean", normalise_context: bool = True, units: str = "target"
                  ) -> float:
    """IIDA's training loss, one query and one context point at a time, float64."""
    st = {k: as_array(getattr(norm, k)) for k in ("s_mean", "s_std", "a_mean", "a_std",
                                                  "d_mean", "d_std")}
    ds, da = s.shape[1], a.shape[1]
    total = 0.0
    for q in range(s.shape[0]):
        feats = []
        for point in context[q]:
            if normalise_context:
                point = np.concatenate([(point[:ds] - st["s_mean"]) / st["s_std"],
                                        (point[ds:ds + da] - st["a_mean"]) / st["a_std"],
                                        (point[ds + da:] - st["s_mean"]) / st["s_std"]])
            feats.append(_np_mlp(g, point))
        z = np.sum(feats, axis=0) / (len(feats) if pool == "mean" else 1)
        inp = np.concatenate([(s[q] - st["s_mean"]) / st["s_std"],
                              (a[q] - st["a_mean"]) / st["a_std"], z])
        pred = s[q] + st["d_mean"] + st["d_std"] * _np_mlp(f, inp)  # original units
        err = (pred - s_next[q]) / (st["d_std"] if units == "target" else 1.0)
        total += float(np.mean(err**2))
    return total / s.shape[0]


@register("iida-loss")
def _check_iida_loss(fn: Callable[..., torch.Tensor]) -> str:
    refuse_package(fn, _LOSS_FORBIDDEN, "iida_loss")
    rng = fresh_rng()
    gen = torch_gen(rng)
    for n in rng.permutation([1, int(rng.integers(2, 9)), int(rng.integers(2, 9))]).tolist():
        ds, da, latent = (int(rng.integers(1, 5)), int(rng.integers(1, 4)),
                          int(rng.integers(1, 7)))
        b = int(rng.integers(1, 7))
        c = 2 * ds + da
        g = _mlp([c, int(rng.integers(4, 17)), latent], gen)
        f = _mlp([ds + da + latent, int(rng.integers(4, 17)), ds], gen)
        norm = _random_normalizer(ds, da, rng)
        s = torch.as_tensor(rng.normal(size=(b, ds)) * 2, dtype=torch.float32)
        a = torch.as_tensor(rng.normal(size=(b, da)) * 2, dtype=torch.float32)
        s_next = s + torch.as_tensor(rng.normal(size=(b, ds)), dtype=torch.float32)
        context = torch.as_tensor(rng.normal(size=(b, n, c)) * 2, dtype=torch.float32)
        what = f"ds={ds}, da={da}, latent={latent}, batch {b}, N={n}"
        loss = guarded(fn, g, f, norm, s.clone(), a.clone(), s_next.clone(), context.clone(),
                       forbidden=_LOSS_FORBIDDEN, what=what)
        if not isinstance(loss, torch.Tensor) or loss.dim() != 0:
            raise ExerciseError(f"{what}: return the loss as one scalar torch tensor")
        args = (g, f, norm, *(as_array(t) for t in (s, a, s_next, context)))
        want = _loss_by_hand(*args)
        got = float(loss.detach())
        if not np.isclose(got, want, rtol=1e-4, atol=1e-6):
            hints = [
                (dict(pool="sum"), "z grows with N: pool the point features by their mean"),
                (dict(normalise_context=False), "the encoder must see normalised context points"),
                (dict(units="original"), "the loss lives in the normalised target space (the "
                                         "standardised change of the state), not in metres"),
            ]
            hint = next((h for kw, h in hints
                         if np.isclose(got, _loss_by_hand(*args, **kw), rtol=1e-4)),
                        "follow the steps: encode, pool, concatenate, predict, compare")
            raise ExerciseError(f"{what}: loss {got:.5g} is wrong: {hint}")
        g.zero_grad()
        f.zero_grad()
        loss.backward()
        for net, name in ((g, "encoder g"), (f, "dynamics f")):
            # structural: every weight is in the graph (its gradient may be 0 at dead ReLUs)
            if any(p.grad is None for p in net.parameters()):
                raise ExerciseError(f"{what}: no gradient reaches the {name}: keep the "
                                    "computation in torch, without detaching")
    return ("IIDA's loss: the context's mean feature joins (s, a), and the network's predicted "
            "change is compared with the true one in normalised units.")


# ---------------------------------------------------------------------- 04 order spread
class _Recorder:
    """A model that records what it is asked: the answer of ``order-spread`` gets this."""

    def __init__(self, model: DynamicsModel) -> None:
        self._model = model
        self.calls: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]] = []

    def __call__(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor,
                 *args: Any, **kwargs: Any) -> torch.Tensor:
        with torch.no_grad():
            out = self._model(s, a, context, *args, **kwargs)
        self.calls.append((s.detach().clone(), a.detach().clone(),
                           context.detach().clone(), out.clone()))
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self._model, name)


def _orders(calls: list, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor,
            what: str) -> list[tuple[tuple[int, ...], ...]]:
    """The order of the points each call saw, per query; ExerciseError if not a permutation."""
    out = []
    for s2, a2, ctx2, _ in calls:
        if s2.shape != s.shape or not torch.equal(s2, s) or not torch.equal(a2, a):
            raise ExerciseError(f"{what}: call the model with the queries s and a you were "
                                "given (all B of them, once per order)")
        if ctx2.shape != context.shape:
            raise ExerciseError(f"{what}: the model must see the whole context, reordered; got "
                                f"a context of shape {tuple(ctx2.shape)}")
        rows = []
        for q in range(s.shape[0]):
            d = (ctx2[q][:, None] - context[q][None]).abs().sum(-1)  # (N, N), exact
            idx = d.argmin(dim=1)
            if sorted(idx.tolist()) != list(range(context.shape[1])) or d.min(1).values.max() > 0:
                raise ExerciseError(f"{what}: each context the model sees must hold the same "
                                    "points as the original, only in another order")
            rows.append(tuple(idx.tolist()))
        out.append(tuple(rows))
    return out


@register("order-spread")
def _check_order_spread(fn: Callable[..., float]) -> str:
    refuse_package(fn, (), "order_spread")
    rng = fresh_rng()
    gen = torch_gen(rng)
    spreads = {}
    for name in ("iida-mean", "iida-lstm"):
        ds, da = int(rng.integers(1, 4)), int(rng.integers(1, 3))
        b, n = int(rng.integers(2, 6)), int(rng.integers(5, 9))
        n_orders = int(rng.integers(6, 13))
        model = make_model(name, ds, da, seed=int(rng.integers(2**31)), latent_dim=4,
                           encoder_hidden=16, hidden=(16, 16)).eval()
        s, a = _randn(gen, b, ds), _randn(gen, b, da)
        context = _randn(gen, b, n, 2 * ds + da)
        what = f"{name} model, B={b}, N={n}, {n_orders} orders"
        seed = int(rng.integers(2**62))
        rec = _Recorder(model)
        got = scalar(fn(rec, s.clone(), a.clone(), context.clone(), n_orders,
                        np.random.default_rng(seed)), what)
        if len(rec.calls) != n_orders:
            raise ExerciseError(f"{what}: call the model once per order ({n_orders} times); "
                                f"your answer called it {len(rec.calls)} times")
        orders = _orders(rec.calls, s, a, context, what)
        if len(set(orders)) < n_orders // 2:
            raise ExerciseError(f"{what}: only {len(set(orders))} different orders in "
                                f"{n_orders}: draw each order at random")
        preds = torch.stack([c[3] for c in rec.calls]).double()  # (orders, B, ds)
        want, population = (float(preds.std(dim=0, correction=k).mean()) for k in (1, 0))
        if not np.isclose(got, want, rtol=1e-4, atol=1e-7):
            if np.isclose(got, population, rtol=1e-4, atol=1e-7) and want > 1e-7:
                raise ExerciseError(f"{what}: your spread {got:.4g} is the population standard "
                                    "deviation (divided by the number of orders); use the "
                                    "sample one (divided by orders - 1, torch.std's default)")
            raise ExerciseError(f"{what}: your spread {got:.4g} is not the spread of the "
                                "predictions your answer asked for: the standard deviation "
                                "over the orders, then the mean over queries and dimensions")
        rec2 = _Recorder(model)
        fn(rec2, s.clone(), a.clone(), context.clone(), n_orders,
           np.random.default_rng(seed + 1))
        if _orders(rec2.calls, s, a, context, what) == orders:
            raise ExerciseError(f"{what}: generators of different seeds gave the same orders: "
                                "draw the orders from `rng`")
        spreads[name] = got
    if spreads["iida-mean"] > 1e-5:
        raise ExerciseError(f"the average encoder is order invariant, yet your spread is "
                            f"{spreads['iida-mean']:.3g}")
    if not spreads["iida-lstm"] > 0:
        raise ExerciseError("the LSTM depends on order: expected a positive spread")
    return "The LSTM's predictions change with the order of the same context; the mean's do not."


# ---------------------------------------------------------------------- 04 LSTM encoder forward
_LSTM_FORBIDDEN = (LSTMEncoder, ContextEncoder.forward)


def _lstm_by_steps(lstm: nn.LSTM, head: nn.Linear, context: torch.Tensor,
                   layer: int | None = None, cell: bool = False) -> torch.Tensor:
    """The LSTM read one point at a time through LSTMCells with its weights; ``layer`` and
    ``cell`` pick another state than the top layer's hidden one (for hints)."""
    b, n, _ = context.shape
    cells = []
    for k in range(lstm.num_layers):
        cell_k = nn.LSTMCell(lstm.input_size if k == 0 else lstm.hidden_size, lstm.hidden_size)
        with torch.no_grad():
            for part in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"):
                getattr(cell_k, part).copy_(getattr(lstm, f"{part}_l{k}"))
        cells.append(cell_k)
    h = [torch.zeros(b, lstm.hidden_size) for _ in cells]
    c = [torch.zeros(b, lstm.hidden_size) for _ in cells]
    with torch.no_grad():
        for t in range(n):
            x = context[:, t]
            for k, cell_k in enumerate(cells):
                h[k], c[k] = cell_k(x, (h[k], c[k]))
                x = h[k]
        k = lstm.num_layers - 1 if layer is None else layer
        return head(c[k] if cell else h[k])


@register("lstm-encoder")
def _check_lstm_encoder(fn: Callable[..., torch.Tensor]) -> str:
    refuse_package(fn, _LSTM_FORBIDDEN, "lstm_encode")
    rng = fresh_rng()
    gen = torch_gen(rng)
    changes = []
    for layers in rng.permutation([1, 2, 3]).tolist():
        c, hidden, latent = (int(rng.integers(2, 8)), int(rng.integers(3, 17)),
                             int(rng.integers(2, 7)))
        b = int(rng.integers(1, 5))
        lstm = _init(nn.LSTM(c, hidden, num_layers=layers, batch_first=True), gen)
        head = _init(nn.Linear(hidden, latent), gen)
        no_context = _randn(gen, latent)
        for n in sorted({0, 1, int(rng.integers(2, 10))}):
            context = _randn(gen, b, n, c)
            what = (f"LSTM with {layers} layer(s) of {hidden}, latent {latent}, context "
                    f"({b}, {n}, {c})")
            try:
                z = guarded(fn, lstm, head, no_context, context.clone(),
                            forbidden=_LSTM_FORBIDDEN, what=what)
            except (RuntimeError, ValueError, IndexError) as err:
                if n:
                    raise
                raise ExerciseError(f"{what}: with no context points (N = 0) your answer "
                                    f"raised {type(err).__name__}: {err}") from err
            if not isinstance(z, torch.Tensor) or tuple(z.shape) != (b, latent):
                got = tuple(z.shape) if isinstance(z, torch.Tensor) else type(z).__name__
                raise ExerciseError(f"{what}: z must have shape (B, latent_dim) = ({b}, "
                                    f"{latent}); got {got}")
            if n == 0:
                close(z, no_context.expand(b, latent), f"{what}: with no context points z is "
                      "the no-context vector for every query", rtol=1e-6)
                continue
            want = _lstm_by_steps(lstm, head, context)
            if not torch.allclose(z.detach(), want, rtol=1e-4, atol=1e-5):
                hint = "the latent is the projection of the top layer's summary after the " \
                       "last point"
                if layers > 1 and torch.allclose(z.detach(), _lstm_by_steps(
                        lstm, head, context, layer=0), rtol=1e-4, atol=1e-5):
                    hint = "that is the FIRST layer's summary; the encoder reads the top one"
                elif torch.allclose(z.detach(), _lstm_by_steps(lstm, head, context, cell=True),
                                    rtol=1e-4, atol=1e-5):
                    hint = "that projects the cell state; the LSTM's summary is its hidden state"
                raise ExerciseError(f"{what}: z is wrong ({hint})")
            if n > 1:
                rev = _lstm_by_steps(lstm, head, context.flip(1))
                changes.append(float((rev - want).abs().max() / want.abs().max()))
    return (f"The LSTM's latent is its summary after reading the points in order; reading the "
            f"same points backwards changed z by up to {100 * max(changes):.0f}% of its size.")


# ---------------------------------------------------------------------- 05 attention weights
_ATTENTION_FORBIDDEN = (*_TORCH_ATTENTION, TransformerEncoder)


def _log_odds_scale(w: np.ndarray, q: np.ndarray, k: np.ndarray) -> float:
    """Least-squares factor c with log(w_ij / w_i0) = c * q_i . (k_j - k_0) (for hints)."""
    lw = np.log(np.clip(w, 1e-300, None))
    lo = (lw - lw[..., :1]).ravel()
    sc = np.einsum("bid,bjd->bij", q, k)
    sc = (sc - sc[..., :1]).ravel()
    return float(lo @ sc / max(sc @ sc, 1e-300))


@register("attention-weights")
def _check_attention_weights(fn: Callable[..., torch.Tensor]) -> str:
    refuse_package(fn, _ATTENTION_FORBIDDEN, "attention_weights")
    rng = fresh_rng()
    gen = torch_gen(rng)
    widths = rng.permutation([1, 2, 3, 5, 6, 7, 9, 12, 16, 25])[:5]
    for d in widths.tolist():
        b, n = int(rng.integers(1, 5)), int(rng.integers(2, 9))
        q, k = 0.7 * _randn(gen, b, n, d), 0.7 * _randn(gen, b, n, d)
        what = f"q, k of shape ({b}, {n}, {d})"
        w = as_array(guarded(fn, q.clone(), k.clone(), forbidden=_ATTENTION_FORBIDDEN,
                             what=what))
        if w.shape != (b, n, n):
            raise ExerciseError(f"{what}: expected weights of shape (B, N, N) = ({b}, {n}, "
                                f"{n}); got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ExerciseError(f"{what}: attention weights are positive numbers")
        if not np.allclose(w.sum(-1), 1.0, atol=1e-5):
            raise ExerciseError(f"{what}: each row (one query over all keys, the last axis) "
                                "must sum to one")
        qn, kn = as_array(q), as_array(k)
        lw = np.log(w)
        scores = np.einsum("bid,bjd->bij", qn, kn)
        want = (scores - scores[..., :1]) / np.sqrt(d)  # log-odds against the first key
        if not np.allclose(lw - lw[..., :1], want, atol=2e-4):
            c = _log_odds_scale(w, qn, kn) * np.sqrt(d)
            raise ExerciseError(f"{what}: the weights' log-ratios are {c:.3g} times what they "
                                "should be: check how your scores are scaled with d (the check "
                                "uses several d)")
    return "Each row is a softmax over the keys of scores scaled so that their spread does " \
           "not grow with d."


# ---------------------------------------------------------------------- 05 set-attention encoder
def _set_attention_np(layers: dict[str, nn.Linear], context: np.ndarray,
                      scale: bool = True, pool: str = "mean") -> np.ndarray:
    """The latent of every query separately, float64 numpy."""
    def lin(name: str, x: np.ndarray) -> np.ndarray:
        return x @ as_array(layers[name].weight).T + as_array(layers[name].bias)

    out = []
    for ctx in context:
        x = lin("embed", ctx)  # (N, d)
        qv, kv, vv = lin("wq", x), lin("wk", x), lin("wv", x)
        d = qv.shape[1]
        sc = qv @ kv.T / (np.sqrt(d) if scale else 1.0)
        e = np.exp(sc - sc.max(axis=1, keepdims=True))
        h = (e / e.sum(axis=1, keepdims=True)) @ vv  # (N, d)
        out.append(lin("head", h.mean(axis=0) if pool == "mean" else h.sum(axis=0)))
    return np.stack(out)


@register("set-attention")
def _check_set_attention(fn: Callable[..., torch.Tensor]) -> str:
    refuse_package(fn, _ATTENTION_FORBIDDEN, "set_attention_encode")
    rng = fresh_rng()
    gen = torch_gen(rng)
    sizes = [1, *rng.integers(2, 9, size=3).tolist()]  # N = 1 once, larger sets too
    for d, n in zip(rng.permutation([2, 3, 4, 7, 9, 16, 24])[:4].tolist(),
                    rng.permutation(sizes).tolist(), strict=True):
        c, latent = int(rng.integers(2, 8)), int(rng.integers(2, 7))
        b = int(rng.integers(1, 5))
        layers = {"embed": nn.Linear(c, d), "wq": nn.Linear(d, d), "wk": nn.Linear(d, d),
                  "wv": nn.Linear(d, d), "head": nn.Linear(d, latent)}
        for layer in layers.values():
            _init(layer, gen)
        context = _randn(gen, b, n, c)
        what = f"d_model={d}, context ({b}, {n}, {c}), latent {latent}"

        def run(ctx: torch.Tensor, what=what, layers=layers) -> torch.Tensor:
            return guarded(fn, layers["embed"], layers["wq"], layers["wk"], layers["wv"],
                           layers["head"], ctx.clone(), forbidden=_ATTENTION_FORBIDDEN,
                           what=what)

        z = _invariant_latent(run, context, b, latent, n, gen, what)
        want = _set_attention_np(layers, as_array(context))
        got = as_array(z)
        if not np.allclose(got, want, rtol=1e-4, atol=1e-5):
            if np.allclose(got, _set_attention_np(layers, as_array(context), scale=False),
                           rtol=1e-4, atol=1e-5):
                hint = "the attention scores are not scaled with the width"
            elif n > 1 and np.allclose(got, _set_attention_np(layers, as_array(context),
                                                             pool="sum"), rtol=1e-4, atol=1e-5):
                hint = "z grows with N: pool the points by their mean"
            else:
                hint = ("embed the points, let every point attend to all of them, pool, "
                        "project; check each step's axis")
            raise ExerciseError(f"{what}: z is wrong ({hint})")
    return "Attention mixes the points without looking at their order; the mean makes the " \
           "summary a function of the set."


# ---------------------------------------------------------------------- 06 conjugate gradient
_CG_FORBIDDEN = (conjugate_gradient, implicit_meta_gradient,
                 torch.linalg.solve, torch.linalg.inv, torch.linalg.lstsq, torch.linalg.cholesky,
                 torch.linalg.eigh, torch.linalg.pinv, torch.cholesky_solve, torch.inverse,
                 np.linalg.solve, np.linalg.inv, np.linalg.lstsq, np.linalg.pinv)


class _Operator:
    """``A v`` for one vector ``v (n,)``; counts its products and refuses anything else."""

    def __init__(self, apply: Callable[[torch.Tensor], torch.Tensor], n: int) -> None:
        self._apply, self.n, self.calls = apply, n, 0

    def __call__(self, v: torch.Tensor) -> torch.Tensor:
        if not isinstance(v, torch.Tensor) or tuple(v.shape) != (self.n,):
            shape = tuple(v.shape) if isinstance(v, torch.Tensor) else type(v).__name__
            raise ExerciseError(f"matvec takes one vector of shape ({self.n},); got {shape}")
        self.calls += 1
        return self._apply(v)


def _spd(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``Q (n, n)`` orthogonal and eigenvalues ``(n,)`` with exactly ``m`` distinct values."""
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    levels = np.sort(rng.uniform(1.0, 12.0, size=m))
    while m > 1 and np.min(np.diff(levels)) < 0.5:
        levels = np.sort(rng.uniform(1.0, 12.0, size=m))
    lam = np.concatenate([levels, rng.choice(levels, size=n - m)])
    return q, rng.permutation(lam)


@register("conjugate-gradient")
def _check_cg(fn: Callable[..., torch.Tensor]) -> str:
    refuse_package(fn, _CG_FORBIDDEN, "cg")
    rng = fresh_rng()
    for _ in range(3):
        n = int(rng.integers(7, 15))
        m = int(rng.integers(3, 6))
        q, lam = _spd(rng, n, m)
        a_t = torch.as_tensor(q @ np.diag(lam) @ q.T)
        b = rng.normal(size=n)
        exact = q @ ((q.T @ b) / lam)
        for steps in (1, int(rng.integers(2, m)), m, m + 2):
            op = _Operator(lambda v, a_t=a_t: a_t @ v, n)
            what = (f"a {n}x{n} SPD system with {m} distinct eigenvalues, {steps} step(s)")
            x = guarded(fn, op, torch.as_tensor(b), steps, forbidden=_CG_FORBIDDEN, what=what)
            if op.calls > steps + 1:
                raise ExerciseError(f"{what}: your answer asked for {op.calls} products A v; "
                                    "CG needs one per step")
            if steps >= m:
                want = exact  # the Krylov space of dimension m already holds the solution
            else:  # Galerkin: the k-th iterate solves A x = b projected on K_k(A, b)
                krylov = [b]
                for _ in range(steps - 1):
                    krylov.append(q @ (lam * (q.T @ krylov[-1])))
                v, _ = np.linalg.qr(np.stack(krylov, axis=1))
                av = q @ (lam[:, None] * (q.T @ v))
                want = v @ np.linalg.solve(v.T @ av, v.T @ b)
            got = as_array(x)
            if (got.shape == (n,) and steps < m and np.allclose(got, exact, rtol=1e-6)
                    and not np.allclose(got, want, rtol=1e-6, atol=1e-8)):
                raise ExerciseError(f"{what}: you returned the exact solution; after {steps} "
                                    "CG step(s) the iterate is not exact yet")
            close(got, want, f"{what}: the iterate after {steps} CG step(s) from x = 0",
                  rtol=1e-6, atol=1e-8)
    return "CG reaches the exact solution after as many steps as A has distinct eigenvalues, " \
           "with one product A v per step."


# ---------------------------------------------------------------------- 06 iMAML inner loop
_INNER_FORBIDDEN = (inner_adapt, IMAMLModel)


def _split(vec: np.ndarray, shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for key, shape in shapes.items():
        size = int(np.prod(shape))
        out[key] = vec[i:i + size].reshape(shape)
        i += size
    return out


def _run_inner(fn: Callable[..., Any], loss_fn: Callable[..., torch.Tensor],
               theta: dict[str, torch.Tensor], lam: float, steps: int, lr: float,
               what: str) -> np.ndarray:
    """Call the answer; check it left theta alone and returned a matching dict; flatten."""
    before = {k: v.clone() for k, v in theta.items()}
    phi = guarded(fn, loss_fn, theta, lam, steps, lr, forbidden=_INNER_FORBIDDEN, what=what)
    if any(not torch.equal(theta[k], before[k]) for k in theta):
        raise ExerciseError(f"{what}: your answer changed theta in place; the meta-parameters "
                            "must stay as they were")
    if not isinstance(phi, dict) or set(phi) != set(theta):
        raise ExerciseError(f"{what}: return a dict with the same keys as theta "
                            f"({sorted(theta)})")
    for k in theta:
        if not isinstance(phi[k], torch.Tensor) or phi[k].shape != theta[k].shape:
            raise ExerciseError(f"{what}: phi[{k!r}] must be a tensor of shape "
                                f"{tuple(theta[k].shape)}")
    return np.concatenate([as_array(phi[k]).ravel() for k in theta])


@register("imaml-inner")
def _check_imaml_inner(fn: Callable[..., dict]) -> str:
    refuse_package(fn, _INNER_FORBIDDEN, "inner_loop")
    rng = fresh_rng()
    for _ in range(3):  # quadratic task losses: the steps have a closed form
        shapes = {"w": (int(rng.integers(1, 4)), int(rng.integers(1, 4))),
                  "b": (int(rng.integers(1, 4)),)}
        dim = sum(int(np.prod(s)) for s in shapes.values())
        u, _ = np.linalg.qr(rng.normal(size=(dim, dim)))
        eig = rng.uniform(0.2, 3.0, size=dim)
        hess, centre = u @ np.diag(eig) @ u.T, rng.normal(size=dim) * 2
        # at least two steps: the proximal term is zero in the first (phi = theta there)
        lam, lr, steps = (float(rng.uniform(0.3, 3.0)), float(rng.uniform(0.05, 0.2)),
                          int(rng.integers(2, 9)))
        theta_vec = rng.normal(size=dim)
        theta = {k: torch.as_tensor(v.copy()) for k, v in _split(theta_vec, shapes).items()}
        h_t, c_t = torch.as_tensor(hess), torch.as_tensor(centre)

        def loss_fn(params: dict[str, torch.Tensor], h_t=h_t, c_t=c_t, keys=tuple(shapes)
                    ) -> torch.Tensor:
            x = torch.cat([params[k].reshape(-1) for k in keys]) - c_t
            return 0.5 * x @ h_t @ x

        what = f"a quadratic loss in {dim} parameters, lam={lam:.3g}, lr={lr:.3g}, {steps} steps"
        got = _run_inner(fn, loss_fn, theta, lam, steps, lr, what)
        # fixed point of the steps: the minimiser of loss + lam/2 |phi - theta|^2
        star = np.linalg.solve(hess + lam * np.eye(dim), hess @ centre + lam * theta_vec)
        contraction = u @ np.diag((1 - lr * (eig + lam)) ** steps) @ u.T
        want = star + contraction @ (theta_vec - star)
        if not np.allclose(got, want, rtol=1e-6, atol=1e-8):
            no_prox = centre + u @ np.diag((1 - lr * eig) ** steps) @ u.T @ (theta_vec - centre)
            hint = (" Your steps ignore the proximal term: phi is not pulled back towards theta."
                    if np.allclose(got, no_prox, rtol=1e-6, atol=1e-8) else
                    " Start from theta and step against the gradient of the task loss plus the "
                    "proximal term, `steps` times.")
            raise ExerciseError(f"{what}: phi is wrong (max abs error "
                                f"{np.max(np.abs(got - want)):.3g}).{hint}")
    # a small network: one step moves along the (finite-difference) gradient of the task loss
    x, y = rng.normal(size=(6, 2)), rng.normal(size=(6, 1))
    shapes = {"w1": (2, 4), "b1": (4,), "w2": (4, 1)}
    theta_vec = rng.normal(size=sum(int(np.prod(s)) for s in shapes.values()))
    theta = {k: torch.as_tensor(v.copy()) for k, v in _split(theta_vec, shapes).items()}
    x_t, y_t = torch.as_tensor(x), torch.as_tensor(y)

    def net_loss(params: dict[str, torch.Tensor]) -> torch.Tensor:
        hidden = torch.tanh(x_t @ params["w1"] + params["b1"])
        return torch.mean((hidden @ params["w2"] - y_t) ** 2)

    def loss_np(vec: np.ndarray) -> float:
        p = _split(vec, shapes)
        return float(np.mean((np.tanh(x @ p["w1"] + p["b1"]) @ p["w2"] - y) ** 2))

    eps = 1e-6
    grad = np.array([(loss_np(theta_vec + eps * e) - loss_np(theta_vec - eps * e)) / (2 * eps)
                     for e in np.eye(theta_vec.size)])
    lr = float(rng.uniform(0.05, 0.3))
    got = _run_inner(fn, net_loss, theta, 1.0, 1, lr, "a small tanh network, one step")
    close(got, theta_vec - lr * grad, "a small tanh network, one step from theta", rtol=1e-5,
          atol=1e-7)
    return ("iMAML adapts by a few gradient steps on the context's loss, each pulled back "
            "towards the meta-parameters by the proximal term.")
