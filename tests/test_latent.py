"""Latent analyses: self-consistency, chance level, probe, latent collection, sweeps, embeddings."""

import numpy as np
import pytest
import torch

from iida_lite.analysis.latent import (
    chance_level,
    collect_latents,
    context_size_sweep,
    embed,
    linear_probe,
    neighbour_success,
    self_consistency,
)
from iida_lite.course.exercise_kit import load_solutions
from iida_lite.data.context import ContextDataset
from iida_lite.models.registry import make_model


def small_dataset(n_envs=6, per_env=5, seed=0):
    rng = np.random.default_rng(seed)
    m = n_envs * per_env
    s = rng.normal(size=(m, 2))
    a = rng.normal(size=(m, 2))
    params = rng.uniform(size=(n_envs, 3))
    ids = np.repeat(np.arange(n_envs), per_env)
    s2 = s + 0.1 * a + params[ids, :2]
    return ContextDataset.from_arrays(s, a, s2, ids, params, ("p0", "p1", "p2"))


def small_model(name="iida-mean", seed=0):
    fields = {"hidden": (16,), "latent_dim": 4}
    fields.update({"encoder_hidden": 16} if name != "iida-transformer" else
                  {"d_model": 10, "n_heads": 2, "dim_feedforward": 16})
    model = make_model(name, 2, 2, seed=seed, **fields)
    model.fit_normalizer(small_dataset())
    return model


# ---------------------------------------------------------------------- self-consistency
def test_self_consistency_is_one_on_perfect_clusters():
    rng = np.random.default_rng(0)
    labels = np.repeat(np.arange(10), 20)
    z = 100.0 * rng.normal(size=(10, 8))[labels] + 0.01 * rng.normal(size=(200, 8))
    assert self_consistency(z, labels) == 1.0
    assert load_solutions().self_consistency(z, labels) == 1.0
    assert set(self_consistency(z, labels, per_group=True).values()) == {1.0}


def test_chance_level_and_random_latents():
    assert chance_level(np.repeat(np.arange(10), 20)) == pytest.approx(19 / 199)
    rng = np.random.default_rng(1)
    labels = np.repeat(np.arange(30), 20)
    p = chance_level(labels)
    rates = [self_consistency(rng.normal(size=(600, 8)), labels) for _ in range(5)]
    se = np.sqrt(p * (1 - p) / (600 * 5))
    assert abs(np.mean(rates) - p) < 4 * se, (np.mean(rates), p, se)


def test_ties_count_in_expectation_and_self_is_excluded():
    labels = np.array([0, 0, 1, 1, 1])
    z = np.zeros((5, 3))  # N = 0: every latent is the no-context vector
    assert self_consistency(z, labels) == pytest.approx(chance_level(labels))
    z = np.array([[0.0], [0.1], [5.0], [5.1], [9.0]])
    labels = np.array([0, 0, 1, 1, 0])  # the last latent's nearest (5.1) is of env 1
    np.testing.assert_allclose(neighbour_success(z, labels), [1, 1, 1, 1, 0])
    assert self_consistency(z, labels, per_group=True) == {0: pytest.approx(2 / 3), 1: 1.0}


@pytest.mark.parametrize("bad, match", [
    ((np.zeros((4, 2)), np.zeros(3)), "mismatched lengths"),
    ((np.zeros((1, 2)), np.zeros(1)), "at least 2 latents"),
    ((np.zeros(4), np.zeros(4)), "shape \\(n, latent_dim\\)"),
])
def test_self_consistency_rejects_bad_inputs(bad, match):
    with pytest.raises(ValueError, match=match):
        self_consistency(*bad)


# ---------------------------------------------------------------------- probe
def test_probe_recovers_a_planted_linear_relation_and_not_noise():
    rng = np.random.default_rng(2)
    w = rng.normal(size=(6, 2))
    z_tr, z_te = rng.normal(size=(300, 6)), rng.normal(size=(200, 6))
    e_tr = z_tr @ w + 0.05 * rng.normal(size=(300, 2))
    e_te = z_te @ w + 0.05 * rng.normal(size=(200, 2))
    r2 = linear_probe(z_tr, e_tr, z_te, e_te, names=["mass", "friction"])
    assert set(r2) == {"mass", "friction"} and min(r2.values()) > 0.95
    noise = linear_probe(z_tr, rng.normal(size=(300, 2)), z_te, rng.normal(size=(200, 2)))
    assert max(noise.values()) < 0.05
    with pytest.raises(ValueError, match="mismatched lengths"):
        linear_probe(z_tr, e_tr[:10], z_te, e_te)


