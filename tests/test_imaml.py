"""iMAML: the implicit hypergradient against exact references, and the model end to end."""

import numpy as np
import pytest
import torch
from torch.func import functional_call, grad, hessian

from iida_lite.data.context import ContextBatch, ContextDataset
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.imaml import (
    IMAMLConfig,
    IMAMLModel,
    conjugate_gradient,
    implicit_meta_gradient,
    inner_adapt,
    map_tasks,
)
from iida_lite.models.registry import make_model, model_fields
from iida_lite.train.checkpoints import load_model, save_model
from iida_lite.train.loop import TrainConfig, evaluate, fit

F64 = torch.float64


# ---------------------------------------------------------------------- a tiny 1 -> 4 -> 1 MLP
HID = 4
P = 3 * HID + 1  # 13 flat parameters


def tiny_mlp(w, x):
    w1, b1 = w[:HID].reshape(HID, 1), w[HID:2 * HID]
    w2, b2 = w[2 * HID:3 * HID].reshape(1, HID), w[3 * HID]
    return torch.tanh(x @ w1.T + b1) @ w2.T + b2


def tiny_loss(p, x, y):
    return torch.mean((tiny_mlp(p["w"], x) - y) ** 2)


def tiny_task():
    g = torch.Generator().manual_seed(0)
    theta = {"w": 0.8 * torch.randn(P, generator=g, dtype=F64)}
    x = torch.linspace(-2, 2, 6, dtype=F64)[:, None]
    xq = torch.tensor([[0.7], [-1.1]], dtype=F64)
    return theta, x, torch.sin(1.3 * x) + 0.1, xq, torch.sin(1.3 * xq) + 0.1


TIGHT = {"steps": 400, "lr": 0.1}  # inner GD solved to ~1e-13 stationarity on the tiny task


def rel(a, b):
    return float((a - b).norm() / b.norm())


def test_cg_hypergradient_matches_the_exact_solve():
    theta, x, y, xq, yq = tiny_task()
    lam = 2.0
    phi = inner_adapt(tiny_loss, theta, x, y, lam=lam, **TIGHT)
    stat = grad(tiny_loss)(phi, x, y)["w"] + lam * (phi["w"] - theta["w"])
    assert stat.norm() < 1e-10  # phi is the inner minimiser
    gq = grad(tiny_loss)(phi, xq, yq)
    h = hessian(lambda w: tiny_loss({"w": w}, x, y))(phi["w"])
    a = torch.eye(P, dtype=F64) + h / lam
    assert torch.linalg.eigvalsh(a).min() > 0  # SPD here, so CG must converge in P steps
    exact = torch.linalg.solve(a, gq["w"])
    full, info = implicit_meta_gradient(tiny_loss, phi, x, y, gq, lam=lam, cg_steps=P)
    assert rel(full["w"], exact) < 1e-6
    assert not bool(info["negative_curvature"])
    five, _ = implicit_meta_gradient(tiny_loss, phi, x, y, gq, lam=lam, cg_steps=5)
    err5 = rel(five["w"], exact)
    print(f"hypergradient relative error: {P} CG steps {rel(full['w'], exact):.2e}, "
          f"5 CG steps {err5:.2e}")
    assert err5 < 1e-2
    # the solve matters: the first-order gradient is measurably different
    assert rel(gq["w"], exact) > 10 * err5


