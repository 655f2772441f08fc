"""The cross-entropy method (CEM): sample actions, keep the elites, refit, repeat.

``cem(cost, low, high, ...)`` minimises ``cost`` over the box ``[low, high]`` (``(d,)`` each):

1. draw ``population`` candidates from a normal ``N(mean, std^2)`` truncated to the box
   (redrawn where they fall outside, then clipped: never a candidate outside the bounds);
2. score them (a NaN or inf cost counts as the worst possible; a search in which no candidate
   ever had a finite cost raises ``NoFiniteCostError`` instead of returning its start);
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

from iida_lite.checks import ArgumentError, count, float_array, is_num
from iida_lite.checks import seed as check_seed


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
            count(f"CEMConfig.{name}", getattr(self, name))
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


class NoFiniteCostError(ValueError):
    """Every candidate a CEM search scored had a NaN or infinite cost."""


def _as_tensor(name: str, value: Any, device: torch.device | None) -> torch.Tensor:
    """``value`` as a float64 tensor on ``device``; ``ArgumentError`` naming ``name`` when it
    is not an array of numbers."""
    if isinstance(value, torch.Tensor):
        return value.to(dtype=torch.float64, device=device)
    return torch.as_tensor(float_array(name, value), device=device)


def _as_box(low: Any, high: Any) -> tuple[torch.Tensor, torch.Tensor]:
    lo = _as_tensor("low", low, low.device if isinstance(low, torch.Tensor) else None)
    hi = _as_tensor("high", high, lo.device)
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
    if not callable(cost):
        raise ArgumentError(f"cost must be a callable (P, d) -> (P,); got {cost!r}")
    seed = check_seed("seed", seed, limit=2**64)  # torch.Generator's range
    lo, hi = _as_box(low, high)
    d = lo.numel()
    m = None if mean is None else _as_tensor("mean", mean, lo.device)
    if m is not None and (m.ndim not in (1, 2) or m.shape[-1] != d or m.numel() == 0):
        raise ArgumentError(f"mean must have shape (d,) = ({d},) or (G, {d}) (one row per "
                            f"goal), d as low and high; got shape {tuple(m.shape)}")
    batched = m is not None and m.ndim == 2
    mu = (0.5 * (lo + hi)).expand(1, d).clone() if m is None else m.reshape(-1, d).clone()
    g = mu.shape[0]
    if std is None:
        sd = ((hi - lo) / 4).expand(g, d).clone()
    else:
        s = _as_tensor("std", std, lo.device)
        if s.shape not in ((d,), (1, d), (g, d)):
            want = f"({d},)" + (f", (1, {d}) or ({g}, {d}) as mean" if batched else "")
            raise ArgumentError(f"std must have shape {want}; got shape {tuple(s.shape)}")
        sd = s.reshape(-1, d).expand(g, d).clone()
    if not (torch.isfinite(mu).all() and torch.isfinite(sd).all()) or bool((sd < 0).any()):
        raise ValueError("mean and std must be finite and std >= 0")
    mu = torch.minimum(torch.maximum(mu, lo), hi)
    floor = min_std * (hi - lo)
    gen = torch.Generator(device=lo.device).manual_seed(seed)
    want = (g, population) if batched else (population,)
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
        c = torch.as_tensor(cost(x if batched else x[0]), dtype=torch.float64,
                            device=lo.device)
        if tuple(c.shape) != want:
            shown = (f"({g}, {population}, {d})" if batched else f"({population}, {d})")
            raise ArgumentError(f"cost must return one cost per candidate: shape {want} for "
                                f"candidates of shape {shown}; got shape {tuple(c.shape)}")
        c = c.reshape(g, population)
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
    never = ~torch.isfinite(best_cost)
    if bool(never.any()):
        which = "" if not batched else f" for goal(s) {torch.nonzero(never)[:, 0].tolist()}"
        raise NoFiniteCostError(f"cost was NaN or inf for every candidate of every iteration"
                                f"{which} ({iterations} x {population} candidates): nothing to "
                                "choose; check the cost function (and the model behind it)")
    out = (best, best_cost) if batched else (best[0], best_cost[0])
    return (*out, history) if return_history else out
