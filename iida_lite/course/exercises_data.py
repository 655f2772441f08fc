"""Checks of the data chapters' exercises: 00 (slide distance), 01 (ribbon sampler), 02 (context
sampler), 07 (relabelling one step) and 08 (the context-free floor).

How each check knows the right answer without holding it (see ``exercise_kit``):

* ``slide-distance``: integrates the puck's decelerating speed numerically.
* ``ribbon-sample`` and ``context-sampler``: properties and statistics of many draws (support,
  reproducibility under one seed, different draws under different seeds, uniform stripe and
  member frequencies, independent consecutive draws, every pair of members seen).
* ``relabel-step``: MuJoCo's batched ``rollout`` from the full physics state.
* ``context-free-floor``: the variance written as the mean squared pairwise difference.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from scipy import stats

from iida_lite.analysis.floors import context_free_floor, spread_floor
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
from iida_lite.data.context import ContextDataset, _distinct_draws
from iida_lite.data.relabel import random_transitions, relabel, relabel_loop
from iida_lite.data.ribbons import RibbonSplit, make_ribbon_split
from iida_lite.envs.bodies import BodyFamily, get_body

#: a statistical test fails an answer only below this p-value: a right answer fails about once
#: in ten million checks
P_FAIL = 1e-7


# ---------------------------------------------------------------------- 00 slide distance
@register("slide-distance")
def _check_slide_distance(fn: Callable[[float, float], float]) -> str:
    refuse_package(fn, (), "slide_distance")
    rng = fresh_rng()
    g = 9.81
    for _ in range(6):
        v, mu = float(rng.uniform(0.05, 2.0)), float(rng.uniform(0.01, 0.8))
        # the speed falls linearly at mu g until it reaches 0; integrate it on a fine grid
        t = np.linspace(0.0, 1.2 * v / (mu * g), 20001)
        speed = np.maximum(v - mu * g * t, 0.0)
        want = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))
        got = scalar(fn(v, mu), f"slide_distance({v:.3f}, {mu:.3f})")
        if not np.isclose(got, want, rtol=2e-3):
            hint = (" Your distance grows with the friction: more friction should stop the puck "
                    "sooner." if scalar(fn(v, 2 * mu), "slide_distance") > got else "")
            raise ExerciseError(f"slide_distance({v:.3f}, {mu:.3f}) = {got:.4g} m is not the "
                                f"distance the puck slides.{hint}")
    return "Coulomb friction stops a puck after a distance that grows with the square of its speed."


# ---------------------------------------------------------------------- 01 ribbon sampler
def _stripes(x: np.ndarray, n_ribbons: int, low: float, high: float, allowed: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Stripe index and position inside the stripe (in [0, 1]) of every value; a value on the
    edge of an allowed stripe (to round-off) counts as inside it."""
    pos = (x - low) / (high - low) * n_ribbons
    stripe = np.clip(np.floor(pos).astype(int), 0, n_ribbons - 1)
    for shift in (-1e-9, 1e-9):
        near = np.clip(np.floor(pos + shift).astype(int), 0, n_ribbons - 1)
        fix = ~np.isin(stripe, allowed) & np.isin(near, allowed)
        stripe[fix] = near[fix]
    return stripe, np.clip(pos - stripe, 0.0, 1.0)


@register("ribbon-sample")
def _check_ribbon_sample(fn: Callable[..., np.ndarray]) -> str:
    forbidden = (RibbonSplit, make_ribbon_split)
    refuse_package(fn, forbidden, "ribbon_sample")
    rng = fresh_rng()
    n = 3000
    for _ in range(3):
        n_ribbons = int(rng.integers(5, 41))
        k = int(rng.integers(2, min(6, n_ribbons - 1) + 1))
        allowed = np.sort(rng.choice(n_ribbons, size=k, replace=False))
        low = float(rng.uniform(-5.0, 5.0))
        high = low + float(rng.uniform(0.1, 10.0))
        seed = int(rng.integers(2**62))
        what = f"{k} allowed of {n_ribbons} stripes on [{low:.3g}, {high:.3g}]"

        def draw(seed: int, allowed=allowed, n_ribbons=n_ribbons, low=low, high=high,
                 what=what) -> np.ndarray:
            out = guarded(fn, allowed.copy(), n_ribbons, low, high, n,
                          np.random.default_rng(seed), forbidden=forbidden, what=what)
            return as_array(out)

        x = draw(seed)
        if x.shape != (n,):
            raise ExerciseError(f"{what}: expected {n} values of shape ({n},), got shape "
                                f"{x.shape}")
        if not np.all(np.isfinite(x)) or np.any(x < low) or np.any(x > high):
            raise ExerciseError(f"{what}: every value must lie in [low, high]")
        stripe, inside = _stripes(x, n_ribbons, low, high, allowed)
        outside = ~np.isin(stripe, allowed)
        if outside.any():
            raise ExerciseError(f"{what}: {outside.sum()} of {n} values fall outside the allowed "
                                "stripes")
        if not np.array_equal(draw(seed), x):
            raise ExerciseError(f"{what}: two calls with generators of the same seed gave "
                                "different values: draw every random number from `rng`")
        if np.array_equal(draw(seed + 1), x):
            raise ExerciseError(f"{what}: generators of different seeds gave the same values: "
                                "the values must be random")
        counts = np.array([(stripe == r).sum() for r in allowed])
        if counts.min() == 0:
            raise ExerciseError(f"{what}: some allowed stripes received no samples")
        if stats.chisquare(counts).pvalue < P_FAIL:
            raise ExerciseError(f"{what}: the allowed stripes are not equally likely (counts "
                                f"{counts.tolist()})")
        if stats.kstest(inside, "uniform").pvalue < P_FAIL:
            raise ExerciseError(f"{what}: values inside a stripe are not spread uniformly over "
                                "its width")
        # independent draws: the next value's stripe repeats this one's with probability 1/k
        same = int(np.sum(stripe[1:] == stripe[:-1]))
        if stats.binomtest(same, n - 1, 1.0 / k).pvalue < P_FAIL:
            raise ExerciseError(f"{what}: consecutive values are not independent (the next "
                                f"value's stripe repeats the previous one {same} times in "
                                f"{n - 1}, far from 1 in {k}): choose each value's stripe at "
                                "random")
    return "Each value picks an allowed stripe at random, then a uniform value inside it."


