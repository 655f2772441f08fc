"""Checks of the analysis chapters' exercises: 09 (self-consistency) and 10 (the CEM update).

How each check knows the right answer without holding it (see ``exercise_kit``):

* ``self-consistency``: latents built so that every latent's nearest other latent is known by
  construction (tight far-apart pairs; points on a line with doubling gaps; rays and axes on
  which the nearest by angle or by L1 distance is another point than by Euclidean distance), so
  the expected success rate is read off the labels without computing a single distance.
* ``cem-update``: costs built so that the elite and the worst candidates are known by
  construction, so no sorting is needed to know which candidates the update must use.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from iida_lite.analysis.latent import neighbour_success, self_consistency
from iida_lite.course.exercise_kit import (
    ExerciseError,
    as_array,
    close,
    fresh_rng,
    guarded,
    refuse_package,
    register,
    scalar,
)
from iida_lite.planning.cem import cem


# ---------------------------------------------------------------------- 09 self-consistency
def _pairs(rng: np.random.Generator, d: int) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Tight pairs far apart: each latent's nearest other latent is its partner."""
    k = int(rng.integers(4, 12))
    centres = rng.normal(size=(k, d))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    centres *= 10.0 * (1 + np.arange(k))[:, None]  # on shells of different radii: far apart
    z = np.repeat(centres, 2, axis=0) + 1e-3 * rng.normal(size=(2 * k, d))
    names = 3 * rng.permutation(k) + 7  # labels that are not 0..E-1
    same = rng.random(k) < rng.uniform(0.2, 0.8)
    labels = np.empty(2 * k, dtype=int)
    labels[0::2] = names[rng.integers(0, k, size=k)]
    labels[1::2] = np.where(same, labels[0::2], labels[0::2] + 1)
    return f"{k} tight pairs in {d} dims", z, labels, float(same.mean())


def _chain(rng: np.random.Generator, d: int) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Points on a line with doubling gaps: the nearest other of point i > 0 is point i - 1,
    of point 0 it is point 1 (not symmetric)."""
    n = int(rng.integers(5, 12))
    pos = np.concatenate([[0.0], np.cumsum(2.0 ** np.arange(n - 1))])
    u = rng.normal(size=d)
    z = pos[:, None] * u / np.linalg.norm(u) + rng.normal(size=d)
    labels = rng.integers(0, 3, size=n) * 5 - 4
    nearest = np.concatenate([[1], np.arange(n - 1)])
    return f"{n} latents on a line in {d} dims", z, labels, float(np.mean(
        labels[nearest] == labels))


def _ray(rng: np.random.Generator, d: int) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Groups of three on rays from the origin: ``q``, ``near`` beside it and ``far`` on q's ray
    40x further out. By Euclidean distance q's nearest other is ``near`` (its label); by angle
    (cosine) it is ``far`` (another label). Euclidean success: 2 of 3 per group."""
    k = int(rng.integers(2, 6))
    z, labels = [], []
    for g in range(k):
        u = rng.normal(size=d)
        u /= np.linalg.norm(u)
        v = rng.normal(size=d)
        v -= (v @ u) * u  # perpendicular to the ray
        v /= np.linalg.norm(v)
        r = 10.0 * (g + 1)  # groups on shells 10 apart: no neighbour crosses a group
        z += [r * u, r * u + 0.05 * r * v, 40.0 * r * u]
        labels += [5 * g, 5 * g, 5 * g + 2]
    return f"{k} groups on rays in {d} dims", np.array(z), np.array(labels), 2 / 3