def test_closed_form_linear_model():
    """Linear model + MSE: phi* = (H + lam I)^-1 (b + lam theta); autograd through it must equal
    the inner loop + implicit CG meta-gradient."""
    g = torch.Generator().manual_seed(1)
    n, d, lam = 10, 4, 1.5
    x = torch.randn(n, d, generator=g, dtype=F64)
    y = torch.randn(n, 1, generator=g, dtype=F64)
    xq = torch.randn(3, d, generator=g, dtype=F64)
    yq = torch.randn(3, 1, generator=g, dtype=F64)
    theta0 = torch.randn(d, generator=g, dtype=F64)

    def lin_loss(p, xx, yy):
        return torch.mean((xx @ p["w"][:, None] - yy) ** 2)

    h = 2.0 / n * x.T @ x
    b = 2.0 / n * (x.T @ y)[:, 0]
    theta = theta0.clone().requires_grad_(True)
    phi_cf = torch.linalg.solve(h + lam * torch.eye(d, dtype=F64), b + lam * theta)
    lin_loss({"w": phi_cf}, xq, yq).backward()

    ev = torch.linalg.eigvalsh(h + lam * torch.eye(d, dtype=F64))
    lr = 2.0 / float(ev.min() + ev.max())  # optimal GD step: converges fast
    phi = inner_adapt(lin_loss, {"w": theta0}, x, y, lam=lam, steps=200, lr=lr)
    assert rel(phi["w"], phi_cf.detach()) < 1e-12
    gq = grad(lin_loss)(phi, xq, yq)
    mg, _ = implicit_meta_gradient(lin_loss, phi, x, y, gq, lam=lam, cg_steps=d)
    assert rel(mg["w"], theta.grad) < 1e-8


def test_finite_differences_of_the_outer_objective():
    theta, x, y, xq, yq = tiny_task()
    lam = 2.0

    def outer(th):  # L_query(phi*(theta)), inner problem solved tightly
        return tiny_loss(inner_adapt(tiny_loss, {"w": th}, x, y, lam=lam, **TIGHT), xq, yq)

    phi = inner_adapt(tiny_loss, theta, x, y, lam=lam, **TIGHT)
    mg, _ = implicit_meta_gradient(tiny_loss, phi, x, y, grad(tiny_loss)(phi, xq, yq), lam=lam,
                                   cg_steps=P)
    eps, coords = 1e-5, [0, 3, 6, 9, 12]
    shifts = torch.zeros(2 * len(coords), P, dtype=F64)
    for i, k in enumerate(coords):
        shifts[2 * i, k], shifts[2 * i + 1, k] = eps, -eps
    vals = map_tasks(outer, (), (theta["w"] + shifts,))  # all perturbations at once (vmap)
    fd = (vals[0::2] - vals[1::2]) / (2 * eps)
    err = float((fd - mg["w"][coords]).abs().max() / mg["w"].abs().max())
    print(f"finite differences vs implicit gradient: max relative deviation {err:.1e}")
    assert err < 1e-4


def test_large_lambda_gives_the_plain_query_gradient():
    theta, x, y, xq, yq = tiny_task()
    lam = 1e6
    phi = inner_adapt(tiny_loss, theta, x, y, lam=lam, steps=20, lr=0.5 / lam)
    mg, _ = implicit_meta_gradient(tiny_loss, phi, x, y, grad(tiny_loss)(phi, xq, yq), lam=lam,
                                   cg_steps=5)
    assert rel(mg["w"], grad(tiny_loss)(theta, xq, yq)["w"]) < 1e-4


def test_cg_stops_at_negative_curvature():
    b = {"v": torch.tensor([1.0, 1.0], dtype=F64)}
    # indefinite at once: p^T A p = -1 + 1 = 0 -> identity fallback (first-order direction)
    x, info = conjugate_gradient(lambda p: {"v": torch.tensor([-1.0, 1.0], dtype=F64) * p["v"]},
                                 b, 5)
    assert torch.equal(x["v"], b["v"]) and bool(info["negative_curvature"])
    assert int(info["iterations"]) == 0
    # SPD: exact after 2 steps, and later iterations change nothing
    d = torch.tensor([2.0, 5.0], dtype=F64)
    x, info = conjugate_gradient(lambda p: {"v": d * p["v"]}, b, 6)
    torch.testing.assert_close(x["v"], b["v"] / d)
    assert int(info["iterations"]) == 2 and not bool(info["negative_curvature"])


