"""The exercise checks: every reference passes, every known shortcut is refused, and no check
spells its answer (issue #17: "each shortcut answer is a test case that the check rejects").

The checks are called through the registry (``_CHECKS[name](answer)``), not through ``check``,
so these tests do not depend on how ``check`` dispatches (not attempted, grading mode).
"""

from __future__ import annotations

import functools
import inspect
import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from torch import nn

from iida_lite.analysis.floors import spread_floor
from iida_lite.analysis.latent import self_consistency as package_self_consistency
from iida_lite.course import exercise_kit, exercises, solutions
from iida_lite.course.exercise_kit import _CHECKS, ExerciseError
from iida_lite.data.context import _distinct_draws
from iida_lite.data.relabel import relabel
from iida_lite.data.ribbons import RibbonSplit
from iida_lite.envs.bodies import get_body
from iida_lite.models.encoders import LSTMEncoder, MeanEncoder
from iida_lite.models.iida import IIDAModel
from iida_lite.models.imaml import conjugate_gradient as package_cg
from iida_lite.models.imaml import inner_adapt

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
CHECK_SOURCES = [inspect.getsource(m) for m in (exercise_kit, *exercises.CHECK_MODULES)]


def reference(name: str):
    return getattr(solutions, name.replace("-", "_"))


def rejects(name: str, answer, match: str | None = None) -> str:
    """Assert the check of ``name`` refuses ``answer`` without spelling the reference's code
    in its hint; return its message."""
    with pytest.raises(ExerciseError, match=match) as info:
        _CHECKS[name](answer)
    message = str(info.value)
    for line in _answer_lines(reference(name)):
        assert line not in message, f"the hint of {name!r} spells the answer line {line!r}"
    return message


# ---------------------------------------------------------------------- every exercise
@pytest.mark.parametrize("name", sorted(_CHECKS))
def test_each_reference_passes_its_check_on_fresh_inputs(name):
    for _ in range(3):  # a new hidden seed each time
        assert isinstance(_CHECKS[name](reference(name)), str)


def _answer_lines(obj) -> list[str]:
    """The distinctive lines of a reference's code (no docstrings, comments, signatures or
    block openers such as ``with torch.no_grad():``)."""
    src = inspect.getsource(obj)
    src = re.sub(r'"""(.|\n)*?"""', "", src)
    lines = [ln.split("#")[0].strip() for ln in src.splitlines()]
    return [ln for ln in lines if len(ln) >= 20 and not ln.startswith(("def ", "class "))
            and not ln.endswith(":")]


@pytest.mark.parametrize("name", sorted(_CHECKS))
def test_no_check_holds_or_prints_its_answer(name):
    lines = _answer_lines(reference(name))
    assert lines, name
    verdict = _CHECKS[name](reference(name))
    for line in lines:
        assert line not in verdict
        for src in CHECK_SOURCES:
            assert line not in src, f"the check code of {name!r} holds the answer line {line!r}"


def test_no_check_source_uses_a_fixed_seed():
    for src in CHECK_SOURCES:
        assert not re.search(r"default_rng\(\s*\d", src)
        assert not re.search(r"manual_seed\(\s*\d", src)
        assert "SeedSequence" not in src


def test_checks_draw_new_inputs_every_call():
    seen = []
    for _ in range(2):
        calls = []

        def spy(v, mu, calls=calls):
            calls.append((v, mu))
            return solutions.slide_distance(v, mu)

        _CHECKS["slide-distance"](spy)
        seen.append(calls)
    assert seen[0] != seen[1]


def test_the_package_and_the_checks_own_functions_are_refused_by_every_check():
    """Importing a helper of the check modules (once: the order-spread reference) is no way
    round an exercise."""
    helpers = [obj for m in (exercise_kit, *exercises.CHECK_MODULES)
               for obj in vars(m).values()
               if callable(obj) and getattr(obj, "__module__", "") == m.__name__]
    assert len(helpers) > 20
    assert not any(hasattr(m, "_order_spread_reference") for m in exercises.CHECK_MODULES)
    for name in _CHECKS:
        for obj in helpers:
            with pytest.raises(ExerciseError, match="package's own"):
                _CHECKS[name](obj)


