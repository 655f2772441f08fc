"""Building single-step datasets from simulation, and their cache."""

import numpy as np
import pytest

from iida_lite.data.ribbons import SPLITS, make_ribbon_split
from iida_lite.data.single_step import DatasetConfig, build_datasets
from iida_lite.envs import get_task

TINY = (("train", 4, 3), ("val", 2, 3), ("test", 2, 3))


def test_splits_are_built_from_their_ribbons_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    cfg = DatasetConfig("slide_puck", TINY, seed=3)
    data = build_datasets(cfg, progress=False)
    task = get_task("slide_puck")
    ribbons = make_ribbon_split(task.space, seed=3)
    for split, n_envs, n_actions in TINY:
        d = data[split]
        assert d.n_envs == n_envs and d.n_transitions == n_envs * n_actions
        assert np.all(ribbons.split_of(d.params) == SPLITS.index(split))
        assert d.meta["family"] == "slide_puck" and d.meta["seed"] == 3
    files = sorted((tmp_path / "datasets").glob("*.npz"))
    assert len(files) == 3
    # the second build loads: identical arrays, no new files
    again = build_datasets(cfg, progress=False)
    assert np.array_equal(again["train"].next_states, data["train"].next_states)
    assert sorted((tmp_path / "datasets").glob("*.npz")) == files


def test_different_seeds_give_different_environments():
    a = DatasetConfig("push_box", TINY, seed=0)
    b = a.with_seed(1)
    assert a.key("train") != b.key("train") and a.key("train") != a.key("val")


def test_bad_configurations_fail_before_simulating():
    with pytest.raises(KeyError, match="allowed"):
        DatasetConfig("cartpole", TINY)
    with pytest.raises(ValueError, match="allowed"):
        DatasetConfig("slide_puck", (("holdout", 2, 2),))
    with pytest.raises(ValueError, match="at least|>= 1"):
        DatasetConfig("slide_puck", (("train", 0, 2),))


def test_paper_sizes():
    cfg = DatasetConfig.paper("slide_puck")
    assert cfg.sizes == (("train", 1000, 10), ("val", 100, 10), ("test", 100, 10))
    assert DatasetConfig.paper("push_box").sizes[0] == ("train", 100, 2000)
