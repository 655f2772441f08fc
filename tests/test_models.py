"""Models: the common interface, the normaliser, the registry and its errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.models.dynamics import DynamicsMLP, Normalizer
from iida_lite.models.encoders import MeanEncoder
from iida_lite.models.iida import DRModel, IIDAModel
from iida_lite.models.registry import MODEL_REGISTRY, make_model, model_fields, register_model

DS, DA = 2, 1
SMALL = {
    "dr": {"hidden": (32, 32)},
    "iida-mean": {"hidden": (32, 32), "encoder_hidden": 32},
    "iida-lstm": {"hidden": (32, 32), "encoder_hidden": 32},
    "iida-transformer": {"hidden": (32, 32), "d_model": 20, "n_heads": 2},
    "iida-transformer-faithful": {"hidden": (32, 32), "d_model": 20, "n_heads": 2,
                                  "block": "faithful"},
}


def _build(key: str, **kw) -> torch.nn.Module:
    name = "iida-transformer" if key.startswith("iida-transformer") else key
    return make_model(name, DS, DA, seed=0, **{**SMALL[key], **kw})


def _dataset(n_envs: int = 6, per_env: int = 20, seed: int = 0) -> ContextDataset:
    """Scaled, offset states so that normalisation matters: s' = s + k_e * [a, -a] + 0.1."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(0.5, 2.0, size=n_envs)
    env = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(5.0, 3.0, size=(env.size, DS))
    a = rng.uniform(-2, 2, size=(env.size, DA))
    s2 = s + k[env, None] * np.concatenate([a, -a], axis=1) + 0.1
    return ContextDataset.from_arrays(s, a, s2, env, params=k[:, None], param_names=["k"])


def _batch(ds: ContextDataset, n: int, b: int = 16, seed: int = 0):
    return ds.sample_batch(b, n, np.random.default_rng(seed))


@pytest.mark.parametrize("key", list(SMALL))
@pytest.mark.parametrize("n", [0, 1, 8])
def test_interface_for_any_n(key: str, n: int) -> None:
    ds = _dataset()
    model = _build(key)
    model.fit_normalizer(ds)
    batch = _batch(ds, n)
    pred = model(batch.s, batch.a, batch.context)
    assert pred.shape == (16, DS) and torch.isfinite(pred).all()
    loss = model.loss(batch)
    assert loss.dim() == 0 and torch.isfinite(loss)
    assert model.predict(batch).shape == (16, DS)
    assert model.state_dim == DS and model.action_dim == DA and model.name in MODEL_REGISTRY
    assert not model.needs_params
    if model.uses_context:
        z = model.encode(batch.context)
        assert z.shape == (16, 8) and torch.isfinite(z).all()


@pytest.mark.parametrize("key", [k for k in SMALL if k != "dr"])
def test_gradients_reach_the_encoder(key: str) -> None:
    ds = _dataset()
    model = _build(key)
    model.fit_normalizer(ds)
    model.train()
    model.loss(_batch(ds, 5)).backward()
    for pname, p in model.encoder.named_parameters():
        if pname != "no_context":
            assert p.grad is not None and p.grad.abs().sum() > 0, pname
    assert all(p.grad is not None for p in model.dynamics.parameters())
    model.zero_grad()
    model.loss(_batch(ds, 0)).backward()
    assert model.encoder.no_context.grad.abs().sum() > 0


def test_dr_ignores_the_context() -> None:
    ds = _dataset()
    model = _build("dr")
    model.fit_normalizer(ds)
    b8, b0 = _batch(ds, 8), _batch(ds, 0)
    with torch.no_grad():
        torch.testing.assert_close(model(b8.s, b8.a, b8.context), model(b0.s, b0.a, None))
    assert not model.uses_context


def test_iida_uses_the_context() -> None:
    ds = _dataset()
    model = _build("iida-mean")
    model.fit_normalizer(ds)
    b = _batch(ds, 4)
    with torch.no_grad():
        assert not torch.allclose(model(b.s, b.a, b.context), model(b.s, b.a, b.context * 0))


def test_normalizer_statistics_and_inverse() -> None:
    ds = _dataset()
    norm = Normalizer(DS, DA).fit(ds)
    assert norm.is_fitted
    s, a, s2 = (torch.as_tensor(x) for x in (ds.states, ds.actions, ds.next_states))
    y = norm.target(s, s2)
    torch.testing.assert_close(y.mean(0), torch.zeros(DS), atol=1e-5, rtol=0)
    torch.testing.assert_close(y.std(0, unbiased=False), torch.ones(DS), atol=1e-4, rtol=0)
    torch.testing.assert_close(norm.next_state(s, y), s2, atol=1e-4, rtol=0)
    torch.testing.assert_close(norm.states(s).std(0, unbiased=False), torch.ones(DS),
                               atol=1e-4, rtol=0)
    ctx = torch.as_tensor(ds.points())[None]
    nc = norm.context(ctx)[0]
    torch.testing.assert_close(nc[:, :DS], norm.states(s))
    torch.testing.assert_close(nc[:, DS:DS + DA], norm.actions(a))
    torch.testing.assert_close(nc[:, DS + DA:], norm.states(s2))