def test_probe_is_not_ruined_by_a_few_far_outlying_latents():
    """Latents of a few extreme environments lie far out (never-stopping slides); clipped
    standardised latents keep the planted relation visible, an unclipped fit loses it."""
    rng = np.random.default_rng(4)
    w = rng.normal(size=(4, 1))
    z_tr, z_te = rng.normal(size=(400, 4)), rng.normal(size=(200, 4))
    e_tr, e_te = z_tr @ w, z_te @ w
    z_tr[:8] = rng.normal(size=(8, 4)) * 200.0  # 2% outliers whose e follows nothing
    clipped = linear_probe(z_tr, e_tr, z_te, e_te)[0]
    raw = linear_probe(z_tr, e_tr, z_te, e_te, clip=None)[0]
    assert clipped > 0.6 and clipped > raw + 0.3
    with pytest.raises(ValueError, match="clip"):
        linear_probe(z_tr, e_tr, z_te, e_te, clip=0.0)


# ---------------------------------------------------------------------- latents of models
def test_collect_latents_shapes_and_determinism():
    data, model = small_dataset(), small_model()
    z, labels = collect_latents(model, data, n_context=3, n_sets=4, seed=5)
    assert z.shape == (6 * 4, 4) and labels.tolist() == np.repeat(np.arange(6), 4).tolist()
    z2, _ = collect_latents(model, data, n_context=3, n_sets=4, seed=5)
    z3, _ = collect_latents(model, data, n_context=3, n_sets=4, seed=6)
    np.testing.assert_array_equal(z, z2)
    assert not np.allclose(z, z3)
    model.train()
    z, labels = collect_latents(model, data, 2, n_sets=3, envs=[4, 1])
    assert z.shape == (6, 4) and labels.tolist() == [4, 4, 4, 1, 1, 1]
    assert model.training  # encoded in eval mode, the caller's mode restored
    with pytest.raises(ValueError, match="n_context=6"):
        collect_latents(model, data, n_context=6)
    with pytest.raises(TypeError, match="no context encoder"):
        collect_latents(make_model("dr", 2, 2, hidden=(8,)), data, 2)


def test_mean_latents_ignore_order_lstm_does_not():
    # each env has exactly 5 transitions and N = 5: every set is a permutation of the same points
    data = small_dataset()
    z, _ = collect_latents(small_model("iida-mean"), data, n_context=5, n_sets=6)
    spread = z.reshape(6, 6, -1).std(axis=1).max()
    assert spread < 1e-6
    z, _ = collect_latents(small_model("iida-lstm"), data, n_context=5, n_sets=6)
    assert z.reshape(6, 6, -1).std(axis=1).max() > 1e-4
    model = small_model("iida-mean")
    ctx = torch.as_tensor(data.env_context(0, 5, 1, np.random.default_rng(0)))
    with torch.no_grad():
        torch.testing.assert_close(model.encode(ctx), model.encode(ctx[:, [4, 2, 0, 3, 1]]))


# ---------------------------------------------------------------------- sweeps and embeddings
def test_sweep_one_finite_value_per_size_and_records_skips():
    data = small_dataset()  # 5 transitions per env: at most 4 context points besides the query
    models = {"iida-mean": small_model("iida-mean"), "dr": make_model("dr", 2, 2, hidden=(8,))}
    models["dr"].fit_normalizer(data)
    with pytest.warns(UserWarning, match="skipped \\[8, 16\\]"):
        sweep = context_size_sweep(models, data, sizes=(0, 1, 2, 4, 8, 16))
    assert sweep.sizes == (0, 1, 2, 4)
    assert sorted(sweep.skipped) == [8, 16] and "4 others" in sweep.skipped[8]
    for curve in sweep.values():
        assert curve.shape == (4,) and np.all(np.isfinite(curve))
    assert np.ptp(sweep["dr"]) == 0  # DR ignores the context
    with pytest.raises(ValueError, match="no requested context size"):
        context_size_sweep(models, data, sizes=(9,))


def test_embed_shapes_and_bad_method():
    z = np.random.default_rng(3).normal(size=(30, 4))
    assert embed(z, "pca").shape == (30, 2)
    xy = embed(z, "tsne", seed=0)
    assert xy.shape == (30, 2)
    np.testing.assert_allclose(xy, embed(z, "tsne", seed=0))
    with pytest.raises(ValueError, match="unknown embedding"):
        embed(z, "umap")