# ---------------------------------------------------------------------- 02 context sampler
_CONTEXT_FORBIDDEN = (ContextDataset, _distinct_draws)


@register("context-sampler")
def _check_context_sampler(fn: Callable[..., np.ndarray]) -> str:
    refuse_package(fn, _CONTEXT_FORBIDDEN, "context_sampler")
    rng = fresh_rng()
    n_envs = int(rng.integers(3, 8))
    env_ids = rng.permutation(np.concatenate([
        np.full(int(rng.integers(7, 17)), e) for e in rng.permutation(20)[:n_envs] + 3]))

    def draw(query: int, n: int, seed: int) -> np.ndarray:
        return np.asarray(guarded(fn, env_ids.copy(), query, n, np.random.default_rng(seed),
                                  forbidden=_CONTEXT_FORBIDDEN, what="context_sampler"))

    for query in rng.choice(env_ids.size, size=6, replace=False):
        pool = int(np.sum(env_ids == env_ids[query])) - 1
        for n in sorted({1, int(rng.integers(1, pool + 1)), pool}):
            seed = int(rng.integers(2**62))
            idx = draw(int(query), n, seed)
            what = f"query {query} (its environment has {pool + 1} transitions), N = {n}"
            if idx.shape != (n,):
                raise ExerciseError(f"{what}: expected {n} indices of shape ({n},), got "
                                    f"{idx.shape}")
            if not np.issubdtype(idx.dtype, np.integer):
                raise ExerciseError(f"{what}: return integer indices into the dataset")
            if np.any(idx < 0) or np.any(idx >= env_ids.size):
                raise ExerciseError(f"{what}: indices must lie in [0, {env_ids.size})")
            if np.any(env_ids[idx] != env_ids[query]):
                raise ExerciseError(f"{what}: context points must come from the query's own "
                                    "environment")
            if query in idx:
                raise ExerciseError(f"{what}: the query itself must not be in its context")
            if len(set(idx.tolist())) != n:
                raise ExerciseError(f"{what}: draw without replacement: an index appears twice")
            if not np.array_equal(draw(int(query), n, seed), idx):
                raise ExerciseError(f"{what}: two calls with generators of the same seed gave "
                                    "different indices: draw every random number from `rng`")
    # randomness: many draws of N = 2 for a query whose environment has p other transitions
    labels, sizes = np.unique(env_ids, return_counts=True)
    query = int(rng.choice(np.flatnonzero(env_ids == labels[sizes.argmin()])))
    members = np.flatnonzero(env_ids == env_ids[query])
    members = members[members != query]
    p, reps = members.size, 12 * members.size ** 2
    draws = np.array([draw(query, 2, int(s)) for s in rng.integers(2**62, size=reps)])
    counts = np.array([(draws == m).sum() for m in members])
    if counts.min() == 0:
        raise ExerciseError(f"over {reps} draws some transitions of the environment never "
                            "appeared: sample at random, not always the same ones")
    if stats.chisquare(counts).pvalue < P_FAIL:
        raise ExerciseError(f"over {reps} draws the transitions of the environment are not "
                            "equally likely")
    pairs = {tuple(sorted(d)) for d in draws.tolist()}
    if len(pairs) < p * (p - 1) // 2:
        raise ExerciseError(f"over {reps} draws only {len(pairs)} of the {p * (p - 1) // 2} "
                            "possible pairs appeared: every subset of N transitions should be "
                            "possible, not only neighbours in some order")
    return "Context = N other transitions of the same environment, drawn at random without " \
           "replacement."