def _axes(rng: np.random.Generator, d: int) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Groups of three along the axes: ``a`` diagonal to ``q`` (Euclidean 1.27, L1 1.8) and
    ``b`` straight along one axis (1.5 by both): q's nearest other is ``a`` by Euclidean
    distance (its label), ``b`` by L1 (another label). Euclidean success: 2 of 3 per group."""
    k = int(rng.integers(2, 6))
    i, j = rng.choice(d, size=2, replace=False)
    z, labels = [], []
    for g in range(k):
        q = np.zeros(d)
        q[i] = 20.0 * (g + 1)  # groups 20 apart on one axis
        a = q.copy()
        a[i] += 0.9
        a[j] += 0.9
        b = q.copy()
        b[i] -= 1.5
        z += [q, a, b]
        labels += [3 * g + 1, 3 * g + 1, 3 * g + 2]
    return f"{k} groups along the axes in {d} dims", np.array(z), np.array(labels), 2 / 3


_SC_FORBIDDEN = (self_consistency, neighbour_success)


@register("self-consistency")
def _check_self_consistency(fn: Callable[[np.ndarray, np.ndarray], float]) -> str:
    refuse_package(fn, _SC_FORBIDDEN, "self_consistency")
    rng = fresh_rng()
    cases = [make(rng, int(rng.integers(2, 7)))
             for make in (_pairs, _chain, _ray, _axes, _pairs, _chain)]
    for what, z, labels, want in cases:
        order = rng.permutation(len(labels))  # shuffled: no structure in the row order
        z, labels = z[order] * rng.uniform(0.1, 10.0), labels[order]
        try:
            got = scalar(guarded(fn, z.copy(), labels.copy(), forbidden=_SC_FORBIDDEN,
                                 what=what), what)
        except (TypeError, ValueError) as err:
            raise ExerciseError(f"{what}: return one number (the success rate); got an error "
                                f"{type(err).__name__}: {err}") from err
        if not np.isfinite(got) or not 0.0 <= got <= 1.0:
            raise ExerciseError(f"{what}: a success rate lies in [0, 1]; got {got}")
        if got == 1.0 and want < 1.0:
            raise ExerciseError(f"{what}: you got 1.0: each latent found itself as its nearest "
                                "neighbour")
        if abs(got - want) > 1e-9:
            raise ExerciseError(f"{what}: your success rate {got:.4f} is wrong. A success is a "
                                "latent whose nearest *other* latent by Euclidean distance (not "
                                "by angle, not by L1) has its label")
    return "Self-consistency = how often the nearest other latent comes from the same environment."


# ---------------------------------------------------------------------- 10 CEM update
_CEM_FORBIDDEN = (cem,)


@register("cem-update")
def _check_cem_update(fn: Callable[..., Any]) -> str:
    refuse_package(fn, _CEM_FORBIDDEN, "cem_update")
    rng = fresh_rng()
    for _ in range(4):
        d = int(rng.integers(1, 5))
        k = int(rng.integers(2, 9))
        p = int(rng.integers(3 * k + 2, 70))
        x = rng.normal(size=(p, d)) * rng.uniform(0.5, 3.0, size=d)
        roles = rng.permutation(p)  # by construction: the elites, the worst, and the rest
        elite, worst, rest = roles[:k], roles[k:2 * k], roles[2 * k:]
        costs = np.empty(p)
        costs[elite] = rng.uniform(0.0, 1.0, size=k)
        costs[rest] = rng.uniform(1.5, 4.0, size=rest.size)
        costs[worst] = rng.uniform(5.0, 6.0, size=k)
        costs[rest[0]] = np.nan  # failed simulations: the worst, never elites; a plain sort
        costs[rest[1]] = -np.inf  # puts NaN last by itself, but -inf first
        costs[rest[2]] = np.inf
        mean, std = rng.normal(size=d), rng.uniform(0.5, 2.0, size=d)
        alpha = float(rng.uniform(0.05, 0.5))
        what = f"P={p}, d={d}, elites={k}, alpha={alpha:.3f}"
        got = guarded(fn, x.copy(), costs.copy(), mean.copy(), std.copy(), k, alpha,
                      forbidden=_CEM_FORBIDDEN, what=what)
        if not isinstance(got, tuple | list) or len(got) != 2:
            raise ExerciseError(f"{what}: return a pair (new_mean, new_std)")
        got_mean, got_std = as_array(got[0]), as_array(got[1])
        if got_mean.shape != (d,) or got_std.shape != (d,):
            raise ExerciseError(f"{what}: new_mean and new_std must have shape ({d},); got "
                                f"{got_mean.shape} and {got_std.shape}")
        if not np.all(np.isfinite(got_mean)) or not np.all(np.isfinite(got_std)):
            raise ExerciseError(f"{what}: the new distribution is not finite: a NaN cost must "
                                "count as the worst (never an elite)")
        e_mean, e_std = x[elite].mean(axis=0), x[elite].std(axis=0, ddof=1)
        sorted_plainly = np.r_[rest[1], elite[np.argsort(costs[elite])][:k - 1]]
        if np.allclose(got_mean, alpha * mean + (1 - alpha) * x[sorted_plainly].mean(0),
                       atol=1e-9):
            raise ExerciseError(f"{what}: a candidate with cost -inf became an elite: any "
                                "non-finite cost (NaN, +inf or -inf) is a failed simulation, "
                                "the worst")
        if np.allclose(got_mean, alpha * mean + (1 - alpha) * x[worst].mean(0), atol=1e-9):
            raise ExerciseError(f"{what}: you kept the worst candidates: elites have the "
                                "LOWEST costs")
        if np.allclose(got_mean, e_mean, atol=1e-9):
            raise ExerciseError(f"{what}: your mean is the elites' mean alone: alpha must keep "
                                "part of the old mean")
        if np.allclose(got_std, alpha * std + (1 - alpha) * x[elite].std(0), atol=1e-9):
            raise ExerciseError(f"{what}: your std is the elites' population std; the update "
                                "uses their sample std")
        close(got_mean, alpha * mean + (1 - alpha) * e_mean, f"{what}: new mean", rtol=1e-6)
        close(got_std, alpha * std + (1 - alpha) * e_std, f"{what}: new std", rtol=1e-6)
    return ("CEM moves its sampling distribution towards the best candidates; alpha keeps some "
            "of the old one so the search does not collapse too early.")
