"""Automatic checks for the notebooks' "Your turn" exercises.

Every exercise cell defines a function (or value) for the student to write, then calls
``check(name, answer)``. The check compares the answer with a reference on fresh random inputs and
prints a one-line verdict. A wrong answer raises ``ExerciseError`` with a hint. An answer left as
``None`` (not attempted yet) is reported as such; in self-study the reference solution is checked
instead when the solutions module is there, so an untouched notebook still runs end to end. In
grading mode (``IIDA_GRADE=1``, see ``iida_lite.course.grading``) nothing falls back to a
reference: "not attempted" scores zero and every verdict goes to the grade log.

Reference solutions live in ``iida_lite.course.solutions``, imported only in self-study for an
answer that is ``None``; the student version of the course comes without that module.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import torch

from iida_lite.analysis.latent import self_consistency
from iida_lite.course.grading import ExerciseError, evaluate
from iida_lite.data.relabel import random_transitions, relabel
from iida_lite.envs.bodies import get_body
from iida_lite.models.encoders import MeanEncoder
from iida_lite.models.registry import make_model

_CHECKS: dict[str, Callable[[Any], str]] = {}


def register(name: str) -> Callable[[Callable[[Any], str]], Callable[[Any], str]]:
    def deco(fn: Callable[[Any], str]) -> Callable[[Any], str]:
        _CHECKS[name] = fn
        return fn

    return deco


def check(name: str, answer: Any) -> bool:
    """Check the answer of exercise ``name``; return True when it was the student's own answer.

    Raises ``KeyError`` for an unknown exercise and ``ExerciseError`` for a wrong answer (and, in
    grading mode, for one not attempted).
    """
    if name not in _CHECKS:
        raise KeyError(f"unknown exercise {name!r}; known: {sorted(_CHECKS)}")
    return evaluate(name, "public", _CHECKS[name], answer,
                    on_none=lambda: _reference_passes(name))


def _reference_passes(name: str) -> str:
    """Self-study, answer ``None``: check the reference when the solutions module is there."""
    try:
        # imported here, not at the top: the student version comes without the solutions module
        from iida_lite.course import solutions
    except ImportError:
        return ""
    _CHECKS[name](getattr(solutions, name.replace("-", "_")))
    return " The reference solution passes the check."


def _close(got: Any, want: Any, what: str, rtol: float = 1e-4, atol: float = 1e-6) -> None:
    got_a = np.asarray(got.detach() if isinstance(got, torch.Tensor) else got, dtype=float)
    want_a = np.asarray(want.detach() if isinstance(want, torch.Tensor) else want, dtype=float)
    if got_a.shape != want_a.shape:
        raise ExerciseError(f"{what}: expected shape {want_a.shape}, got {got_a.shape}")
    if not np.allclose(got_a, want_a, rtol=rtol, atol=atol):
        err = np.max(np.abs(got_a - want_a))
        raise ExerciseError(f"{what}: values differ from the reference (max abs error {err:.3g})")


@register("slide-distance")
def _check_slide_distance(fn: Callable[[float, float], float]) -> str:
    g = 9.81
    for v, mu in [(0.3, 0.05), (0.2, 0.02), (0.4, 0.1)]:
        _close(fn(v, mu), v**2 / (2 * mu * g), f"slide_distance({v}, {mu})", rtol=1e-3)
    return "Coulomb friction stops a puck after v^2 / (2 mu g)."


@register("ribbon-sample")
def _check_ribbon_sample(fn: Callable[..., np.ndarray]) -> str:
    rng = np.random.default_rng(123)
    for n_ribbons, low, high in [(30, 0.15, 0.4), (10, -5.0, 5.0)]:
        allowed = np.sort(rng.choice(n_ribbons, size=3, replace=False))
        x = np.asarray(fn(allowed, n_ribbons, low, high, 600, np.random.default_rng(0)),
                       dtype=float)
        if x.shape != (600,):
            raise ExerciseError(f"expected 600 values of shape (600,), got shape {x.shape}")
        if np.any(x < low) or np.any(x > high):
            raise ExerciseError(f"values must lie in [{low}, {high}]")
        stripe = np.clip(((x - low) / (high - low) * n_ribbons).astype(int), 0, n_ribbons - 1)
        outside = ~np.isin(stripe, allowed)
        if outside.any():
            raise ExerciseError(f"{outside.sum()} values fall outside the allowed stripes "
                                f"{allowed.tolist()} (e.g. {x[outside][0]:.4g})")
        if set(np.unique(stripe)) != set(allowed.tolist()):
            raise ExerciseError("every allowed stripe should receive samples")
        for r in allowed:  # uniform inside each stripe, not only at its edge
            u = (x[stripe == r] - low) / (high - low) * n_ribbons - r
            if u.std() < 0.2:
                raise ExerciseError(f"values inside stripe {r} are not spread uniformly")
    return "Each coordinate picks an allowed stripe, then a uniform value inside it."


@register("context-sampler")
def _check_context_sampler(fn: Callable[..., np.ndarray]) -> str:
    rng = np.random.default_rng(7)
    env_ids = rng.integers(0, 6, size=120)
    for query in (0, 17, 63):
        for n in (1, 4, 8):
            idx = np.asarray(fn(env_ids, query, n, np.random.default_rng(query + n)))
            if idx.shape != (n,):
                raise ExerciseError(f"expected {n} indices of shape ({n},), got {idx.shape}")
            if not np.issubdtype(idx.dtype, np.integer):
                raise ExerciseError("return integer indices into the dataset")
            if np.any(env_ids[idx] != env_ids[query]):
                raise ExerciseError("context points must come from the query's own environment")
            if query in idx:
                raise ExerciseError("the query itself must not be in its context")
            if len(set(idx.tolist())) != n:
                raise ExerciseError("draw without replacement: an index appears twice")
    seen = {int(i) for s in range(60) for i in fn(env_ids, 0, 2, np.random.default_rng(s))}
    pool = set(np.flatnonzero(env_ids == env_ids[0]).tolist()) - {0}
    if seen != pool:
        raise ExerciseError("over many draws every other transition of the environment should "
                            "appear: sample at random, not the first N")
    return "Context = N other transitions of the same environment, without replacement."


@register("mean-encoder")
def _check_mean_encoder(cls: Callable[..., torch.nn.Module]) -> str:
    gen = torch.Generator().manual_seed(0)
    context = torch.randn(5, 7, 6, generator=gen)
    perm = torch.randperm(7, generator=gen)
    for label, make in (("yours", cls), ("the package's", MeanEncoder)):
        torch.manual_seed(0)
        enc = make(6, 8, 32)
        z = enc(context)
        if tuple(z.shape) != (5, 8):
            raise ExerciseError(f"{label}: z must have shape (B, latent_dim) = (5, 8); got "
                                f"{tuple(z.shape)}")
        _close(enc(context[:, perm]), z, f"{label}: permutation invariance", rtol=1e-5)
        # pooling is a mean, not a sum: repeating every point leaves z unchanged
        _close(enc(torch.cat([context, context], 1)), z, f"{label}: duplicated context "
               "(use the mean, not the sum)", rtol=1e-5)
        one = enc(context[:, :1])
        if torch.allclose(one, z):
            raise ExerciseError(f"{label}: z should depend on which points are in the context")
        z.sum().backward()
        if not any(p.grad is not None and p.grad.abs().sum() > 0 for p in enc.parameters()):
            raise ExerciseError(f"{label}: gradients do not reach the encoder's weights")
    return "Per-point network, then the mean: permutation invariant for any N."


@register("order-spread")
def _check_order_spread(fn: Callable[..., float]) -> str:
    gen = torch.Generator().manual_seed(1)
    s, a = torch.randn(4, 2, generator=gen), torch.randn(4, 2, generator=gen)
    ctx = torch.randn(4, 6, 6, generator=gen)
    mean = make_model("iida-mean", 2, 2, seed=0).eval()
    lstm = make_model("iida-lstm", 2, 2, seed=0).eval()
    got_mean = float(fn(mean, s, a, ctx, 10, np.random.default_rng(0)))
    got_lstm = float(fn(lstm, s, a, ctx, 10, np.random.default_rng(0)))
    if not np.isfinite(got_mean) or abs(got_mean) > 1e-5:
        raise ExerciseError(f"the average encoder is order invariant: expected 0, got "
                            f"{got_mean:.3g}")
    if not got_lstm > 0:
        raise ExerciseError(f"the LSTM depends on order: expected a positive spread, got "
                            f"{got_lstm:.3g}")
    want = _order_spread_reference(lstm, s, a, ctx, 200, np.random.default_rng(3))
    if not 0.5 * want < got_lstm < 2.0 * want:
        raise ExerciseError(f"spread {got_lstm:.3g} is far from the reference {want:.3g}: "
                            "take the std over orders, then the mean over queries and dims")
    return "The LSTM's predictions change with the order of the same context."


def _order_spread_reference(model: Any, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor,
                            n_orders: int, rng: np.random.Generator) -> float:
    n = context.shape[1]
    with torch.no_grad():
        preds = torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n))])
                             for _ in range(n_orders)])
    return float(preds.std(dim=0).mean())


@register("attention-weights")
def _check_attention_weights(fn: Callable[..., torch.Tensor]) -> str:
    gen = torch.Generator().manual_seed(2)
    q, k = torch.randn(3, 5, 4, generator=gen), torch.randn(3, 5, 4, generator=gen)
    want = torch.softmax(q @ k.transpose(1, 2) / 2.0, dim=-1)
    got = fn(q, k)
    _close(got, want, "attention weights softmax(q k^T / sqrt(d))", rtol=1e-5)
    return "Each row is a distribution over the context points."


@register("conjugate-gradient")
def _check_cg(fn: Callable[..., torch.Tensor]) -> str:
    gen = torch.Generator().manual_seed(4)
    for n in (3, 6):
        m = torch.randn(n, n, generator=gen, dtype=torch.float64)
        a = m @ m.T + n * torch.eye(n, dtype=torch.float64)
        b = torch.randn(n, generator=gen, dtype=torch.float64)
        x = fn(lambda v, a=a: a @ v, b, n)
        _close(x, torch.linalg.solve(a, b), f"cg on a {n}x{n} SPD system with {n} steps",
               rtol=1e-6)
    return "n CG steps solve an n-dimensional SPD system exactly (in exact arithmetic)."


def _cases() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Latents where the right answer is neither 0 nor 1, and labels that are not 0..E-1."""
    rng = np.random.default_rng(2024)
    cases = []
    for n_envs, per_env, spread in ((10, 20, 0.6), (6, 7, 1.0), (4, 30, 0.25)):
        centres = rng.normal(size=(n_envs, 5))
        labels = rng.permutation(np.repeat(3 * np.arange(n_envs) + 7, per_env))  # shuffled
        z = centres[(labels - 7) // 3] + spread * rng.normal(size=(labels.size, 5))
        cases.append((f"{n_envs} envs x {per_env} latents", z, labels))
    labels = np.repeat(np.arange(8), 5)
    cases.append(("random latents", rng.normal(size=(40, 3)), labels))
    return cases


@register("self-consistency")
def _check_self_consistency(fn: Callable[[np.ndarray, np.ndarray], float]) -> str:
    """Compare ``fn(z, labels)`` with the package's ``self_consistency`` on fresh latents."""
    for what, z, labels in _cases():
        want = self_consistency(z, labels)
        try:
            got = float(fn(z.copy(), labels.copy()))
        except (TypeError, ValueError) as err:
            raise ExerciseError(f"{what}: return one number (the success rate); got an error "
                                f"{type(err).__name__}: {err}") from err
        if not np.isfinite(got) or not 0.0 <= got <= 1.0:
            raise ExerciseError(f"{what}: a success rate lies in [0, 1]; got {got}")
        if got == 1.0 and want < 1.0:
            raise ExerciseError(f"{what}: you got 1.0: each latent found itself as its nearest "
                                "neighbour. Set a latent's distance to itself to +inf")
        if abs(got - want) > 1e-9:
            raise ExerciseError(f"{what}: got {got:.4f}, expected {want:.4f}. For each latent find "
                                "the nearest *other* latent (Euclidean) and count a success when "
                                "both have the same label; return the fraction of successes")
    return "Self-consistency = how often the nearest other latent comes from the same environment."


@register("relabel-step")
def _check_relabel_step(fn: Callable[..., np.ndarray]) -> str:
    rng = np.random.default_rng(2024)
    for name in ("swimmer", "hopper"):
        family = get_body(name)
        states, actions = random_transitions(family, 3, rng, path_steps=3)
        models = family.build_models(family.space.sample_uniform(2, rng))
        want = relabel(family, models, states, actions, nthread=1)
        for e, model in enumerate(models):
            for t in range(len(states)):
                got = np.asarray(fn(model, states[t].copy(), actions[t].copy(),
                                    family.frame_skip), dtype=float)
                if got.shape != want[e, t].shape:
                    raise ExerciseError(f"{name}: expected the raw state qpos ⊕ qvel of shape "
                                        f"{want[e, t].shape}, got shape {got.shape}")
                if not np.allclose(got, want[e, t], rtol=1e-7, atol=1e-9):
                    one = mujoco.MjData(model)  # what a single mj_step would give
                    one.qpos[:], one.qvel[:] = states[t][:model.nq], states[t][model.nq:]
                    one.ctrl[:] = actions[t]
                    mujoco.mj_step(model, one)
                    single = np.concatenate([one.qpos, one.qvel])
                    hint = (" It matches ONE mj_step: hold the action for frame_skip steps."
                            if np.allclose(got, single, rtol=1e-7, atol=1e-9) else
                            " Set qpos and qvel from the state, ctrl from the action, then call "
                            "mj_step frame_skip times on this model.")
                    err = np.max(np.abs(got - want[e, t]))
                    raise ExerciseError(f"{name}, environment {e}, transition {t}: next state "
                                        f"differs from the simulator's (max abs error "
                                        f"{err:.3g}).{hint}")
    return "One relabelled step = set the stored state in this environment's model, step once."


@register("context-free-floor")
def _check_context_free_floor(fn: Callable[[np.ndarray], float]) -> str:
    rng = np.random.default_rng(np.random.SeedSequence().entropy)  # fresh, unseen cases
    for e, m, ds in ((2, 5, 3), (7, 11, 1), (4, 3, 6)):
        nxt = rng.normal(size=(e, m, ds)) * rng.uniform(0.1, 3.0, size=(1, 1, ds))
        want = float(nxt.var(axis=0).mean())  # variance over environments, mean over the rest
        got = fn(nxt.copy())
        if not np.isscalar(got) and np.asarray(got).shape != ():
            raise ExerciseError(f"return one number (a float); got shape {np.shape(got)}")
        if np.isclose(float(got), float(nxt.var(axis=1).mean()), rtol=1e-6) and m != e:
            raise ExerciseError("that is the variance over transitions (axis 1): the floor "
                                "varies over *environments* (axis 0) for each (s, a)")
        if np.isclose(float(got), float(nxt.var(axis=0, ddof=1).mean()), rtol=1e-9):
            raise ExerciseError("use the population variance (ddof=0): the best context-free "
                                "prediction is the mean over exactly these environments")
        _close(got, want, f"floor of next_states with shape {(e, m, ds)}", rtol=1e-6)
    return ("No model without context can beat the spread of s' across environments at the "
            "same (s, a).")


@register("cem-update")
def _check_cem_update(fn: Callable[..., Any]) -> str:
    rng = np.random.default_rng(np.random.SeedSequence().entropy)  # fresh, unseen cases
    for p, d, k in ((40, 2, 5), (17, 3, 2), (64, 1, 8)):
        x = rng.normal(size=(p, d))
        costs = rng.uniform(0, 1, size=p)
        costs[rng.integers(p)] = np.nan  # a failed simulation: the worst, never an elite
        mean, std = rng.normal(size=d), rng.uniform(0.5, 2.0, size=d)
        alpha = float(rng.uniform(0.05, 0.5))
        order = np.argsort(np.where(np.isnan(costs), np.inf, costs))
        elite = x[order[:k]]
        want_mean = alpha * mean + (1 - alpha) * elite.mean(axis=0)
        want_std = alpha * std + (1 - alpha) * elite.std(axis=0, ddof=1)
        got = fn(x.copy(), costs.copy(), mean.copy(), std.copy(), k, alpha)
        if not isinstance(got, tuple) or len(got) != 2:
            raise ExerciseError("return a pair (new_mean, new_std)")
        got_mean, got_std = (np.asarray(g.detach() if isinstance(g, torch.Tensor) else g,
                                        dtype=float) for g in got)
        if got_mean.shape != (d,) or got_std.shape != (d,):
            raise ExerciseError(f"new_mean and new_std must have shape ({d},); got "
                                f"{got_mean.shape} and {got_std.shape}")
        if not np.all(np.isfinite(got_mean)):
            raise ExerciseError("the new mean is not finite: a NaN cost must count as the worst "
                                "(never an elite)")
        worst = x[order[-k:]]
        if np.allclose(got_mean, alpha * mean + (1 - alpha) * worst.mean(0), atol=1e-9):
            raise ExerciseError("you kept the worst candidates: elites have the LOWEST costs")
        if np.allclose(got_mean, elite.mean(0), atol=1e-9) and alpha > 0:
            raise ExerciseError("the mean ignores alpha: smooth it, alpha * old + (1 - alpha) * "
                                "mean(elites)")
        if np.allclose(got_std, alpha * std + (1 - alpha) * elite.std(0), atol=1e-9):
            raise ExerciseError("use the sample std of the elites (ddof=1), as the package does")
        _close(got_mean, want_mean, f"new mean (P={p}, d={d}, elites={k})", rtol=1e-6)
        _close(got_std, want_std, f"new std (P={p}, d={d}, elites={k})", rtol=1e-6)
    return ("CEM moves its sampling distribution towards the best candidates; alpha keeps some "
            "of the old one so the search does not collapse too early.")