def test_every_exercise_has_a_stub_cell_in_a_notebook():
    names = set()
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            src = "".join(cell["source"])
            for name in re.findall(r'check\("([a-z-]+)", (\w+)\)', src):
                names.add(name[0])
                assert cell["cell_type"] == "code"
                assert re.search(rf"^{name[1]} = None\b", src, re.M), (path.name, name)
    assert names == set(_CHECKS)


def test_welcome_does_not_print_its_exercise_answer():
    cells = json.loads((NOTEBOOKS / "00_welcome.ipynb").read_text())["cells"]
    at = next(i for i, c in enumerate(cells) if 'check("slide-distance"' in "".join(c["source"]))
    for cell in cells[at:]:
        src = "".join(cell["source"])
        assert "v^2" not in src and "v**2" not in src and "2 \\mu g" not in src


# ---------------------------------------------------------------------- 00-02
def test_slide_distance_shortcuts():
    rejects("slide-distance", lambda v, mu: v / (2 * mu * 9.81))
    rejects("slide-distance", lambda v, mu: v**2 / (2 * mu * 10.0))  # g rounded
    rejects("slide-distance", lambda v, mu: v**2 * mu / (2 * 9.81), "friction")


def test_ribbon_sample_shortcuts():
    def cyclic(allowed, n_ribbons, low, high, n, rng):  # the non-random sampler
        stripe = np.asarray(allowed)[np.arange(n) % len(allowed)]
        return low + (stripe + (np.arange(n) * 0.618) % 1) / n_ribbons * (high - low)

    def cyclic_uniform(allowed, n_ribbons, low, high, n, rng):
        stripe = np.asarray(allowed)[(rng.integers(len(allowed)) + np.arange(n)) % len(allowed)]
        return low + (stripe + rng.random(n)) / n_ribbons * (high - low)

    def midpoints(allowed, n_ribbons, low, high, n, rng):
        return low + (rng.choice(allowed, n) + 0.5) / n_ribbons * (high - low)

    def global_rng(allowed, n_ribbons, low, high, n, rng):  # the shortcut: numpy's global RNG
        stripe, inside = np.random.choice(allowed, n), np.random.random(n)  # noqa: NPY002
        return low + (stripe + inside) / n_ribbons * (high - low)

    def sorted_draws(allowed, n_ribbons, low, high, n, rng):
        return np.sort(solutions.ribbon_sample(allowed, n_ribbons, low, high, n, rng))

    def package(allowed, n_ribbons, low, high, n, rng):
        split = RibbonSplit.__new__(RibbonSplit)
        return RibbonSplit.sample(split, "train", n, rng)  # any use of the package's sampler

    rejects("ribbon-sample", lambda allowed, nr, lo, hi, n, rng: rng.uniform(lo, hi, n),
            "outside")
    rejects("ribbon-sample", cyclic, "different seeds")
    rejects("ribbon-sample", cyclic_uniform, "independent")
    rejects("ribbon-sample", midpoints, "uniformly")
    rejects("ribbon-sample", global_rng, "same seed")
    rejects("ribbon-sample", sorted_draws, "independent")
    rejects("ribbon-sample", package, "RibbonSplit")
    rejects("ribbon-sample", RibbonSplit.sample, "package's own")


def test_context_sampler_shortcuts():
    counter = [0]

    def cyclic(env_ids, query, n, rng):  # walks round the environment: covers, but not random
        pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
        pool = pool[pool != query]
        counter[0] += n
        return pool[(counter[0] + np.arange(n)) % pool.size]

    def rotated(env_ids, query, n, rng):
        pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
        pool = pool[pool != query]
        return pool[(rng.integers(pool.size) + np.arange(n)) % pool.size]

    def first_n(env_ids, query, n, rng):
        pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
        return pool[pool != query][:n]

    def package(env_ids, query, n, rng):
        pool = np.flatnonzero(np.asarray(env_ids) == env_ids[query])
        pool = pool[pool != query]
        return pool[_distinct_draws(np.array([pool.size]), n, rng)[0]]

    rejects("context-sampler", lambda e, q, n, rng: rng.choice(len(e), n, replace=False))
    rejects("context-sampler", cyclic, "same seed")
    rejects("context-sampler", rotated, "pairs")
    rejects("context-sampler", first_n)
    rejects("context-sampler", package, "_distinct_draws")


# ---------------------------------------------------------------------- 03
class _Wrapped(nn.Module):
    def __init__(self, context_dim, latent_dim=8, hidden=256):
        super().__init__()
        self.inner = MeanEncoder(context_dim, latent_dim, hidden)

    def forward(self, context):
        return self.inner(context)