def test_constant_dimension_gets_unit_std() -> None:
    ds = ContextDataset.from_arrays(np.ones((10, 1)), np.arange(10.0), np.ones((10, 1)),
                                    np.zeros(10, dtype=int))
    norm = Normalizer(1, 1).fit(ds)
    assert norm.s_std.item() == 1.0 and norm.d_std.item() == 1.0


def test_predictions_are_in_original_units() -> None:
    """A dynamics net that outputs 0 predicts s + mean delta (the mean change)."""
    ds = _dataset()
    model = _build("dr")
    model.fit_normalizer(ds)
    last = model.dynamics.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()
    b = _batch(ds, 0)
    mean_delta = torch.as_tensor((ds.next_states - ds.states).mean(0))
    torch.testing.assert_close(model.predict(b), b.s + mean_delta, atol=1e-5, rtol=0)


def test_seeded_builds_are_identical_and_leave_global_rng_alone() -> None:
    state = torch.get_rng_state()
    m1, m2 = _build("iida-lstm"), _build("iida-lstm")
    assert torch.equal(torch.get_rng_state(), state)
    for (k, v1), v2 in zip(m1.state_dict().items(), m2.state_dict().values(), strict=True):
        assert torch.equal(v1, v2), k
    assert m1.spec == {"name": "iida-lstm", "state_dim": DS, "action_dim": DA, "param_dim": None,
                       "seed": 0, "overrides": SMALL["iida-lstm"]}


def test_paper_defaults() -> None:
    model = make_model("iida-transformer", DS, DA)
    assert model.encoder.block_type == "standard" and model.latent_dim == 8
    assert model.dynamics.hidden == (256, 256)
    assert make_model("iida-lstm", DS, DA).encoder.num_layers == 2
    assert model_fields("iida-mean") == {"latent_dim": 8, "encoder_hidden": 256,
                                         "hidden": (256, 256)}


def test_make_model_errors() -> None:
    with pytest.raises(KeyError, match="iida-mean") as info:
        make_model("iida-gru", DS, DA)
    assert "allowed names" in str(info.value) and "dr" in str(info.value)
    with pytest.raises(TypeError, match="latent_dim"):
        make_model("iida-mean", DS, DA, latnet_dim=4)
    with pytest.raises(TypeError, match="allowed fields"):
        make_model("dr", DS, DA, latent_dim=4)
    for bad in (0, -1, 2.5, True, "2"):
        with pytest.raises(ValueError, match="state_dim"):
            make_model("dr", bad, DA)
    with pytest.raises(ValueError, match="action_dim"):
        make_model("iida-mean", DS, 0)
    with pytest.raises(ValueError, match="param_dim"):
        make_model("dr", DS, DA, param_dim=0)
    with pytest.raises(ValueError, match="faithful"):
        make_model("iida-transformer", DS, DA, block="post-ln")


def test_input_shape_errors() -> None:
    ds = _dataset()
    model = _build("iida-mean")
    b = _batch(ds, 3)
    with pytest.raises(ValueError, match="context must have shape"):
        model(b.s, b.a, b.context[..., :4])
    with pytest.raises(ValueError, match="needs a context"):
        model(b.s, b.a, None)
    with pytest.raises(ValueError, match=r"s must have shape \(B, 2\)"):
        model(b.s[:, :1], b.a, b.context)
    other = ContextDataset.from_arrays(np.zeros((4, 3)), np.zeros((4, 1)), np.zeros((4, 3)),
                                       np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="state_dim=3"):
        model.fit_normalizer(other)


def test_parts_must_agree() -> None:
    with pytest.raises(ValueError, match="inconsistent IIDA parts"):
        IIDAModel(MeanEncoder(5, 8), DynamicsMLP(5, 2))
    with pytest.raises(ValueError, match="in_dim"):
        DRModel(DynamicsMLP(2, 2))


def test_register_model() -> None:
    def build_tiny(state_dim, action_dim, param_dim=None, *, width: int = 4):
        return DRModel(DynamicsMLP(state_dim + action_dim, state_dim, (width,)))

    try:
        register_model("tiny", build_tiny)
        model = make_model("tiny", DS, DA, width=3)
        assert model.name == "tiny" and model.spec["overrides"] == {"width": 3}
        with pytest.raises(ValueError, match="already registered"):
            register_model("tiny", build_tiny)
        register_model("tiny", build_tiny, overwrite=True)
        with pytest.raises(TypeError, match="state_dim, action_dim, param_dim"):
            register_model("broken", lambda d, a: None)
    finally:
        MODEL_REGISTRY.pop("tiny", None)
