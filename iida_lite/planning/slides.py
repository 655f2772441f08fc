"""Choosing a slide with CEM: the action that a dynamics model (or the simulator) says will stop
the object on the goal.

The robot's feasible actions are not a box: the allowed velocity ``[v_min, v_max(angle)]``
depends on the angle (``v_max`` is linear between knots, measured per object). CEM searches a
box instead, ``u = (angle, fraction)`` in ``[angle_min, angle_max] x [0, 1]``, and

    velocity = v_min + fraction * (v_max(angle) - v_min),

so every candidate is feasible (``VelocityBox``). The cost of a candidate is the distance (m)
between the predicted end position and the goal. A search whose best predicted miss exceeds
``miss_threshold`` (5 cm, the success radius) is run again with a fresh seed, up to ``retries``
times, and the best plan of all runs is kept (the paper's appendix: "retry when the predicted
end is more than 5 cm from the goal").

Shapes: ``G`` goals, ``P`` candidates, ``N`` context points of width ``2 ds + da = 6``; positions
in m, angles in rad, velocities in m/s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from iida_lite.checks import is_int, is_num
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.planning.cem import CEMConfig, cem


@dataclass(frozen=True)
class VelocityBox:
    """The feasible actions of one object: an angle interval and angle-dependent speeds.

    Attributes:
        angle_min, angle_max: push angles (rad), an interval that never wraps.
        v_min: lowest velocity (m/s).
        v_max_angles, v_max_values: knots of ``v_max(angle)`` (linear between them, constant
            beyond), m/s.
    """

    angle_min: float
    angle_max: float
    v_min: float
    v_max_angles: tuple[float, ...]
    v_max_values: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.angle_min < self.angle_max:
            raise ValueError(f"need angle_min < angle_max; got {self.angle_min}, "
                             f"{self.angle_max}")
        if len(self.v_max_angles) != len(self.v_max_values) or not self.v_max_angles:
            raise ValueError("v_max_angles and v_max_values need the same number (>= 1) of knots")
        if not 0 < self.v_min <= min(self.v_max_values):
            raise ValueError(f"need 0 < v_min <= every v_max knot; got {self.v_min}, "
                             f"{self.v_max_values}")

    @classmethod
    def from_limits(cls, limits: Any) -> VelocityBox:
        """The box of anything with the fields of ``iida_lite.robot.SlideLimits``."""
        return cls(float(limits.angle_min), float(limits.angle_max), float(limits.v_min),
                   tuple(float(v) for v in limits.v_max_angles),
                   tuple(float(v) for v in limits.v_max_values))

    @property
    def low(self) -> torch.Tensor:
        return torch.tensor([self.angle_min, 0.0], dtype=torch.float64)

    @property
    def high(self) -> torch.Tensor:
        return torch.tensor([self.angle_max, 1.0], dtype=torch.float64)

    def v_max(self, angle: torch.Tensor) -> torch.Tensor:
        """``v_max`` at ``angle`` (any shape), linear between the knots."""
        xp = torch.tensor(self.v_max_angles, dtype=torch.float64, device=angle.device)
        fp = torch.tensor(self.v_max_values, dtype=torch.float64, device=angle.device)
        if len(xp) == 1:
            return fp[0].expand_as(angle).clone()
        a = angle.clamp(xp[0], xp[-1])
        k = torch.searchsorted(xp, a.contiguous()).clamp(1, len(xp) - 1)
        w = (a - xp[k - 1]) / (xp[k] - xp[k - 1])
        return fp[k - 1] + w * (fp[k] - fp[k - 1])

    def to_action(self, u: torch.Tensor) -> torch.Tensor:
        """``(..., 2)`` search points ``(angle, fraction)`` -> actions ``(angle, velocity)``."""
        angle, frac = u[..., 0], u[..., 1]
        vel = self.v_min + frac * (self.v_max(angle) - self.v_min)
        return torch.stack([angle, vel], dim=-1)

    def to_search(self, actions: Any) -> torch.Tensor:
        """The inverse of ``to_action`` (``(..., 2)``), fractions clipped into ``[0, 1]``."""
        a = torch.as_tensor(actions, dtype=torch.float64)
        span = (self.v_max(a[..., 0]) - self.v_min).clamp_min(1e-12)
        frac = ((a[..., 1] - self.v_min) / span).clamp(0.0, 1.0)
        return torch.stack([a[..., 0].clamp(self.angle_min, self.angle_max), frac], dim=-1)


@dataclass(frozen=True)
class PlannerConfig:
    """How slides are chosen.

    Attributes:
        cem: the CEM search.
        retries: extra searches (fresh seeds) for goals whose best predicted miss exceeds
            ``miss_threshold``.
        miss_threshold: predicted miss (m) that triggers a retry (the 5 cm success radius).
    """

    cem: CEMConfig = field(default_factory=CEMConfig)
    retries: int = 2
    miss_threshold: float = 0.05

    def __post_init__(self) -> None:
        if not isinstance(self.cem, CEMConfig):
            raise ValueError(f"PlannerConfig.cem must be a CEMConfig; got {self.cem!r}")
        if not is_int(self.retries) or self.retries < 0:
            raise ValueError(f"PlannerConfig.retries must be an int >= 0; got {self.retries!r}")
        if not is_num(self.miss_threshold) or self.miss_threshold <= 0:
            raise ValueError(f"PlannerConfig.miss_threshold must be > 0 m; got "
                             f"{self.miss_threshold!r}")


@dataclass(frozen=True)
class Plans:
    """Chosen slides of ``G`` goals.

    Attributes:
        actions: ``(G, 2)`` (angle rad, velocity m/s).
        predicted_end: ``(G, 2)`` m, what the model (or simulator) expects.
        predicted_miss: ``(G,)`` m, distance of ``predicted_end`` from the goal.
        searches: ``(G,)`` CEM searches run per goal (1 + retries used).
        history: per goal of the first search, a list over iterations of ``(P, 2)`` candidate
            actions (empty unless asked for).
    """

    actions: np.ndarray
    predicted_end: np.ndarray
    predicted_miss: np.ndarray
    searches: np.ndarray
    history: list[list[np.ndarray]]


def _prior(box: VelocityBox, g: int, mean: Any, std: Any) -> tuple[torch.Tensor, torch.Tensor]:
    lo, hi = box.low, box.high
    mu = (0.5 * (lo + hi)).expand(g, 2) if mean is None else torch.as_tensor(
        mean, dtype=torch.float64).reshape(-1, 2).expand(g, 2)
    sd = ((hi - lo) / 4).expand(g, 2) if std is None else torch.as_tensor(
        std, dtype=torch.float64).reshape(-1, 2).expand(g, 2)
    return mu.clone(), sd.clone()


def _search(cost: Callable[[torch.Tensor], torch.Tensor], box: VelocityBox, g: int,
            config: PlannerConfig, mean: Any, std: Any, seed: int, keep_history: bool
            ) -> Plans:
    """CEM with retries for ``g`` goals whose ``cost`` maps ``(G, P, 2)`` search points to
    ``(G, P)`` misses (m)."""
    c = config.cem
    mu, sd = _prior(box, g, mean, std)
    best_u, best_cost, hist = cem(cost, box.low, box.high, mu, sd, population=c.population,
                                  elites=c.elites, iterations=c.iterations, alpha=c.alpha,
                                  seed=seed, min_std=c.min_std, return_history=True)
    searches = torch.ones(g, dtype=torch.int64)
    for k in range(config.retries):
        again = best_cost > config.miss_threshold
        if not bool(again.any()):
            break
        u2, c2 = cem(cost, box.low, box.high, mu, sd, population=c.population,
                     elites=c.elites, iterations=c.iterations, alpha=c.alpha,
                     seed=seed + 7919 * (k + 1), min_std=c.min_std)
        better = again & (c2 < best_cost)
        best_u = torch.where(better[:, None], u2, best_u)
        best_cost = torch.where(better, c2, best_cost)
        searches += again.to(torch.int64)
    history = ([[box.to_action(x[i]).numpy() for x, _ in hist] for i in range(g)]
               if keep_history else [])
    return Plans(box.to_action(best_u).numpy(), np.full((g, 2), np.nan),
                 best_cost.numpy().copy(), searches.numpy(), history)


def _predict_ends(model: DynamicsModel, s: torch.Tensor, ctx: torch.Tensor,
                  actions: torch.Tensor, params: torch.Tensor | None) -> torch.Tensor:
    """``(G, P, 2)`` predicted ends of ``actions (G, P, 2)`` from ``s (G, 2)`` with each goal's
    context ``ctx (G, N, 6)`` (and ``params (G, dp)`` for explicit identification)."""
    dev = model.device
    return model.predict_candidates(s.to(dev), actions.to(torch.float32).to(dev), ctx.to(dev),
                                    None if params is None else params.to(dev)
                                    ).double().cpu()


def predict_ends(model: DynamicsModel, starts: Any, contexts: Any, actions: Any,
                 params: Any = None) -> np.ndarray:
    """What ``model`` predicts for candidate actions: ``(G, P, 2)`` end positions (m) of
    ``actions (G, P, 2)`` slid from ``starts (G, 2)`` with ``contexts (G, N, 6)``."""
    s = torch.as_tensor(np.asarray(starts, dtype=np.float32)).reshape(-1, 2)
    ctx = torch.as_tensor(np.asarray(contexts, dtype=np.float32))
    a = torch.as_tensor(np.asarray(actions, dtype=np.float64))
    p = None if params is None else torch.as_tensor(np.asarray(params, dtype=np.float32))
    return _predict_ends(model, s, ctx, a, p).numpy()


def plan_with_model(model: DynamicsModel, starts: Any, goals: Any, contexts: Any,
                    box: VelocityBox, config: PlannerConfig = PlannerConfig(),
                    mean: Any = None, std: Any = None, params: Any = None, seed: int = 0,
                    keep_history: bool = False) -> Plans:
    """The slide per goal that ``model`` predicts ends closest to it.

    Args:
        model: a trained dynamics model (any method; its ``predict`` is used).
        starts, goals: ``(G, 2)`` object positions now and wanted, m.
        contexts: ``(G, N, 6)`` context points ``[s, a, s']`` of each goal's object.
        box: the object's feasible actions.
        config: CEM and retries.
        mean, std: initial search distribution in ``(angle, fraction)`` coordinates, ``(2,)``
            or ``(G, 2)`` (the paper: from the training actions).
        params: ``(G, dp)`` true parameters (explicit identification only), else None.
        seed: seeds the searches.
        keep_history: keep every iteration's candidates of the first search (for figures).
    """
    s = torch.as_tensor(np.asarray(starts, dtype=np.float32)).reshape(-1, 2)
    goal = torch.as_tensor(np.asarray(goals, dtype=np.float64)).reshape(-1, 2)
    ctx = torch.as_tensor(np.asarray(contexts, dtype=np.float32))
    g = s.shape[0]
    if goal.shape[0] != g or ctx.ndim != 3 or ctx.shape[0] != g:
        raise ValueError(f"need starts (G, 2), goals (G, 2) and contexts (G, N, 6) for the same "
                         f"G; got {tuple(s.shape)}, {tuple(goal.shape)}, {tuple(ctx.shape)}")
    p = None if params is None else torch.as_tensor(np.asarray(params, dtype=np.float32))

    def predict(u: torch.Tensor) -> torch.Tensor:  # (G, P, 2) -> (G, P, 2) predicted ends
        return _predict_ends(model, s, ctx, box.to_action(u), p)

    def cost(u: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(predict(u) - goal[:, None], dim=-1)

    plans = _search(cost, box, g, config, mean, std, seed, keep_history)
    ends = predict(box.to_search(plans.actions)[:, None])[:, 0].numpy()
    return Plans(plans.actions, ends, np.linalg.norm(ends - goal.numpy(), axis=1),
                 plans.searches, plans.history)


def plan_with_simulator(probe: Callable[[np.ndarray, np.ndarray], np.ndarray], starts: Any,
                        goals: Any, box: VelocityBox, config: PlannerConfig = PlannerConfig(),
                        mean: Any = None, std: Any = None, seed: int = 0) -> Plans:
    """The oracle: CEM through the simulator itself. ``probe(start (2,), actions (P, 2))``
    returns the ``(P, 2)`` end positions (NaN where a slide fails), e.g. a simulated arm's
    ``probe`` with the object's true parameters. One goal at a time (each has its own start);
    ``mean``, ``std`` ``(2,)`` start every search."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    rows = []
    for i, (st, gl) in enumerate(zip(starts, goals, strict=True)):
        def cost(u: torch.Tensor, st: np.ndarray = st, gl: np.ndarray = gl) -> torch.Tensor:
            ends = probe(st, box.to_action(u).reshape(-1, 2).numpy())
            miss = np.linalg.norm(ends - gl, axis=1)
            return torch.as_tensor(miss, dtype=torch.float64).reshape(1, -1)

        rows.append(_search(cost, box, 1, config, mean, std, seed + i, False))
    actions = np.concatenate([r.actions for r in rows])
    ends = np.stack([probe(st, a[None])[0] for st, a in zip(starts, actions, strict=True)])
    return Plans(actions, ends, np.linalg.norm(ends - goals, axis=1),
                 np.concatenate([r.searches for r in rows]), [])


def action_prior(actions: Sequence[Any], boxes: Sequence[VelocityBox]) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Mean and std ``(2,)`` of training actions in search coordinates (each action mapped
    through its own object's box): the paper's CEM initialisation."""
    u = np.concatenate([box.to_search(np.asarray(a, dtype=np.float64).reshape(-1, 2)).numpy()
                        for a, box in zip(actions, boxes, strict=True)])
    return u.mean(axis=0), u.std(axis=0)