# ---------------------------------------------------------------------- the model
def tiny_model(**kw):
    fields = {"hidden": (3,), "inner_steps": 4, "inner_lr": 0.05, "lam": 20.0, "cg_steps": 13}
    fields.update(kw)
    return make_model("imaml", 1, 1, seed=3, **fields).double()


def random_batch(b=3, n=5, seed=0, ds=1, da=1):
    g = torch.Generator().manual_seed(seed)
    ctx = torch.randn(b, n, 2 * ds + da, generator=g, dtype=F64)
    s, a = torch.randn(b, ds, generator=g, dtype=F64), torch.randn(b, da, generator=g, dtype=F64)
    return ContextBatch(s, a, s + 0.5 * a, ctx, torch.arange(b))


def dense_meta_gradient(model, batch, first_order=False):
    """sum_b (I + H_b / lam)^-1 dL/dphi_b with dense Hessians (the reference)."""
    names = model._param_names
    shapes = [p.shape for _, p in model.dynamics.named_parameters()]
    sizes = [int(np.prod(s)) for s in shapes]

    def unflat(f):
        return {k: t.reshape(s) for k, t, s in zip(names, torch.split(f, sizes), shapes,
                                                    strict=True)}

    phi = model.adapted_params(batch.context)
    x, y = model.support_set(batch.context)
    xq = model._inputs(batch.s, batch.a)
    yq = model.normalizer.target(batch.s, batch.s_next)
    bsz = batch.s.shape[0]
    total = 0
    for i in range(bsz):
        f = torch.cat([phi[k][i].reshape(-1) for k in names])

        def query(w, i=i):
            pred = functional_call(model.dynamics, unflat(w), (xq[i:i + 1],))
            return torch.mean((pred - yq[i:i + 1]) ** 2) / bsz

        g = grad(query)(f)
        if first_order:
            total = total + g
            continue
        h = hessian(lambda w, i=i: model.task_loss(unflat(w), x[i], y[i]))(f)
        a = torch.eye(f.numel(), dtype=F64) + h / model.config.lam
        assert torch.linalg.eigvalsh(a).min() > 0
        total = total + torch.linalg.solve(a, g)
    return total


def model_grad(model, batch):
    model.zero_grad()
    model.loss(batch).backward()
    return torch.cat([p.grad.reshape(-1) for _, p in model.dynamics.named_parameters()])


@pytest.mark.parametrize("first_order", [False, True])
def test_model_loss_backward_is_the_imaml_meta_gradient(first_order):
    model = tiny_model(first_order=first_order)
    batch = random_batch()
    got = model_grad(model, batch)
    ref = dense_meta_gradient(model, batch, first_order)
    assert rel(got, ref) < 1e-6
    if not first_order:
        info = model.last_cg_info
        assert info["iterations"].shape == (3,) and not info["negative_curvature"].any()


def test_vmap_loop_and_chunking_give_the_same_numbers():
    batch = random_batch(b=5)
    ref_model = tiny_model(cg_steps=5)
    ref = model_grad(ref_model, batch)
    for kw in ({"vectorize": False}, {"task_chunk": 2}):
        m = tiny_model(cg_steps=5, **kw)
        torch.testing.assert_close(model_grad(m, batch), ref)
        assert m.last_cg_info["iterations"].shape == (5,)  # every chunk's tasks
        with torch.no_grad():
            torch.testing.assert_close(m(batch.s, batch.a, batch.context),
                                       ref_model(batch.s, batch.a, batch.context))


def test_prediction_adapts_only_with_context():
    m = tiny_model()
    batch = random_batch()
    plain = m.normalizer.next_state(batch.s, m.dynamics(m._inputs(batch.s, batch.a)))
    with torch.no_grad():
        none = m(batch.s, batch.a, batch.context[:, :0])
        adapted = m(batch.s, batch.a, batch.context)
    torch.testing.assert_close(none, plain)
    assert not torch.allclose(adapted, plain)
    m0 = tiny_model(inner_steps=0)
    with torch.no_grad():
        torch.testing.assert_close(m0(batch.s, batch.a, batch.context), plain)
    with pytest.raises(ValueError, match="context"):
        m(batch.s, batch.a, None)