def _pool_encoder(pool):
    class Pooled(nn.Module):
        def __init__(self, context_dim, latent_dim=8, hidden=256):
            super().__init__()
            self.net = nn.Sequential(nn.Linear(context_dim, hidden), nn.ReLU(),
                                     nn.Linear(hidden, latent_dim))

        def forward(self, context):
            return pool(self.net(context))

    return Pooled


def test_mean_encoder_shortcuts():
    rejects("mean-encoder", MeanEncoder, "package's own")
    rejects("mean-encoder", type("Sub", (MeanEncoder,), {}), "package's own")
    rejects("mean-encoder", _Wrapped, "MeanEncoder")
    rejects("mean-encoder", _pool_encoder(lambda h: h.sum(dim=1)), "adds")
    rejects("mean-encoder", _pool_encoder(lambda h: h.max(dim=1).values), "average")
    rejects("mean-encoder", _pool_encoder(lambda h: h[:, 0]), "shuffled")


def test_iida_loss_shortcuts():
    def package(g, f, norm, s, a, s_next, context):  # the package's model around g and f
        enc = MeanEncoder(context.shape[-1], g[-1].out_features, g[0].out_features)
        enc.net = g
        model = IIDAModel.__new__(IIDAModel)
        nn.Module.__init__(model)
        model.encoder, model.normalizer = enc, norm
        model.dynamics = f
        return torch.mean((model.normalized_output(s, a, context, None)
                           - norm.target(s, s_next)) ** 2)

    def summed(g, f, norm, s, a, s_next, context):
        z = g(norm.context(context)).sum(dim=1)
        y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
        return torch.mean((y - norm.target(s, s_next)) ** 2)

    def raw_context(g, f, norm, s, a, s_next, context):
        z = g(context).mean(dim=1)
        y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
        return torch.mean((y - norm.target(s, s_next)) ** 2)

    def metres(g, f, norm, s, a, s_next, context):
        z = g(norm.context(context)).mean(dim=1)
        y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
        return torch.mean((norm.next_state(s, y) - s_next) ** 2)

    def detached(g, f, norm, s, a, s_next, context):
        with torch.no_grad():
            z = g(norm.context(context)).mean(dim=1)
        y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
        return torch.mean((y - norm.target(s, s_next)) ** 2)

    rejects("iida-loss", package, "calls (IIDAModel|MeanEncoder)")
    rejects("iida-loss", summed, "pool")
    rejects("iida-loss", raw_context, "normalised context")
    rejects("iida-loss", metres, "metres")
    rejects("iida-loss", detached, "gradient")


# ---------------------------------------------------------------------- 04
def test_order_spread_shortcuts():
    def fixed_order(model, s, a, context, n_orders, rng):
        with torch.no_grad():
            preds = torch.stack([model(s, a, context) for _ in range(n_orders)])
        return float(preds.std(dim=0).mean())

    def one_call(model, s, a, context, n_orders, rng):
        with torch.no_grad():
            return float(model(s, a, context).std())

    def variance(model, s, a, context, n_orders, rng):
        n = context.shape[1]
        with torch.no_grad():
            preds = torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n))])
                                 for _ in range(n_orders)])
        return float(preds.var(dim=0).mean())

    def global_rng(model, s, a, context, n_orders, rng):
        return solutions.order_spread(model, s, a, context, n_orders,
                                      np.random.default_rng(0))

    def subsets(model, s, a, context, n_orders, rng):  # drops points instead of reordering
        n = context.shape[1]
        with torch.no_grad():
            preds = torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n)[:-1])])
                                 for _ in range(n_orders)])
        return float(preds.std(dim=0).mean())

    rejects("order-spread", lambda *args: 0.0, "once per order")
    rejects("order-spread", fixed_order, "different orders")
    rejects("order-spread", one_call, "once per order")
    rejects("order-spread", variance, "standard deviation")
    rejects("order-spread", global_rng, "rng")
    rejects("order-spread", subsets, "whole context")

    def population(model, s, a, context, n_orders, rng):  # issue #32: used to pass
        n = context.shape[1]
        with torch.no_grad():
            preds = torch.stack([model(s, a, context[:, torch.as_tensor(rng.permutation(n))])
                                 for _ in range(n_orders)])
        return float(preds.std(dim=0, correction=0).mean())

    rejects("order-spread", population, "population standard deviation")


