"""Training, evaluation and checkpoints; the science test on a toy family s' = s + k_e * a."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.models.registry import make_model
from iida_lite.train.checkpoints import load_checkpoint, load_model, save_model
from iida_lite.train.loop import TrainConfig, evaluate, fit, per_env_mse, per_transition_mse

SMALL = {"hidden": (32, 32), "encoder_hidden": 32}


def toy_family(n_envs: int, per_env: int, seed: int, dim: int = 1,
               k_range: tuple[float, float] = (-2.0, 2.0)) -> ContextDataset:
    """``s' = s + k_e * a`` with a hidden gain ``k_e ~ U(k_range)`` per environment.

    ``s, a ~ U(-1, 1)^dim``. Without context the best predictor is ``s + E[k] a``, with MSE
    ``Var(k) E[a^2] = (16/12)(1/3) ~ 0.44`` for ``k ~ U(-2, 2)``; 8 context points pin ``k_e``.
    """
    rng = np.random.default_rng(seed)
    k = rng.uniform(*k_range, size=(n_envs, dim))
    env = np.repeat(np.arange(n_envs), per_env)
    s = rng.uniform(-1, 1, size=(env.size, dim))
    a = rng.uniform(-1, 1, size=(env.size, dim))
    return ContextDataset.from_arrays(s, a, s + k[env] * a, env, params=k,
                                      param_names=[f"k{i}" for i in range(dim)], family="toy")


@pytest.fixture(scope="module")
def toy() -> dict[str, ContextDataset]:
    return {"train": toy_family(50, 64, seed=0), "val": toy_family(10, 64, seed=1),
            "test": toy_family(20, 64, seed=2)}


# ---------------------------------------------------------------------- the science test
def test_iida_identifies_the_hidden_gain(toy) -> None:
    """IIDA (mean encoder, paper sizes) beats DR by far on unseen environments."""
    cfg = TrainConfig(steps=400, eval_every=100)
    dr = make_model("dr", 1, 1, seed=0)
    iida = make_model("iida-mean", 1, 1, seed=0)
    fit(dr, toy["train"], toy["val"], cfg)
    fit(iida, toy["train"], toy["val"], cfg)
    mse_dr = evaluate(dr, toy["test"], n_context=8)
    mse_iida = evaluate(iida, toy["test"], n_context=8)
    assert 0.2 < mse_dr < 0.8  # about Var(k) E[a^2]: DR cannot know k
    assert mse_iida < 0.05 * mse_dr, (mse_iida, mse_dr)


def test_variable_n_training_serves_every_context_size(toy) -> None:
    cfg = TrainConfig(steps=500, eval_every=250, variable_n=True, n_context_range=(0, 8))
    model = make_model("iida-mean", 1, 1, seed=0, **SMALL)
    fit(model, toy["train"], toy["val"], cfg)
    mse = {n: evaluate(model, toy["test"], n) for n in (0, 1, 2, 8)}
    assert all(math.isfinite(v) for v in mse.values())
    assert mse[0] < 0.8  # the learned no-context vector is about as good as DR
    assert mse[8] < mse[2] < mse[0] and mse[1] < mse[0]
    assert mse[8] < 0.1 * mse[0], mse


# ---------------------------------------------------------------------- fit
def _tiny_cfg(**kw) -> TrainConfig:
    return TrainConfig(**{"steps": 40, "eval_every": 20, "batch_size": 32, **kw})


def test_fit_records_history_and_restores_the_best_weights(toy) -> None:
    model = make_model("iida-mean", 1, 1, seed=0, **SMALL)
    res = fit(model, toy["train"], toy["val"], _tiny_cfg(steps=50, eval_every=20))
    h = res.history
    assert h["step"] == [20, 40, 50] and res.steps_done == 50 and res.stop_reason == "steps"
    assert len(h["train_loss"]) == len(h["val_mse"]) == len(h["time_s"]) == 3
    assert res.best_val_mse == min(h["val_mse"]) and res.best_step in h["step"]
    assert res.wall_time_s >= h["time_s"][-1] > 0
    assert not model.training and res.model is model
    # the returned model holds the best-validation weights: re-evaluating gives the same number
    assert evaluate(model, toy["val"], 8, seed=res.config.eval_seed) == res.best_val_mse
    assert res.time_to(res.best_val_mse) is not None and res.time_to(-1.0) is None


def test_fit_is_deterministic_under_the_seed(toy) -> None:
    """Same seed -> identical histories and weights (dropout included); the global RNG of
    the caller is left untouched."""
    kw = {"hidden": (32, 32), "d_model": 20, "n_heads": 2, "dropout": 0.2}
    runs = []
    for _ in range(2):
        model = make_model("iida-transformer", 1, 1, seed=3, **kw)
        state = torch.get_rng_state()
        res = fit(model, toy["train"], toy["val"], _tiny_cfg(variable_n=True, seed=5))
        assert torch.equal(torch.get_rng_state(), state)
        runs.append(res)
    a, b = runs
    assert a.history["train_loss"] == b.history["train_loss"]
    assert a.history["val_mse"] == b.history["val_mse"]
    for (k, v1), v2 in zip(a.model.state_dict().items(), b.model.state_dict().values(),
                           strict=True):
        assert torch.equal(v1, v2), k
    other = fit(make_model("iida-transformer", 1, 1, seed=3, **kw), toy["train"], toy["val"],
                _tiny_cfg(variable_n=True, seed=6))
    assert other.history["train_loss"] != a.history["train_loss"]


def test_fit_checks_the_data_before_training(toy) -> None:
    model = make_model("dr", 2, 1, seed=0, hidden=(8,))
    with pytest.raises(ValueError, match="state_dim=1"):
        fit(model, toy["train"], toy["val"], _tiny_cfg())
    assert not model.normalizer.is_fitted  # no work was done
    few = toy_family(5, 4, seed=0)
    with pytest.raises(ValueError, match="smallest environment has 3"):
        fit(make_model("iida-mean", 1, 1, **SMALL), few, few, _tiny_cfg(n_context=8))
    with pytest.raises(TypeError, match="ContextDataset"):
        fit(make_model("dr", 1, 1), toy["train"].states, toy["val"], _tiny_cfg())


def test_time_budget_and_target_stop_training(toy) -> None:
    model = make_model("dr", 1, 1, seed=0, hidden=(16,))
    res = fit(model, toy["train"], toy["val"],
              TrainConfig(steps=10**7, eval_every=10**6, max_seconds=0.3))
    assert res.stop_reason == "max_seconds" and res.steps_done < 10**7
    assert res.history["step"] == [res.steps_done]
    res = fit(model, toy["train"], toy["val"],
              TrainConfig(steps=10**6, eval_every=10, target_val_mse=10.0))
    assert res.stop_reason == "target_val_mse" and res.steps_done == 10


def test_lr_decay_and_grad_clip(toy) -> None:
    model = make_model("dr", 1, 1, seed=0, hidden=(16,))
    res = fit(model, toy["train"], toy["val"],
              _tiny_cfg(steps=40, eval_every=10, lr_decay_gamma=0.5, lr_decay_step=20,
                        grad_clip=1.0))
    assert res.history["lr"] == pytest.approx([1e-3, 5e-4, 5e-4, 2.5e-4])


def test_train_config_validation() -> None:
    cfg = TrainConfig(variable_n=True, n_context=4)
    assert cfg.context_range == (0, 4) and cfg.train_n_context == (0, 4)
    assert TrainConfig().train_n_context == 8 and TrainConfig().val_n_context == 8
    assert TrainConfig(variable_n=True, n_context_range=[1, 6]).n_context_range == (1, 6)
    bad = [({"lr": 0}, "lr"), ({"steps": 0}, "steps"), ({"batch_size": 2.5}, "batch_size"),
           ({"n_context": -1}, "n_context"), ({"n_context_range": (0, 8)}, "variable_n"),
           ({"variable_n": True, "n_context_range": (5, 2)}, "n_context_range"),
           ({"lr_decay_gamma": 0.1}, "lr_decay_step"), ({"grad_clip": -1.0}, "grad_clip"),
           ({"max_seconds": 0}, "max_seconds"), ({"device": "tpu"}, "device"),
           ({"variable_n": 1}, "variable_n")]
    for kwargs, word in bad:
        with pytest.raises(ValueError, match=word):
            TrainConfig(**kwargs)
    with pytest.raises(ValueError, match="lr"):
        TrainConfig().replace(lr=-1.0)


# ---------------------------------------------------------------------- evaluate
def test_evaluate_is_reproducible_and_in_original_units(toy) -> None:
    model = make_model("iida-mean", 1, 1, seed=0, **SMALL)
    model.fit_normalizer(toy["train"])
    test = toy["test"]
    e1, e2 = evaluate(model, test, 4, seed=7), evaluate(model, test, 4, seed=7)
    assert e1 == e2 and evaluate(model, test, 4, seed=8) != e1
    # the same number by hand, from predictions in original units
    sq = []
    for batch in test.iter_batches(100, 4, seed=7):
        sq.append(((model.predict(batch) - batch.s_next) ** 2).double())
    assert e1 == pytest.approx(torch.cat(sq).mean().item(), rel=1e-6)
    per_t = per_transition_mse(model, test, 4, seed=7)
    assert per_t.shape == (test.n_transitions,)
    per_e = per_env_mse(model, test, 4, seed=7)
    assert per_e.shape == (test.n_envs,)
    assert np.average(per_e, weights=test.env_counts()) == pytest.approx(e1)


# ---------------------------------------------------------------------- checkpoints
@pytest.mark.parametrize("name,kw", [("iida-transformer", {"d_model": 20, "n_heads": 2,
                                                           "block": "faithful"}),
                                     ("iida-lstm", {"encoder_hidden": 16, "num_layers": 1}),
                                     ("dr", {"hidden": (16,)})])
def test_save_load_round_trip_is_exact(toy, tmp_path, name, kw) -> None:
    model = make_model(name, 1, 1, seed=0, **kw)
    fit(model, toy["train"], toy["val"], _tiny_cfg(steps=20))
    path = save_model(model, tmp_path / "sub" / "model.pt", extra={"note": "toy", "n": [1, 2]})
    assert sorted(p.name for p in path.parent.iterdir()) == ["model.pt"]  # no temp file left
    loaded = load_model(path)
    assert loaded.spec == model.spec and loaded.name == name and not loaded.training
    assert loaded.train_config == model.train_config
    assert loaded.checkpoint_extra == {"note": "toy", "n": [1, 2]}
    assert loaded.normalizer.is_fitted
    for batch in toy["test"].iter_batches(256, 8, seed=1):
        assert torch.equal(model.predict(batch), loaded.predict(batch))
    assert load_checkpoint(path)["config"]["steps"] == 20


def test_load_errors(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="no model checkpoint"):
        load_model(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not an iida-lite model checkpoint"):
        load_model(bad)
    model = make_model("dr", 1, 1, hidden=(4,))
    path = save_model(model, tmp_path / "ok.pt")
    path.write_bytes(path.read_bytes()[:100])  # truncated
    with pytest.raises(ValueError, match="does not match its digest"):
        load_model(path)
    torch.save({"something": 1}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not an iida-lite model checkpoint"):
        load_model(tmp_path / "foreign.pt")
    with pytest.raises(TypeError, match="extra"):
        save_model(model, tmp_path / "x.pt", extra={"arr": np.zeros(3)})
    model.spec = None
    with pytest.raises(ValueError, match="make_model"):
        save_model(model, tmp_path / "y.pt")
