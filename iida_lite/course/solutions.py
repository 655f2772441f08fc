"""Reference solutions of the notebooks' exercises.

Teachers: hand out ``python -m iida_lite course export``'s ``student/`` folder, which comes
without this module and without any bytecode of it; do not delete this file from a copy by hand
(a ``__pycache__`` copy of it may stay behind). The package imports it only through
``exercise_kit.load_solutions``, which writes no bytecode.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch


def self_consistency(z, labels):
    """Reference solution of the "self-consistency" exercise (the paper's definition).

    ``z (n, d)``, ``labels (n,)`` -> fraction of latents whose nearest other latent (Euclidean,
    self excluded) has the same label.
    """
    z = np.asarray(z, dtype=float)
    labels = np.asarray(labels)
    d = np.sqrt(((z[:, None, :] - z[None, :, :]) ** 2).sum(axis=-1))  # (n, n)
    np.fill_diagonal(d, np.inf)  # a latent is not its own neighbour
    return float(np.mean(labels[d.argmin(axis=1)] == labels))


def relabel_step(model: mujoco.MjModel, state: np.ndarray, action: np.ndarray,
                 frame_skip: int) -> np.ndarray:
    """Next raw state of one control step under ``model``.

    Args:
        model: a compiled body (one environment).
        state: ``(nq + nv,)`` raw state ``qpos ⊕ qvel``.
        action: ``(nu,)`` control, held for the whole control step.
        frame_skip: physics steps per control step.

    Returns:
        ``(nq + nv,)`` the state ``qpos ⊕ qvel`` after ``frame_skip`` calls of ``mj_step``.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = state[:model.nq]
    data.qvel[:] = state[model.nq:]
    data.ctrl[:] = action
    for _ in range(frame_skip):
        mujoco.mj_step(model, data)
    return np.concatenate([data.qpos, data.qvel])


G = 9.81


def slide_distance(v: float, mu: float) -> float:
    """Distance (m) a puck released at speed ``v`` (m/s) slides under friction ``mu``."""
    return v**2 / (2 * mu * G)


def ribbon_sample(allowed, n_ribbons, low, high, n, rng):
    """``n`` values of one parameter in ``[low, high]`` drawn from the ``allowed`` stripes."""
    import numpy as np

    stripe = rng.choice(np.asarray(allowed), size=n)
    return low + (stripe + rng.random(n)) / n_ribbons * (high - low)


def context_sampler(env_ids, query, n, rng):
    """Indices of ``n`` transitions of the query's environment, excluding the query."""
    import numpy as np

    pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
    pool = pool[pool != query]
    return rng.choice(pool, size=n, replace=False)


def _mean_encoder():
    from torch import nn

    class MeanEncoderSolution(nn.Module):
        """z = mean_i W2 relu(W1 x_i); context (B, N, c) -> z (B, latent_dim)."""

        def __init__(self, context_dim, latent_dim=8, hidden=256):
            super().__init__()
            self.net = nn.Sequential(nn.Linear(context_dim, hidden), nn.ReLU(),
                                     nn.Linear(hidden, latent_dim))

        def forward(self, context: torch.Tensor) -> torch.Tensor:
            return self.net(context).mean(dim=1)

    return MeanEncoderSolution


mean_encoder = _mean_encoder()


def order_spread(model, s, a, context, n_orders, rng):
    """Mean std of predictions over ``n_orders`` random orders of the context points."""
    import torch

    n = context.shape[1]
    with torch.no_grad():
        preds = torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n))])
                             for _ in range(n_orders)])
    return float(preds.std(dim=0).mean())


def attention_weights(q, k):
    """softmax(q k^T / sqrt(d)) over the last axis; (B, N, d) x2 -> (B, N, N)."""
    import torch

    return torch.softmax(q @ k.transpose(-1, -2) / q.shape[-1] ** 0.5, dim=-1)


def conjugate_gradient(matvec, b, steps):
    """Solve A x = b (A SPD, given as ``matvec``) by ``steps`` CG iterations from x = 0."""
    import torch

    x = torch.zeros_like(b)
    r = b.clone()
    p = r.clone()
    rr = r @ r
    for _ in range(steps):
        ap = matvec(p)
        alpha = rr / (p @ ap)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r @ r
        if rr_new.sqrt() < 1e-12:
            break
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def iida_loss(g, f, norm, s, a, s_next, context):
    """IIDA's training loss for one batch (scalar tensor).

    ``g``: per-point encoder ``(..., 2ds+da) -> (..., latent)``; ``f``: dynamics network
    ``(B, ds+da+latent) -> (B, ds)``; ``norm``: the model's ``Normalizer``; ``s (B, ds)``,
    ``a (B, da)``, ``s_next (B, ds)``, raw ``context (B, N, 2ds+da)``.
    """
    z = g(norm.context(context)).mean(dim=1)  # encode every point, average: (B, latent)
    y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))  # normalised change
    return torch.mean((y - norm.target(s, s_next)) ** 2)


def lstm_encoder(lstm, head, no_context, context):
    """z (B, latent) of an LSTM encoder: the top layer's last hidden state, projected by
    ``head``; the ``no_context`` vector (latent,) for every query when ``N = 0``."""
    if context.shape[1] == 0:
        return no_context.expand(context.shape[0], -1)
    _, (h_n, _) = lstm(context)  # h_n: (num_layers, B, hidden)
    return head(h_n[-1])


def set_attention(embed, wq, wk, wv, head, context):
    """z (B, latent) of a one-head self-attention set encoder without positions, mean pooled."""
    x = embed(context)  # (B, N, d)
    q, k, v = wq(x), wk(x), wv(x)
    alpha = torch.softmax(q @ k.transpose(-1, -2) / x.shape[-1] ** 0.5, dim=-1)  # (B, N, N)
    return head((alpha @ v).mean(dim=1))


def imaml_inner(loss_fn, theta, lam, steps, lr):
    """iMAML's inner loop: ``steps`` gradient steps on ``loss_fn(phi) + lam/2 |phi - theta|^2``
    from ``phi = theta``; ``theta`` and the result are dicts of tensors."""
    phi = {k: v.detach().clone() for k, v in theta.items()}
    for _ in range(steps):
        leaves = {k: v.requires_grad_(True) for k, v in phi.items()}
        grads = torch.autograd.grad(loss_fn(leaves), list(leaves.values()))
        with torch.no_grad():
            phi = {k: leaves[k] - lr * (gk + lam * (leaves[k] - theta[k]))
                   for (k, gk) in zip(leaves, grads, strict=True)}
    return {k: v.detach() for k, v in phi.items()}


def context_free_floor(next_states):
    """Reference: ``next_states (E, M, ds)`` -> mean over (s, a) and dimensions of the variance
    of s' across the E environments."""
    import numpy as np

    return float(np.asarray(next_states, dtype=float).var(axis=0).mean())


def cem_update(candidates, costs, mean, std, n_elites, alpha):
    """Reference: the smoothed refit of CEM's sampling distribution to its elites."""
    import numpy as np

    order = np.argsort(np.where(np.isfinite(costs), costs, np.inf))  # failures last
    elite = np.asarray(candidates)[order[:n_elites]]
    return (alpha * mean + (1 - alpha) * elite.mean(axis=0),
            alpha * std + (1 - alpha) * elite.std(axis=0, ddof=1))
