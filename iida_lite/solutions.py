"""Reference solutions of the notebooks' exercises (teachers: delete from student copies)."""

from __future__ import annotations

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
    import torch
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


def relabel_step(model, state, action, frame_skip):
    """Reference for the relabelling exercise (lives next to its check)."""
    from iida_lite.exercises_multistep import relabel_step as _ref

    return _ref(model, state, action, frame_skip)


def self_consistency(z, labels):
    """Reference for the self-consistency exercise (lives next to the analysis)."""
    from iida_lite.latent import self_consistency_solution

    return self_consistency_solution(z, labels)
