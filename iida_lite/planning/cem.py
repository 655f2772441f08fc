"""The cross-entropy method (CEM): sample actions, keep the elites, refit, repeat.

``cem(cost, low, high, ...)`` minimises ``cost`` over the box ``[low, high]`` (``(d,)`` each):

1. draw ``population`` candidates from a normal ``N(mean, std^2)`` truncated to the box
   (redrawn where they fall outside, then clipped: never a candidate outside the bounds);
2. score them (a NaN or inf cost counts as the worst possible);
3. keep the ``elites`` best, and move ``mean, std`` towards the elites' mean and std with
   smoothing ``alpha``: ``mean <- alpha * mean + (1 - alpha) * mean(elites)`` (as mbrl-lib's
   CEM; ``alpha = 0`` forgets the old distribution);
4. after ``iterations`` rounds return the best candidate ever scored and its cost.

Without ``mean``/``std`` the search starts from the box's centre with ``std = (high - low) / 4``
(mbrl-lib's initial variance ``(high - low)^2 / 16``). The paper's planner starts from the mean
and variance of the training actions instead (appendix: pass them as ``mean``, ``std``).

**Batched over goals.** With ``mean`` and ``std`` of shape ``(G, d)`` -- one row per goal --
``cost`` receives a ``(G, P, d)`` tensor and returns ``(G, P)``; every goal runs its own search
in the same tensor operations, and the result is ``(G, d)`` actions with ``(G,)`` costs.

Everything is a torch tensor op on the device of ``low``; a seeded ``torch.Generator`` makes
the search deterministic.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from iida_lite.checks import is_int, is_num


@dataclass(frozen=True)
class CEMConfig:
    """Settings of one CEM search.

    Attributes:
        population: candidates per iteration (per goal).
        elites: candidates kept to refit the distribution (at least 2: the std of one elite
            is zero and the search would stop).
        iterations: rounds of sample, score, refit.
        alpha: smoothing of the refit, in ``[0, 1)``: the weight of the old mean and std.
        min_std: floor of the std (fraction of the box width), so the search never collapses
            to a point before its last iteration.
    """

    population: int = 200
    elites: int = 20
    iterations: int = 5
    alpha: float = 0.1
    min_std: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("population", "elites", "iterations"):
            v = getattr(self, name)
            if not is_int(v) or v < 1:
                raise ValueError(f"CEMConfig.{name} must be a positive int; got {v!r}")
        if self.elites < 2:
            raise ValueError(f"CEMConfig.elites must be at least 2 (the std of one elite is "
                             f"zero); got {self.elites}")
        if self.elites > self.population:
            raise ValueError(f"CEMConfig.elites ({self.elites}) cannot exceed population "
                             f"({self.population})")
        if not is_num(self.alpha) or not 0 <= self.alpha < 1:
            raise ValueError(f"CEMConfig.alpha must lie in [0, 1); got {self.alpha!r}")
        if not is_num(self.min_std) or self.min_std < 0:
            raise ValueError(f"CEMConfig.min_std must be >= 0; got {self.min_std!r}")


def _as_box(low: Any, high: Any) -> tuple[torch.Tensor, torch.Tensor]:
    lo = torch.as_tensor(low, dtype=torch.float64)
    hi = torch.as_tensor(high, dtype=torch.float64, device=lo.device)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.numel() == 0:
        raise ValueError(f"low and high must be 1-D of the same length d >= 1; got shapes "
                         f"{tuple(lo.shape)} and {tuple(hi.shape)}")
    if not (torch.isfinite(lo).all() and torch.isfinite(hi).all()) or bool((hi <= lo).any()):
        raise ValueError(f"need finite bounds with low < high in every dimension; got low "
                         f"{lo.tolist()}, high {hi.tolist()}")
    return lo, hi


def cem(cost: Callable[[torch.Tensor], torch.Tensor], low: Any, high: Any, mean: Any = None,
        std: Any = None, *, population: int = 200, elites: int = 20, iterations: int = 5,
        alpha: float = 0.1, seed: int = 0, min_std: float = 1e-3,
        return_history: bool = False) -> Any:
    """Minimise ``cost`` over the box ``[low, high]`` by CEM (see the module docstring).

    Args:
        cost: ``(P, d) -> (P,)``, or ``(G, P, d) -> (G, P)`` when ``mean`` has shape ``(G, d)``.
        low, high: ``(d,)`` bounds of every action dimension.
        mean, std: initial distribution, ``(d,)`` or ``(G, d)`` (default: the box's centre and
            a quarter of its width).
        population, elites, iterations, alpha, min_std: as ``CEMConfig``.
        seed: seeds the candidate draws (same seed, same search).
        return_history: also return every iteration's candidates and costs.

    Returns:
        ``(best, best_cost)``: ``(d,)`` and a 0-d tensor, or ``(G, d)`` and ``(G,)``. With
        ``return_history`` a third element, a list over iterations of ``(candidates, costs)``
        (``(G, P, d)`` and ``(G, P)``; ``G = 1`` for an unbatched search).
    """
    CEMConfig(population, elites, iterations, alpha, min_std)  # validates
    lo, hi = _as_box(low, high)
    d = lo.numel()
    batched = mean is not None and torch.as_tensor(mean).ndim == 2
    mu = (0.5 * (lo + hi)).expand(1, d).clone() if mean is None else torch.as_tensor(
        mean, dtype=torch.float64, device=lo.device).reshape(-1, d).clone()
    g = mu.shape[0]
    sd = ((hi - lo) / 4).expand(g, d).clone() if std is None else torch.as_tensor(
        std, dtype=torch.float64, device=lo.device).reshape(-1, d).expand(g, d).clone()
    if not (torch.isfinite(mu).all() and torch.isfinite(sd).all()) or bool((sd < 0).any()):
        raise ValueError("mean and std must be finite and std >= 0")
    mu = torch.minimum(torch.maximum(mu, lo), hi)
    floor = min_std * (hi - lo)
    gen = torch.Generator(device=lo.device).manual_seed(int(seed))
    best = mu.clone()
    best_cost = torch.full((g,), float("inf"), dtype=torch.float64, device=lo.device)
    history = []
    for _ in range(iterations):
        sd = torch.maximum(sd, floor)
        x = mu[:, None, :] + sd[:, None, :] * torch.randn(g, population, d, generator=gen,
                                                          dtype=torch.float64, device=lo.device)
        for _redraw in range(8):  # truncate: redraw what fell outside, then clip the rest
            out = (x < lo) | (x > hi)
            if not bool(out.any()):
                break
            fresh = mu[:, None, :] + sd[:, None, :] * torch.randn(
                g, population, d, generator=gen, dtype=torch.float64, device=lo.device)
            x = torch.where(out, fresh, x)
        x = torch.minimum(torch.maximum(x, lo), hi)
        c = cost(x if batched else x[0])
        c = torch.as_tensor(c, dtype=torch.float64, device=lo.device).reshape(g, population)
        c = torch.where(torch.isfinite(c), c, torch.full_like(c, float("inf")))
        if return_history:
            history.append((x.clone(), c.clone()))
        order = torch.argsort(c, dim=1)
        top = torch.gather(x, 1, order[:, :elites, None].expand(g, elites, d))
        better = c.gather(1, order[:, :1])[:, 0] < best_cost
        best = torch.where(better[:, None], top[:, 0], best)
        best_cost = torch.where(better, c.gather(1, order[:, :1])[:, 0], best_cost)
        mu = alpha * mu + (1 - alpha) * top.mean(dim=1)
        sd = alpha * sd + (1 - alpha) * top.std(dim=1)
    out = (best, best_cost) if batched else (best[0], best_cost[0])
    return (*out, history) if return_history else out