def test_lstm_encoder_shortcuts():
    def using(state):
        def fn(lstm, head, no_context, context):
            if context.shape[1] == 0:
                return no_context.expand(context.shape[0], -1)
            out, (h_n, c_n) = lstm(context)
            return head(state(out, h_n, c_n))
        return fn

    def package(lstm, head, no_context, context):
        enc = LSTMEncoder(lstm.input_size, head.out_features, lstm.hidden_size, lstm.num_layers)
        enc.lstm, enc.head = lstm, head
        with torch.no_grad():
            enc.no_context.copy_(no_context)
        return enc(context)

    rejects("lstm-encoder", using(lambda out, h, c: h[0]), "FIRST layer")
    rejects("lstm-encoder", using(lambda out, h, c: c[-1]), "cell state")
    rejects("lstm-encoder", using(lambda out, h, c: out.mean(dim=1)))
    rejects("lstm-encoder", using(lambda out, h, c: out[:, 0]))
    rejects("lstm-encoder", package, "LSTMEncoder")
    rejects("lstm-encoder", lambda lstm, head, nc, ctx: head(lstm(ctx)[1][0][-1]), "N = 0")


# ---------------------------------------------------------------------- 05
def test_attention_weights_shortcuts():
    def scaled(c):
        return lambda q, k: torch.softmax(q @ k.transpose(1, 2) * c(q.shape[-1]), dim=-1)

    def sdpa(q, k):
        eye = torch.eye(k.shape[1]).expand(k.shape[0], -1, -1)
        return torch.nn.functional.scaled_dot_product_attention(q, k, eye)

    rejects("attention-weights", scaled(lambda d: 1 / 2.0), "scaled")  # the shortcut
    rejects("attention-weights", scaled(lambda d: 1.0), "scaled")
    rejects("attention-weights", scaled(lambda d: 1 / d), "scaled")
    rejects("attention-weights",
            lambda q, k: torch.softmax(q @ k.transpose(1, 2) / q.shape[-1] ** 0.5, dim=1),
            "sum to one")
    rejects("attention-weights", sdpa, "scaled_dot_product_attention")


def test_set_attention_shortcuts():
    def variant(scale=True, pool="mean", softmax_dim=-1):
        def fn(embed, wq, wk, wv, head, context):
            x = embed(context)
            sc = wq(x) @ wk(x).transpose(-1, -2) / (x.shape[-1] ** 0.5 if scale else 1.0)
            h = torch.softmax(sc, dim=softmax_dim) @ wv(x)
            return head(h.mean(dim=1) if pool == "mean" else h.sum(dim=1) if pool == "sum"
                        else h[:, 0])
        return fn

    def sdpa(embed, wq, wk, wv, head, context):
        x = embed(context)
        return head(torch.nn.functional.scaled_dot_product_attention(wq(x), wk(x), wv(x))
                    .mean(dim=1))

    rejects("set-attention", variant(scale=False), "scaled")
    rejects("set-attention", variant(pool="sum"))
    rejects("set-attention", variant(pool="first"), "shuffled|z is wrong")
    rejects("set-attention", variant(softmax_dim=1))
    rejects("set-attention", sdpa, "scaled_dot_product_attention")


