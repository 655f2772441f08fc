"""Known wrong answers of every exercise: mistakes a real student plausibly makes (instructor
only, like the hidden tests).

``WRONG_ANSWERS[exercise][label]`` is an answer of the right kind and signature (a function, or
a class for ``mean-encoder``) that is wrong in one specific way. ``tests/test_hidden_audit.py``
checks that each of them fails the exercise's hidden test (``hidden_tests/<name>.py``) for
several values of ``HIDDEN_SEED``, while the reference answer passes: a hidden test that lets a
known mistake through must be strengthened. Each answer is a copy of the reference logic with
the mistake written in (none imports ``iida_lite.course.solutions``).
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from torch import nn

G = 9.81


# ---------------------------------------------------------------------- 00 slide distance
def _slide_missing_square(v, mu):
    return v / (2 * mu * G)


def _slide_no_half(v, mu):
    return v**2 / (mu * G)


def _slide_mu_upstairs(v, mu):
    return mu * v**2 / (2 * G)


# ---------------------------------------------------------------------- 01 ribbon sampler
def _ribbon_global_rng(allowed, n_ribbons, low, high, n, rng):
    stripe = np.random.choice(np.asarray(allowed), size=n)  # noqa: NPY002 - ignores `rng`
    return low + (stripe + np.random.random(n)) / n_ribbons * (high - low)  # noqa: NPY002


def _ribbon_one_offset(allowed, n_ribbons, low, high, n, rng):
    stripe = rng.choice(np.asarray(allowed), size=n)
    return low + (stripe + rng.random()) / n_ribbons * (high - low)  # one offset for all


def _ribbon_position_not_stripe(allowed, n_ribbons, low, high, n, rng):
    stripe = rng.integers(0, len(allowed), size=n)  # a position in `allowed`, not a stripe
    return low + (stripe + rng.random(n)) / n_ribbons * (high - low)


def _ribbon_unscaled(allowed, n_ribbons, low, high, n, rng):
    stripe = rng.choice(np.asarray(allowed), size=n)
    return low + (stripe + rng.random(n)) / n_ribbons  # forgets the width high - low


# ---------------------------------------------------------------------- 02 context sampler
def _context_query_included(env_ids, query, n, rng):
    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
    return rng.choice(pool, size=n, replace=False)


def _context_drops_first(env_ids, query, n, rng):
    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])[1:]  # drops a member, not q
    return rng.choice(pool, size=n, replace=False)


def _context_positions(env_ids, query, n, rng):
    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
    pool = pool[pool != query]
    return rng.choice(len(pool), size=n, replace=False)  # positions in the pool, not indices


def _context_with_replacement(env_ids, query, n, rng):
    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
    pool = pool[pool != query]
    return rng.choice(pool, size=n)


def _context_first_n(env_ids, query, n, rng):
    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
    return pool[pool != query][:n]  # always the same ones, not random


# ---------------------------------------------------------------------- 03 mean encoder
class _PointEncoder(nn.Module):
    """The right network; subclasses get the pooling wrong."""

    def __init__(self, context_dim, latent_dim=8, hidden=256):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(context_dim, hidden), nn.ReLU(),
                                 nn.Linear(hidden, latent_dim))


class SumPoolEncoder(_PointEncoder):
    def forward(self, context):
        return self.net(context).sum(dim=1)


class MaxPoolEncoder(_PointEncoder):
    def forward(self, context):
        return self.net(context).max(dim=1).values


class PoolThenNetworkEncoder(_PointEncoder):
    def forward(self, context):
        return self.net(context.mean(dim=1))  # averages the raw points, then one network


class LinearPointEncoder(nn.Module):
    def __init__(self, context_dim, latent_dim=8, hidden=256):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(context_dim, hidden),  # no ReLU
                                 nn.Linear(hidden, latent_dim))

    def forward(self, context):
        return self.net(context).mean(dim=1)


# ---------------------------------------------------------------------- 03 IIDA's loss
def _loss(g, f, norm, s, a, s_next, context, *, encode="normalised", pool="mean",
          units="normalised"):
    """IIDA's loss with one mistake chosen by keyword (each default is the right choice):
    ``encode`` "raw" feeds the encoder raw points, "with_query" leaks the query's own transition
    into the context; ``pool`` "sum" sums the points; ``units`` "metres" scores the prediction
    in raw units."""
    if encode == "with_query":
        context = torch.cat([context, torch.cat([s, a, s_next], dim=-1)[:, None]], dim=1)
    points = g(context if encode == "raw" else norm.context(context))
    z = points.sum(dim=1) if pool == "sum" else points.mean(dim=1)
    y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
    if units == "metres":
        return torch.mean((s + norm.d_mean + norm.d_std * y - s_next) ** 2)
    return torch.mean((y - norm.target(s, s_next)) ** 2)


def _loss_raw_units(g, f, norm, s, a, s_next, context):
    return _loss(g, f, norm, s, a, s_next, context, units="metres")


def _loss_raw_context(g, f, norm, s, a, s_next, context):
    return _loss(g, f, norm, s, a, s_next, context, encode="raw")


def _loss_sum_pool(g, f, norm, s, a, s_next, context):
    return _loss(g, f, norm, s, a, s_next, context, pool="sum")


def _loss_query_in_context(g, f, norm, s, a, s_next, context):
    return _loss(g, f, norm, s, a, s_next, context, encode="with_query")


# ---------------------------------------------------------------------- 04 order spread
def _order_preds(model, s, a, context, n_orders, rng):
    n = context.shape[1]
    with torch.no_grad():
        return torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n))])
                            for _ in range(n_orders)])


def _spread_variance(model, s, a, context, n_orders, rng):
    return float(_order_preds(model, s, a, context, n_orders, rng).var(dim=0).mean())


def _spread_population_std(model, s, a, context, n_orders, rng):
    preds = _order_preds(model, s, a, context, n_orders, rng)
    return float(preds.std(dim=0, correction=0).mean())


def _spread_one_order(model, s, a, context, n_orders, rng):
    perm = torch.as_tensor(rng.permutation(context.shape[1]))  # drawn once, reused
    with torch.no_grad():
        preds = torch.stack([model(s, a, context[:, perm]) for _ in range(n_orders)])
    return float(preds.std(dim=0).mean())


def _spread_over_queries(model, s, a, context, n_orders, rng):
    return float(_order_preds(model, s, a, context, n_orders, rng).std(dim=1).mean())


def _spread_global_rng(model, s, a, context, n_orders, rng):
    n = context.shape[1]
    with torch.no_grad():
        preds = torch.stack([model(s, a, context[:, torch.randperm(n)])
                             for _ in range(n_orders)])
    return float(preds.std(dim=0).mean())


# ---------------------------------------------------------------------- 04 LSTM encoder
def _lstm_first_layer(lstm, head, no_context, context):
    if context.shape[1] == 0:
        return no_context.expand(context.shape[0], -1)
    _, (h_n, _) = lstm(context)
    return head(h_n[0])


def _lstm_cell_state(lstm, head, no_context, context):
    if context.shape[1] == 0:
        return no_context.expand(context.shape[0], -1)
    _, (_, c_n) = lstm(context)
    return head(c_n[-1])


def _lstm_zeros_when_empty(lstm, head, no_context, context):
    if context.shape[1] == 0:
        return torch.zeros(context.shape[0], no_context.shape[0])
    _, (h_n, _) = lstm(context)
    return head(h_n[-1])


def _lstm_mean_outputs(lstm, head, no_context, context):
    if context.shape[1] == 0:
        return no_context.expand(context.shape[0], -1)
    out, _ = lstm(context)
    return head(out.mean(dim=1))


# ---------------------------------------------------------------------- 05 attention weights
def _attention_over_d(q, k):
    return torch.softmax(q @ k.transpose(-1, -2) / q.shape[-1], dim=-1)


def _attention_unscaled(q, k):
    return torch.softmax(q @ k.transpose(-1, -2), dim=-1)


def _attention_over_queries(q, k):
    return torch.softmax(q @ k.transpose(-1, -2) / q.shape[-1] ** 0.5, dim=-2)


def _attention_keys_first(q, k):
    return torch.softmax(k @ q.transpose(-1, -2) / q.shape[-1] ** 0.5, dim=-1)


# ---------------------------------------------------------------------- 05 set attention
def _set_attention(embed, wq, wk, wv, head, context, scale="sqrt", axis=-1, pool="mean"):
    x = embed(context)
    d = x.shape[-1]
    scores = wq(x) @ wk(x).transpose(-1, -2)
    scores = scores / {"sqrt": d**0.5, "d": d, "none": 1.0}[scale]
    h = torch.softmax(scores, dim=axis) @ wv(x)
    return head(h.mean(dim=1) if pool == "mean" else h.sum(dim=1))


def _set_unscaled(embed, wq, wk, wv, head, context):
    return _set_attention(embed, wq, wk, wv, head, context, scale="none")


def _set_over_d(embed, wq, wk, wv, head, context):
    return _set_attention(embed, wq, wk, wv, head, context, scale="d")


def _set_sum_pool(embed, wq, wk, wv, head, context):
    return _set_attention(embed, wq, wk, wv, head, context, pool="sum")


def _set_over_queries(embed, wq, wk, wv, head, context):
    return _set_attention(embed, wq, wk, wv, head, context, axis=-2)


# ---------------------------------------------------------------------- 06 conjugate gradient
def _cg(matvec, b, steps, extra=0, conjugate=True, update_rr=True):
    x = torch.zeros_like(b)
    r = b.clone()
    p = r.clone()
    rr = r @ r
    for _ in range(steps + extra):
        ap = matvec(p)
        alpha = rr / (p @ ap)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r @ r
        if rr_new.sqrt() < 1e-12:
            break
        p = r + (rr_new / rr) * p if conjugate else r.clone()
        if update_rr:
            rr = rr_new
    return x


def _cg_one_short(matvec, b, steps):
    return _cg(matvec, b, steps, extra=-1)


def _cg_one_extra(matvec, b, steps):
    return _cg(matvec, b, steps, extra=1)


def _cg_steepest_descent(matvec, b, steps):
    return _cg(matvec, b, steps, conjugate=False)


def _cg_stale_rr(matvec, b, steps):
    return _cg(matvec, b, steps, update_rr=False)


# ---------------------------------------------------------------------- 06 iMAML inner loop
def _inner(loss_fn, theta, lam, steps, lr, prox=1.0):
    phi = {k: v.detach().clone() for k, v in theta.items()}
    for _ in range(steps):
        leaves = {k: v.requires_grad_(True) for k, v in phi.items()}
        grads = torch.autograd.grad(loss_fn(leaves), list(leaves.values()))
        with torch.no_grad():
            phi = {k: leaves[k] - lr * (gk + prox * lam * (leaves[k] - theta[k]))
                   for (k, gk) in zip(leaves, grads, strict=True)}
    return {k: v.detach() for k, v in phi.items()}


def _inner_no_prox(loss_fn, theta, lam, steps, lr):
    return _inner(loss_fn, theta, lam, steps, lr, prox=0.0)


def _inner_prox_without_half(loss_fn, theta, lam, steps, lr):
    return _inner(loss_fn, theta, lam, steps, lr, prox=2.0)  # grad of lam |phi - theta|^2


def _inner_prox_sign(loss_fn, theta, lam, steps, lr):
    return _inner(loss_fn, theta, lam, steps, lr, prox=-1.0)  # pushed away from theta


def _inner_one_short(loss_fn, theta, lam, steps, lr):
    return _inner(loss_fn, theta, lam, steps - 1, lr)


# ---------------------------------------------------------------------- 07 relabel one step
def _relabel(model, state, action, frame_skip, skip=None, qvel=True, ctrl=True):
    data = mujoco.MjData(model)
    data.qpos[:] = state[:model.nq]
    if qvel:
        data.qvel[:] = state[model.nq:]
    if ctrl:
        data.ctrl[:] = action
    for _ in range(frame_skip if skip is None else skip):
        mujoco.mj_step(model, data)
    return np.concatenate([data.qpos, data.qvel])


def _relabel_one_step(model, state, action, frame_skip):
    return _relabel(model, state, action, frame_skip, skip=1)


def _relabel_no_qvel(model, state, action, frame_skip):
    return _relabel(model, state, action, frame_skip, qvel=False)


def _relabel_no_ctrl(model, state, action, frame_skip):
    return _relabel(model, state, action, frame_skip, ctrl=False)


# ---------------------------------------------------------------------- 08 context-free floor
def _floor_sample_variance(next_states):
    return float(np.asarray(next_states, dtype=float).var(axis=0, ddof=1).mean())


def _floor_wrong_axis(next_states):
    return float(np.asarray(next_states, dtype=float).var(axis=1).mean())


def _floor_std(next_states):
    return float(np.asarray(next_states, dtype=float).std(axis=0).mean())


def _floor_total_variance(next_states):
    return float(np.asarray(next_states, dtype=float).var())


# ---------------------------------------------------------------------- 09 self-consistency
def _distances(z):
    z = np.asarray(z, dtype=float)
    return np.sqrt(((z[:, None, :] - z[None, :, :]) ** 2).sum(axis=-1))


def _sc_self_included(z, labels):
    labels = np.asarray(labels)
    return float(np.mean(labels[_distances(z).argmin(axis=1)] == labels))


def _sc_farthest(z, labels):
    labels = np.asarray(labels)
    return float(np.mean(labels[_distances(z).argmax(axis=1)] == labels))


def _sc_count(z, labels):
    labels = np.asarray(labels)
    d = _distances(z)
    np.fill_diagonal(d, np.inf)
    return float(np.sum(labels[d.argmin(axis=1)] == labels))


# ---------------------------------------------------------------------- 10 CEM update
def _cem(candidates, costs, mean, std, n_elites, alpha, smooth=True, worst=False, ddof=1,
         swap=False, plain=False):
    order = np.argsort(costs if plain else np.where(np.isfinite(costs), costs, np.inf))
    if worst:
        order = order[::-1]
    elite = np.asarray(candidates)[order[:n_elites]]
    a = (1 - alpha if swap else alpha) if smooth else 0.0
    return (a * mean + (1 - a) * elite.mean(axis=0),
            a * std + (1 - a) * elite.std(axis=0, ddof=ddof))


def _cem_unsmoothed(candidates, costs, mean, std, n_elites, alpha):
    return _cem(candidates, costs, mean, std, n_elites, alpha, smooth=False)


def _cem_worst(candidates, costs, mean, std, n_elites, alpha):
    return _cem(candidates, costs, mean, std, n_elites, alpha, worst=True)


def _cem_population_std(candidates, costs, mean, std, n_elites, alpha):
    return _cem(candidates, costs, mean, std, n_elites, alpha, ddof=0)


def _cem_alpha_swapped(candidates, costs, mean, std, n_elites, alpha):
    return _cem(candidates, costs, mean, std, n_elites, alpha, swap=True)


def _cem_plain_sort(candidates, costs, mean, std, n_elites, alpha):
    return _cem(candidates, costs, mean, std, n_elites, alpha, plain=True)  # -inf ranks first


WRONG_ANSWERS: dict[str, dict[str, object]] = {
    "slide-distance": {"missing-square": _slide_missing_square,
                       "no-half": _slide_no_half,
                       "friction-in-numerator": _slide_mu_upstairs},
    "ribbon-sample": {"global-rng": _ribbon_global_rng,
                      "one-offset-for-all": _ribbon_one_offset,
                      "position-not-stripe": _ribbon_position_not_stripe,
                      "width-not-scaled": _ribbon_unscaled},
    "context-sampler": {"query-included": _context_query_included,
                        "off-by-one-drops-first-member": _context_drops_first,
                        "positions-not-indices": _context_positions,
                        "with-replacement": _context_with_replacement,
                        "first-n-not-random": _context_first_n},
    "mean-encoder": {"sum-pooling": SumPoolEncoder,
                     "max-pooling": MaxPoolEncoder,
                     "pool-then-network": PoolThenNetworkEncoder,
                     "linear-point-network": LinearPointEncoder},
    "iida-loss": {"raw-units": _loss_raw_units,
                  "unnormalised-context": _loss_raw_context,
                  "sum-pooling": _loss_sum_pool,
                  "query-in-context": _loss_query_in_context},
    "order-spread": {"variance-not-std": _spread_variance,
                     "one-order-reused": _spread_one_order,
                     "std-over-queries": _spread_over_queries,
                     "global-rng": _spread_global_rng,
                     "population-std": _spread_population_std},
    "lstm-encoder": {"first-layer": _lstm_first_layer,
                     "cell-state": _lstm_cell_state,
                     "zeros-when-empty": _lstm_zeros_when_empty,
                     "mean-of-outputs": _lstm_mean_outputs},
    "attention-weights": {"scale-1/d": _attention_over_d,
                          "unscaled": _attention_unscaled,
                          "softmax-over-queries": _attention_over_queries,
                          "keys-times-queries": _attention_keys_first},
    "set-attention": {"unscaled": _set_unscaled,
                      "scale-1/d": _set_over_d,
                      "sum-pooling": _set_sum_pool,
                      "softmax-over-queries": _set_over_queries},
    "conjugate-gradient": {"one-step-short": _cg_one_short,
                           "one-step-extra": _cg_one_extra,
                           "steepest-descent": _cg_steepest_descent,
                           "stale-residual-norm": _cg_stale_rr},
    "imaml-inner": {"no-proximal-term": _inner_no_prox,
                    "proximal-without-half": _inner_prox_without_half,
                    "proximal-sign-flipped": _inner_prox_sign,
                    "one-step-short": _inner_one_short},
    "relabel-step": {"one-mj-step": _relabel_one_step,
                     "forgets-qvel": _relabel_no_qvel,
                     "forgets-ctrl": _relabel_no_ctrl},
    "context-free-floor": {"sample-variance": _floor_sample_variance,
                           "wrong-axis": _floor_wrong_axis,
                           "std-not-variance": _floor_std,
                           "total-variance": _floor_total_variance},
    "self-consistency": {"self-included": _sc_self_included,
                         "farthest-neighbour": _sc_farthest,
                         "count-not-fraction": _sc_count},
    "cem-update": {"unsmoothed": _cem_unsmoothed,
                   "worst-elites": _cem_worst,
                   "population-std": _cem_population_std,
                   "alpha-swapped": _cem_alpha_swapped,
                   "plain-sort": _cem_plain_sort},
}