def test_train_test_grid_probe_encoder_and_explorer(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from iida_lite.analysis.latent import probe_encoder
    from iida_lite.analysis.latent_plots import latent_explorer
    from iida_lite.experiments.latent_study import train_test_grid
    from iida_lite.train.loop import TrainConfig

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    data = {"train": small_dataset(8, 5, seed=0), "val": small_dataset(4, 5, seed=1),
            "test": small_dataset(4, 5, seed=2)}
    config = TrainConfig(steps=2, eval_every=2, batch_size=8, n_context=2, device="cpu")
    with pytest.warns(UserWarning, match="skipped \\[8\\]"):
        grid = train_test_grid("iida-mean", data, config, train_sizes=(1, (0, 2)),
                               test_sizes=(0, 2, 8))
    assert grid.shape == (2, 3) and np.all(np.isfinite(grid[:, :2]))
    assert np.all(np.isnan(grid[:, 2]))  # N = 8 is impossible with 5 transitions per env
    model = small_model()
    r2 = probe_encoder(model, data["train"], n_context=3, n_sets=3,
                       extra={"mean01": lambda p: p[:, :2].mean(1)})
    assert list(r2) == ["p0", "p1", "p2", "mean01"]
    assert set(probe_encoder(model, data["train"], data["test"], 3, 3)) == {"p0", "p1", "p2"}
    fig = latent_explorer({"toy": {"iida-mean": model}}, {"toy": data["test"]}, n_context=3,
                          interactive=False)
    assert len(fig.axes) >= 2
    box = latent_explorer({"toy": {"iida-mean": model}}, {"toy": data["test"]}, n_context=3)
    assert box is not None


def test_exercise_check_accepts_the_reference_and_rejects_self_matches():
    from iida_lite.course.exercises import _CHECKS, ExerciseError, check

    assert _CHECKS["self-consistency"](load_solutions().self_consistency)  # the check is sound

    def including_itself(z, labels):
        d = np.linalg.norm(z[:, None] - z[None], axis=-1)
        return float(np.mean(labels[d.argmin(1)] == labels))

    with pytest.raises(ExerciseError, match="itself"):
        check("self-consistency", including_itself)

    def nearest_by(distance):
        def rate(z, labels):
            d = distance(np.asarray(z, float))
            np.fill_diagonal(d, np.inf)
            return float(np.mean(labels[d.argmin(1)] == labels))
        return rate

    def cosine(z):
        u = z / np.linalg.norm(z, axis=1, keepdims=True)
        return 1.0 - u @ u.T

    def l1(z):
        return np.abs(z[:, None] - z[None]).sum(-1)

    def squared(z):  # the same neighbours as Euclidean: must pass
        return ((z[:, None] - z[None]) ** 2).sum(-1)

    for other in (cosine, l1):  # issue #32: both used to pass a Euclidean check
        with pytest.raises(ExerciseError, match="Euclidean distance"):
            check("self-consistency", nearest_by(other))
    assert check("self-consistency", nearest_by(squared))


def test_latent_verdicts_follow_the_numbers():
    from iida_lite.analysis.latent import probe_verdicts, sc_verdicts, sweep_verdicts

    sizes = (0, 2, 8, 32)
    falls, rises = sweep_verdicts({"a": [9.0, 4.0, 2.0, 1.0], "b": [1.0, 1.0, 1.0, 3.0]},
                                  sizes, 8)
    assert "falls by 50%" in falls and "at N = 0 it is 4.5x" in falls
    assert "rises 3.0x" in rises
    (flat,) = sweep_verdicts({"c": [2.0, 2.0, 2.56, 2.55]}, sizes, 8)
    assert "stays within 1%" in flat and "0%" not in flat  # never "falls by 0%"
    with pytest.raises(ValueError, match="training size"):
        sweep_verdicts({"a": [1, 2, 3, 4]}, sizes, 4)
    (line,) = sc_verdicts({"a": [0.5, 0.2, 0.6]}, [0.48, 0.1, 0.2], (1, 2, 8), chance=0.095)
    assert "at N = 2, 8" in line and "+0.40 at N = 8" in line  # N = 1: within the margin
    (none,) = sc_verdicts({"a": [0.1, 0.1]}, [0.1, 0.1], (1, 2), chance=0.095)
    assert "at no N" in none
    (probe,) = probe_verdicts({"a": {"mass": 0.05, "mu": 0.8}}, {"a": {"mass": 0.0, "mu": 0.1}})
    assert "above the floor (R² margin > 0.2): mu; not: mass" in probe


def test_an_embedding_of_forty_environments_draws_each_one_apart():
    """Issue #32: 40 environments on a 20-colour palette used to share colours; now every group
    has its own (colour, marker) pair, and the colour bar says how to read the markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    from iida_lite.analysis.latent_plots import plot_embedding

    labels = np.repeat(np.arange(40) * 3 + 1, 5)
    xy = np.random.default_rng(0).normal(size=(labels.size, 2))
    fig, ax = plt.subplots()
    plot_embedding(ax, xy, labels, "environment")
    seen = set()
    for coll in ax.collections:
        marker = coll.get_paths()[0].vertices.round(3).tobytes()
        for face in coll.to_rgba(coll.get_array()):  # the colours the colour map gives
            seen.add((to_hex(face, keep_alpha=False), marker))
    assert len(seen) == 40
    assert "marker" in fig.axes[-1].get_ylabel()
    assert len(fig.axes[-1].get_ylabel()) <= 30  # a longer label runs into the next panel
    ticks = [t.get_text() for t in fig.axes[-1].get_yticklabels()]
    assert ticks[0] == "1·61" and ticks[1] == "7·67"  # colour 0: labels 1 (o) and 61 (^)
    plt.close(fig)
