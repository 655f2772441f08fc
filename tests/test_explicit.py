"""Explicit identification (oracle): the true parameters as extra inputs."""

import numpy as np
import pytest
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.models.explicit import ExplicitIDModel
from iida_lite.models.registry import make_model
from iida_lite.train.checkpoints import load_model, save_model
from iida_lite.train.loop import TrainConfig, evaluate, fit


def toy(n_envs, per_env, seed, with_params=True):
    """s' = s + k_e a with a gain k_e ~ U[0.5, 2] per environment (ds = da = 1); a second,
    constant parameter checks that a zero-variance column is harmless."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(0.5, 2.0, n_envs)
    ids = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(ids.size, 1))
    a = rng.uniform(-1, 1, size=(ids.size, 1))
    params = np.stack([k, np.full(n_envs, 3.0)], axis=1) if with_params else None
    names = ["k", "const"] if with_params else None
    return ContextDataset.from_arrays(s, a, s + k[ids, None] * a, ids, params=params,
                                      param_names=names, family="toy")


CFG = TrainConfig(steps=300, batch_size=32, eval_every=300, device="cpu")


@pytest.fixture(scope="module")
def data():
    return toy(32, 40, 0), toy(8, 40, 1)


@pytest.fixture(scope="module")
def trained(data):
    train, val = data
    out = {}
    for name in ("dr", "explicit"):
        model = make_model(name, 1, 1, None if name == "dr" else 2, seed=0, hidden=(64, 64))
        fit(model, train, val, CFG)
        out[name] = model
    return out


def test_explicit_id_beats_dr_by_far(trained, data):
    _, val = data
    dr, ex = evaluate(trained["dr"], val, 8), evaluate(trained["explicit"], val, 8)
    print(f"toy family val MSE: DR {dr:.4f}, Explicit ID {ex:.4f} (x{dr / ex:.0f} lower)")
    assert ex < 0.2 * dr


def test_param_statistics_are_fitted_per_transition(trained, data):
    train, _ = data
    m = trained["explicit"]
    p = train.params[train.env_ids]
    np.testing.assert_allclose(m.p_mean.numpy(), p.mean(0), rtol=1e-5)
    np.testing.assert_allclose(m.p_std.numpy(), [p[:, 0].std(), 1.0], rtol=1e-5)


def test_missing_params_are_clear_errors(trained, data):
    ex = trained["explicit"]
    bare_train, bare_val = toy(4, 20, 2, with_params=False), toy(2, 20, 3, with_params=False)
    with pytest.raises(ValueError, match=r"needs the true environment parameters.*params="):
        fit(make_model("explicit", 1, 1, 2), bare_train, bare_val, CFG.replace(steps=1))
    batch = bare_val.make_batch(np.arange(4), 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"needs batch.params.*from_arrays"):
        ex(batch.s, batch.a, batch.context, batch.params)
    _, val = data
    good = val.make_batch(np.arange(4), 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"params must have shape \(4, 2\)"):
        ex(good.s, good.a, good.context, good.params[:, :1])


def test_param_dim_is_required():
    with pytest.raises(ValueError, match="param_dim"):
        make_model("explicit", 1, 1)
    assert isinstance(make_model("explicit", 3, 2, param_dim=4), ExplicitIDModel)


def test_dataset_with_the_wrong_number_of_params_is_refused(data):
    train, val = data
    with pytest.raises(ValueError, match="param_dim=3"):
        fit(make_model("explicit", 1, 1, 3), train, val, CFG.replace(steps=1))


def test_save_load_round_trip(trained, data, tmp_path):
    name = "explicit"
    _, val = data
    model = trained[name]
    back = load_model(save_model(model, tmp_path / f"{name}.pt"))
    assert type(back) is type(model) and back.param_dim == 2
    torch.testing.assert_close(back.p_std, model.p_std)
    assert evaluate(back, val, 8) == pytest.approx(evaluate(model, val, 8), rel=1e-6)