# ---------------------------------------------------------------------- 06
def test_conjugate_gradient_shortcuts():
    def rebuild_and_solve(matvec, b, steps):  # the shortcut: n products, then solve
        a = torch.stack([matvec(e) for e in torch.eye(b.numel(), dtype=b.dtype)], dim=1)
        return torch.linalg.solve(a, b)

    def rebuild_and_eliminate(matvec, b, steps):  # no library solver: Gauss by hand
        a = torch.stack([matvec(e) for e in torch.eye(b.numel(), dtype=b.dtype)], dim=1)
        m = torch.cat([a, b[:, None]], dim=1)
        n = b.numel()
        for i in range(n):
            m[i] = m[i] / m[i, i]
            for j in range(n):
                if j != i:
                    m[j] = m[j] - m[j, i] * m[i]
        return m[:, -1]

    def rebuild_numpy(matvec, b, steps):
        a = torch.stack([matvec(e) for e in torch.eye(b.numel(), dtype=b.dtype)], dim=1)
        return torch.as_tensor(np.linalg.solve(a.numpy(), b.numpy()))

    def batched(matvec, b, steps):  # one product with the identity materialises A
        return torch.linalg.solve(matvec(torch.eye(b.numel(), dtype=b.dtype)), b)

    def package(matvec, b, steps):
        x, _ = package_cg(lambda v: {"x": matvec(v["x"])}, {"x": b}, steps)
        return x["x"]

    def steepest_descent(matvec, b, steps):
        x, r = torch.zeros_like(b), b.clone()
        for _ in range(steps):
            ar = matvec(r)
            x = x + (r @ r) / (r @ ar) * r
            r = r - (r @ r) / (r @ ar) * ar
        return x

    rejects("conjugate-gradient", rebuild_and_solve, "linalg_solve")
    rejects("conjugate-gradient", rebuild_and_eliminate, "products")
    rejects("conjugate-gradient", rebuild_numpy, "solve")
    rejects("conjugate-gradient", batched, "one vector")
    rejects("conjugate-gradient", package, "conjugate_gradient")
    rejects("conjugate-gradient", steepest_descent)
    rejects("conjugate-gradient", lambda matvec, b, steps: b)


def test_imaml_inner_shortcuts():
    def variant(prox=1.0, start_zero=False, in_place=False):
        def fn(loss_fn, theta, lam, steps, lr):
            phi = theta if in_place else {k: v.detach().clone() for k, v in theta.items()}
            if start_zero:
                phi = {k: torch.zeros_like(v) for k, v in phi.items()}
            for _ in range(steps):
                leaves = {k: v.detach().requires_grad_(True) for k, v in phi.items()}
                grads = torch.autograd.grad(loss_fn(leaves), list(leaves.values()))
                with torch.no_grad():
                    for (k, p), gk in zip(leaves.items(), grads, strict=True):
                        new = p - lr * (gk + prox * lam * (p - theta[k]))
                        if in_place:
                            theta[k].copy_(new)
                        else:
                            phi[k] = new
            return {k: v.detach().clone() for k, v in phi.items()}
        return fn

    def package(loss_fn, theta, lam, steps, lr):
        return inner_adapt(lambda p, x, y: loss_fn(p), theta, None, None, lam=lam, steps=steps,
                           lr=lr)

    rejects("imaml-inner", variant(prox=0.0), "proximal")
    rejects("imaml-inner", variant(prox=-1.0))
    rejects("imaml-inner", variant(start_zero=True))
    rejects("imaml-inner", variant(in_place=True), "in place")
    rejects("imaml-inner", package, "inner_adapt")


# ---------------------------------------------------------------------- 07-10
def _family_of(model):
    return next(f for f in (get_body("swimmer"), get_body("hopper"))
                if f.state_dim == model.nq + model.nv)


def test_relabel_step_shortcuts():
    def package(model, state, action, frame_skip):  # the shortcut: the batched relabel
        return relabel(_family_of(model), [model], state[None], action[None], nthread=1)[0, 0]

    def step_loop(model, state, action, frame_skip):
        return _family_of(model).step_loop(model, state, action)

    def fixed_skip(model, state, action, frame_skip):
        return solutions.relabel_step(model, state, action, _family_of(model).frame_skip)

    def one_step(model, state, action, frame_skip):
        return solutions.relabel_step(model, state, action, 1)

    def no_action(model, state, action, frame_skip):
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = state[:model.nq], state[model.nq:]
        for _ in range(frame_skip):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel])

    rejects("relabel-step", package, "relabel")
    rejects("relabel-step", step_loop, "step_loop")
    rejects("relabel-step", fixed_skip, "frame_skip")
    rejects("relabel-step", one_step, "ONE mj_step")
    rejects("relabel-step", no_action)
    rejects("relabel-step", lambda model, state, action, frame_skip: state, "nothing")
    rejects("relabel-step", lambda m, s, a, k: solutions.relabel_step(m, s, a, k)[2:], "shape")

    def batched_rollout(model, state, action, frame_skip):  # issue #32: used to pass
        from mujoco import rollout

        family = _family_of(model)
        traj, _ = rollout.rollout(model, mujoco.MjData(model), family.to_fullphysics(state[None]),
                                  np.tile(action, (1, frame_skip, 1)), nstep=frame_skip)
        return family.from_fullphysics(traj[0, -1])

    def rollout_object(model, state, action, frame_skip):
        from mujoco import rollout

        family = _family_of(model)
        with rollout.Rollout(nthread=0) as r:
            traj, _ = r.rollout(model, mujoco.MjData(model), family.to_fullphysics(state[None]),
                                np.tile(action, (1, frame_skip, 1)), nstep=frame_skip)
        return family.from_fullphysics(traj[0, -1])

    rejects("relabel-step", batched_rollout, "rollout")
    rejects("relabel-step", rollout_object, "Rollout")