# ---------------------------------------------------------------------- 07 relabel one step
#: The package's relabelling and MuJoCo's batched rollout (the check's own reference; the
#: exercise is the loop of ``mj_step`` it replaces).
_RELABEL_FORBIDDEN = (relabel, relabel_loop, BodyFamily.step_loop, mj_rollout.rollout,
                      mj_rollout.Rollout)


def _rollout_next(family: BodyFamily, model: mujoco.MjModel, state: np.ndarray,
                  action: np.ndarray, steps: int) -> np.ndarray:
    """Next raw state after ``steps`` physics steps, by MuJoCo's batched rollout."""
    x0 = family.to_fullphysics(state[None])
    traj, _ = mj_rollout.rollout(model, mujoco.MjData(model), x0,
                                 np.tile(action, (1, steps, 1)), nstep=steps)
    return family.from_fullphysics(traj[0, -1])


@register("relabel-step")
def _check_relabel_step(fn: Callable[..., np.ndarray]) -> str:
    refuse_package(fn, _RELABEL_FORBIDDEN, "relabel_step")
    rng = fresh_rng()
    for name in rng.permutation(["swimmer", "hopper"]):
        family = get_body(str(name))
        states, actions = random_transitions(family, 3, rng, path_steps=3)
        models = family.build_models(family.space.sample_uniform(2, rng))
        for e, model in enumerate(models):
            for t in range(len(states)):
                others = [k for k in range(1, 7) if k != family.frame_skip]
                skip = family.frame_skip if t % 2 == 0 else int(rng.choice(others))
                want = _rollout_next(family, model, states[t], actions[t], skip)
                got = as_array(guarded(fn, model, states[t].copy(), actions[t].copy(), skip,
                                       forbidden=_RELABEL_FORBIDDEN, what="relabel_step"))
                what = (f"{name}, environment {e}, transition {t}, frame_skip {skip}")
                if got.shape != want.shape:
                    raise ExerciseError(f"{what}: expected the raw state qpos ⊕ qvel of shape "
                                        f"{want.shape}, got shape {got.shape}")
                if not np.allclose(got, want, rtol=1e-7, atol=1e-9):
                    err = np.max(np.abs(got - want))
                    if skip > 1 and np.allclose(got, _rollout_next(family, model, states[t],
                                                                   actions[t], 1),
                                                rtol=1e-7, atol=1e-9):
                        hint = " It matches ONE mj_step: the action lasts frame_skip steps."
                    elif np.allclose(got, states[t]):
                        hint = " It is the state you were given: nothing was simulated."
                    else:
                        hint = (" Check which arrays of MjData you set from the state and the "
                                "action, and how many physics steps you take.")
                    raise ExerciseError(f"{what}: next state differs from the simulator's "
                                        f"(max abs error {err:.3g}).{hint}")
    return "One relabelled step = set the stored state in this environment's model, step once."


# ---------------------------------------------------------------------- 08 context-free floor
_FLOOR_FORBIDDEN = (context_free_floor, spread_floor)


@register("context-free-floor")
def _check_context_free_floor(fn: Callable[[np.ndarray], float]) -> str:
    refuse_package(fn, _FLOOR_FORBIDDEN, "context_free_floor")
    rng = fresh_rng()
    for _ in range(4):
        e, m, ds = (int(rng.integers(2, 9)), int(rng.integers(2, 13)), int(rng.integers(1, 7)))
        if m == e:
            m += 1
        nxt = rng.normal(size=(e, m, ds)) * rng.uniform(0.1, 3.0, size=(1, 1, ds)) \
            + rng.normal(size=(1, m, ds)) * 5.0
        # half the mean squared difference between two environments, over all ordered pairs
        diff = nxt[:, None] - nxt[None, :]
        want = float(0.5 * np.mean(diff**2))
        got = scalar(guarded(fn, nxt.copy(), forbidden=_FLOOR_FORBIDDEN,
                             what="context_free_floor"), f"floor of shape {(e, m, ds)}")
        if np.isclose(got, want * e / (e - 1), rtol=1e-9):
            raise ExerciseError(f"shape {(e, m, ds)}: your value is the sample variance (it "
                                "divides by E - 1): the floor is the error of predicting the "
                                "mean of exactly these E environments")
        other = nxt.transpose(1, 0, 2)  # the spread over transitions instead
        if np.isclose(got, 0.5 * np.mean((other[:, None] - other[None, :]) ** 2), rtol=1e-6):
            raise ExerciseError(f"shape {(e, m, ds)}: that is the spread over the transitions "
                                "(axis 1): the floor is the spread over *environments* "
                                "(axis 0) at each (s, a)")
        close(got, want, f"floor of next_states with shape {(e, m, ds)}", rtol=1e-6)
    return ("No model without context can beat the spread of s' across environments at the "
            "same (s, a).")
