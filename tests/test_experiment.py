"""Training a method through the cached experiment helper."""

import numpy as np
import pytest

from iida_lite.data.context import ContextDataset
from iida_lite.train.cached import compare, format_table, train_method
from iida_lite.train.loop import TrainConfig


def toy_split(n_envs, per_env, seed, split):
    """s' = s + k_e * a with a hidden gain k_e per environment."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(-2.0, 2.0, n_envs)
    ids = np.repeat(np.arange(n_envs), per_env)
    s = rng.normal(size=(ids.size, 1))
    a = rng.uniform(-1, 1, size=(ids.size, 1))
    return ContextDataset.from_arrays(s, a, s + k[ids, None] * a, ids, params=k[:, None],
                                      param_names=["k"], family="toy", split=split, seed=seed)


@pytest.fixture
def toy():
    return {"train": toy_split(40, 20, 0, "train"), "val": toy_split(8, 20, 1, "val"),
            "test": toy_split(8, 20, 2, "test")}


def test_compare_trains_once_then_loads_from_the_cache(toy, tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    cfg = TrainConfig(steps=300, eval_every=100, n_context=4, device="cpu")
    mse, runs = compare(["dr", "iida-mean"], toy, cfg, seeds=[0])
    assert mse["iida-mean"][0] < 0.3 * mse["dr"][0]
    files = sorted((tmp_path / "models").glob("*.pt"))
    assert len(files) == 2
    again = train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    assert again.best_val_mse == runs["iida-mean"][0].best_val_mse
    assert again.history == runs["iida-mean"][0].history
    assert "*" in format_table(mse)


def test_compare_needs_all_splits(toy):
    with pytest.raises(KeyError, match="test"):
        compare(["dr"], {"train": toy["train"], "val": toy["val"]}, TrainConfig(steps=1))


def test_format_table_prints_no_spread_for_one_seed_and_rmse_in_cm_for_m2():
    one = format_table({"dr": np.array([4e-4]), "iida-mean": np.array([1e-4])}, scale=1e-4,
                       unit="m^2")
    assert "±" not in one
    dr_row = next(r for r in one.splitlines() if r.startswith("dr "))
    assert dr_row.split()[1:3] == ["4.000", "2.00"]  # x1e-4 m^2, and 100 * sqrt(4e-4) cm
    assert "RMSE (cm)" in one.splitlines()[0]
    three = format_table({"dr": np.array([1e-4, 4e-4, 9e-4])}, scale=1e-4, unit="m^2")
    assert three.count("±") == 2  # MSE and RMSE each carry a spread over seeds
    assert "2.00 ± 0.82" in three  # RMSE per seed 1, 2, 3 cm
    assert "RMSE" not in format_table({"dr": np.array([1e-3])}, scale=1e-3)
    with pytest.raises(ValueError, match="m\\^2"):
        format_table({"dr": np.array([1e-3])}, unit="rad^2", rmse_cm=True)


def test_a_control_block_names_its_variant_in_the_figure_title():
    """Issue #32: chapter 06's two control panels had the same title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iida_lite.experiments.results import load_results, plot_table, shipped_files

    (path,) = shipped_files("table1-slide_puck-cpu-dr-imaml-budget.json")
    res = load_results(path)
    fig, ax = plt.subplots()
    plot_table(ax, res)
    assert ax.get_title().endswith(", dr-imaml-budget)"), ax.get_title()
    plt.close(fig)