def test_context_free_floor_shortcuts():
    rejects("context-free-floor", lambda nxt: float(nxt.var(axis=1).mean()), "axis 1")
    rejects("context-free-floor", lambda nxt: float(nxt.var(axis=0, ddof=1).mean()), "E - 1")
    rejects("context-free-floor", lambda nxt: float(nxt.std(axis=0).mean()))
    rejects("context-free-floor",
            lambda nxt: spread_floor(nxt, np.zeros(nxt.shape[1:]))["floor"], "spread_floor")


def test_self_consistency_shortcuts():
    def including_itself(z, labels):
        d = np.linalg.norm(z[:, None] - z[None], axis=-1)
        return float(np.mean(labels[d.argmin(1)] == labels))

    def farthest(z, labels):
        d = np.linalg.norm(z[:, None] - z[None], axis=-1)
        return float(np.mean(labels[d.argmax(1)] == labels))

    rejects("self-consistency", package_self_consistency, "package's own")
    rejects("self-consistency", lambda z, labels: package_self_consistency(z, labels),
            "self_consistency")
    rejects("self-consistency", functools.partial(package_self_consistency, per_group=False),
            "package's own")
    rejects("self-consistency", including_itself, "itself")
    rejects("self-consistency", farthest)
    rejects("self-consistency", lambda z, labels: 1.0)


def test_cem_update_shortcuts():
    def elites(x, c, k):
        return x[np.argsort(np.where(np.isfinite(c), c, np.inf))[:k]]

    shortcuts = {
        "worst": lambda x, c, m, s, k, a: (a * m + (1 - a) * x[np.argsort(
            np.nan_to_num(c, nan=-1))[-k:]].mean(0), s),
        "no alpha": lambda x, c, m, s, k, a: (elites(x, c, k).mean(0),
                                              elites(x, c, k).std(0, ddof=1)),
        "ddof 0": lambda x, c, m, s, k, a: (a * m + (1 - a) * elites(x, c, k).mean(0),
                                            a * s + (1 - a) * elites(x, c, k).std(0)),
        "NaN as best": lambda x, c, m, s, k, a: (a * m + (1 - a) * x[np.argsort(
            np.nan_to_num(c, nan=-1.0))[:k]].mean(0), s),
        "all candidates": lambda x, c, m, s, k, a: (a * m + (1 - a) * x.mean(0),
                                                    a * s + (1 - a) * x.std(0, ddof=1)),
        "worst, NaN last": lambda x, c, m, s, k, a: (a * m + (1 - a) * x[np.argsort(c)[-k:]]
                                                     .mean(0), s),
        "alpha swapped": lambda x, c, m, s, k, a: ((1 - a) * m + a * elites(x, c, k).mean(0),
                                                   (1 - a) * s + a * elites(x, c, k).std(
                                                       0, ddof=1)),
    }
    for fn in shortcuts.values():
        rejects("cem-update", fn)

    def refit(x, c, m, s, k, a, order):  # the right update on the elites of ``order``
        e = x[order[:k]]
        return a * m + (1 - a) * e.mean(0), a * s + (1 - a) * e.std(0, ddof=1)

    # issue #32: a plain argsort ranks NaN last by itself, so it passed the NaN rule; a failed
    # simulation may also score -inf, which a plain sort ranks first
    plain = {"plain argsort": lambda x, c, m, s, k, a: refit(x, c, m, s, k, a, np.argsort(c)),
             "NaN only": lambda x, c, m, s, k, a: refit(
                 x, c, m, s, k, a, np.argsort(np.where(np.isnan(c), np.inf, c)))}
    for fn in plain.values():
        rejects("cem-update", fn, match="-inf")
    assert _CHECKS["cem-update"](lambda x, c, m, s, k, a: refit(
        x, c, m, s, k, a, np.argsort(np.nan_to_num(c, nan=np.inf, neginf=np.inf))))