def test_fields_are_checked():
    fields = model_fields("imaml")
    assert fields["hidden"] == (512, 512) and fields["inner_steps"] == 16
    assert fields["inner_lr"] == 1e-3 and fields["lam"] == 2.0 and fields["cg_steps"] == 5
    for bad, match in (({"lam": 0.0}, "lam"),
                       ({"cg_steps": 0}, "cg_steps"), ({"hidden": ()}, "hidden")):
        with pytest.raises(ValueError, match=match):
            IMAMLConfig(**bad)


# ---------------------------------------------------------------------- toy family end to end
def toy(n_envs, per_env, seed):
    """s' = s + k_e a with a hidden gain k_e ~ U[0.5, 2] per environment (ds = da = 1)."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(0.5, 2.0, n_envs)
    ids = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(ids.size, 1))
    a = rng.uniform(-1, 1, size=(ids.size, 1))
    return ContextDataset.from_arrays(s, a, s + k[ids, None] * a, ids, params=k[:, None],
                                      param_names=["k"], family="toy")


@pytest.fixture(scope="module")
def trained():
    train, val = toy(32, 40, 0), toy(8, 40, 1)
    model = make_model("imaml", 1, 1, seed=0, hidden=(32, 32), inner_steps=5, inner_lr=0.03,
                       lam=1.0)
    fit(model, train, val, TrainConfig(steps=80, lr=2.5e-3, batch_size=16, eval_every=80,
                                       device="cpu"))
    return model, val


def test_imaml_adapts_on_the_toy_family(trained):
    model, val = trained
    mse0, mse8 = evaluate(model, val, 0), evaluate(model, val, 8)
    print(f"toy family: query MSE without adaptation {mse0:.4f}, after adapting on 8 context "
          f"points {mse8:.4f} (gain x{mse0 / mse8:.1f})")
    assert mse8 < 0.5 * mse0


def test_inner_curve_starts_at_theta_and_goes_down(trained):
    model, val = trained
    idx = np.flatnonzero(val.env_ids == 0)
    t = {k: torch.as_tensor(v[idx]) for k, v in (("s", val.states), ("a", val.actions),
                                                  ("s2", val.next_states))}
    ctx = torch.as_tensor(val.points()[idx[:8]])
    curve = model.inner_curve(t["s"], t["a"], ctx, t["s2"], steps=5)
    assert len(curve) == 6
    with torch.no_grad():
        plain = model(t["s"], t["a"], ctx[None, :0].expand(idx.size, -1, -1))
    assert curve[0] == pytest.approx(float(((plain - t["s2"]) ** 2).mean()), rel=1e-5)
    assert curve[-1] < curve[0]
    with pytest.raises(ValueError, match="ONE environment"):
        model.inner_curve(t["s"], t["a"], ctx[None].expand(2, -1, -1), t["s2"])


def test_save_load_round_trip(trained, tmp_path):
    model, val = trained
    path = save_model(model, tmp_path / "imaml.pt")
    back = load_model(path)
    assert isinstance(back, IMAMLModel) and back.config == model.config
    assert evaluate(back, val, 8) == pytest.approx(evaluate(model, val, 8), rel=1e-6)


def test_planning_predictions_adapt_once_per_state_and_match_predict():
    """predict_candidates (one inner loop per state) == predict on the repeated batch."""
    m = tiny_model(cg_steps=3)
    batch = random_batch()
    g, p = 3, 5
    s, ctx = batch.s[:g], batch.context[:g]
    actions = torch.randn(g, p, batch.a.shape[1])
    fast = m.predict_candidates(s, actions, ctx)
    slow = DynamicsModel.predict_candidates(m, s, actions, ctx)  # the generic repeat path
    torch.testing.assert_close(fast, slow, rtol=1e-4, atol=1e-5)
    assert fast.shape == (g, p, s.shape[1])
