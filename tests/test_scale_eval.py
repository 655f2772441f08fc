"""Evaluation's fast path (issue 20): the same MSE as the plain path on the same contexts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from iida_lite.data.context import LARGE_ENV, ContextDataset, ContextSampling
from iida_lite.models.registry import make_model
from iida_lite.train.loop import per_transition_mse


def _data(n_envs: int, per_env: int, ds: int = 3, da: int = 2, seed: int = 0) -> ContextDataset:
    rng = np.random.default_rng(seed)
    env = np.repeat(np.arange(n_envs), per_env)
    rng.shuffle(env)  # environments interleaved, as after a merge of paths
    s = rng.normal(size=(env.size, ds))
    a = rng.uniform(-1, 1, size=(env.size, da))
    gain = rng.normal(size=(n_envs, ds, da))
    s2 = s + 0.1 * np.einsum("mij,mj->mi", gain[env], a) + 0.01 * rng.normal(size=s.shape)
    return ContextDataset.from_arrays(s, a, s2, env, params=rng.normal(size=(n_envs, 2)),
                                      param_names=("p0", "p1"), family="synthetic")


MODELS = [("dr", {}), ("explicit", {}), ("iida-mean", {}), ("iida-lstm", {"num_layers": 1}),
          ("iida-transformer", {"block": "faithful"}),
          ("iida-transformer", {"block": "standard"}),
          ("iida-transformer", {"block": "standard", "n_layers": 2})]


def _trained_like(method: str, data: ContextDataset, overrides: dict):
    """A model with its normaliser fitted and weights moved off their initial values (so that
    the no-context vector, LayerNorm gains and biases all matter)."""
    model = make_model(method, data.state_dim, data.action_dim, data.params.shape[1], seed=3,
                       **overrides)
    model.fit_normalizer(data)
    with torch.no_grad():
        g = torch.Generator().manual_seed(0)
        for p in model.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=g))
    return model


@pytest.mark.parametrize("method,overrides", MODELS)
@pytest.mark.parametrize("n_context", [0, 1, 8])
def test_fast_equals_plain_small_envs(method, overrides, n_context):
    data = _data(6, 40)
    model = _trained_like(method, data, overrides)
    model.train()  # the fast path switches to eval mode itself and restores the mode
    for sampling in (ContextSampling(), ContextSampling.original()):
        plain = per_transition_mse(model, data, n_context, seed=5, batch_size=37,
                                   sampling=sampling, fast=False)
        fast = per_transition_mse(model, data, n_context, seed=5, batch_size=37,
                                  sampling=sampling)
        assert fast.shape == plain.shape == (data.n_transitions,)
        np.testing.assert_allclose(fast, plain, rtol=1e-4, atol=1e-7)
        assert abs(fast.mean() - plain.mean()) <= 1e-5 * plain.mean()
    assert model.training


@pytest.mark.parametrize("method,overrides", [("iida-mean", {}),
                                              ("iida-transformer", {"block": "standard"})])
def test_fast_equals_plain_large_envs(method, overrides):
    """Environments above LARGE_ENV draw by rejection (the paper-scale bodies' sampler)."""
    data = _data(2, LARGE_ENV + 200)
    model = _trained_like(method, data, overrides)
    plain = per_transition_mse(model, data, 32, seed=1, batch_size=1024, fast=False)
    fast = per_transition_mse(model, data, 32, seed=1, batch_size=1024)
    np.testing.assert_allclose(fast, plain, rtol=1e-4, atol=1e-7)


def test_fast_path_differs_when_the_contexts_differ():
    """The check above can fail: another seed gives other contexts, other errors."""
    data = _data(6, 40)
    model = _trained_like("iida-mean", data, {})
    a = per_transition_mse(model, data, 4, seed=5)
    b = per_transition_mse(model, data, 4, seed=6)
    assert np.abs(a - b).max() > 1e-4


@pytest.mark.parametrize("per_env", [40, LARGE_ENV + 100])
def test_unordered_draws_are_the_same_sets(per_env):
    data = _data(3, per_env)
    q = np.arange(0, data.n_transitions, 7)
    for n in (1, 5, 16):
        r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
        a = data.context_indices(q, n, r1)
        b = data.context_indices(q, n, r2, ordered=False)
        np.testing.assert_array_equal(np.sort(a, 1), np.sort(b, 1))
        assert r1.random() == r2.random()  # the generators advanced alike


def test_point_features_shape_checked():
    data = _data(3, 20)
    model = _trained_like("iida-mean", data, {})
    with pytest.raises(ValueError, match="points must have shape"):
        model.point_features(torch.zeros(4, data.context_dim + 1))


def test_batches_without_context_points_are_the_same_batches():
    """Training a context-free model gathers no points but draws the same batches."""
    # a small data set (random keys) and one above LARGE_ENV per environment (rejection draws)
    for data in (_data(6, 40), _data(2, LARGE_ENV + 50)):
        r1, r2 = np.random.default_rng(4), np.random.default_rng(4)
        for _ in range(3):
            full = data.sample_batch(16, 8, r1)
            bare = data.sample_batch(16, 8, r2, gather_context=False)
            assert bare.context.shape == (16, 0, data.context_dim)
            for name in ("s", "a", "s_next", "env_ids", "params"):
                assert torch.equal(getattr(full, name), getattr(bare, name))
        assert r1.random() == r2.random()  # the generators advanced alike


def _distinct_draws_before(avail, n, rng):
    """The rejection draw as it was before rows without repeats stopped being re-sorted."""
    avail = np.asarray(avail, dtype=np.int64)
    out = (rng.random((avail.size, n)) * avail[:, None]).astype(np.int64)
    while True:
        order = np.argsort(out, axis=1)
        srt = np.take_along_axis(out, order, 1)
        rows, cols = np.nonzero(srt[:, 1:] == srt[:, :-1])
        if rows.size == 0:
            break
        cols = order[rows, cols + 1]
        out[rows, cols] = (rng.random(rows.size) * avail[rows]).astype(np.int64)
    return np.take_along_axis(out, np.argsort(rng.random(out.shape), axis=1), 1)


@pytest.mark.parametrize("n,low,high", [(128, 512, 5000), (32, 128, 300), (5, 20, 40)])
def test_rejection_draw_is_unchanged(n, low, high):
    from iida_lite.data.context import _distinct_draws

    avail = np.random.default_rng(0).integers(low, high, size=700)
    a = _distinct_draws_before(avail, n, np.random.default_rng(11))
    r = np.random.default_rng(11)
    b = _distinct_draws(avail, n, r)
    np.testing.assert_array_equal(a, b)
    c = _distinct_draws(avail, n, np.random.default_rng(11), ordered=False)
    np.testing.assert_array_equal(np.sort(a, 1), c)
    assert all(np.unique(row).size == n for row in b)


def test_context_normalisation_is_bitwise_the_slice_rule():
    data = _data(3, 20)
    model = _trained_like("iida-mean", data, {})
    n, ds, da = model.normalizer, data.state_dim, data.action_dim
    x = torch.as_tensor(data.points()[None])
    ref = torch.cat([n.states(x[..., :ds]), n.actions(x[..., ds:ds + da]),
                     n.states(x[..., ds + da:])], dim=-1)
    assert torch.equal(n.context(x), ref)
