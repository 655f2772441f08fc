"""The evidence studies of issue 28: the training-environment sweep's data, the many-seed
intervals, and the ceiling's text (their results files are checked on the results page)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from iida_lite.data.multi_step import MultiStepConfig, split_params
from iida_lite.experiments.ceiling_study import ceiling_lines
from iida_lite.experiments.k_sweep import k_lines
from iida_lite.experiments.results import bootstrap_mean, interval_sentence, paired_interval


def test_train_envs_changes_only_the_training_split():
    """K varies the training environments alone: validation and test recipes (and so their
    data) stay those of the Table I split, and a config without it keeps its old cache keys."""
    base = MultiStepConfig.smoke("swimmer", 0)
    same = dataclasses.replace(base, train_envs=None)
    assert same.key("test") == base.key("test") and "train_envs" not in base.identity()
    k = dataclasses.replace(base, train_envs=7)
    assert k.recipe("test") == base.recipe("test") and k.recipe("val") == base.recipe("val")
    assert k.recipe("train")["envs_per_split"] == 7 != base.recipe("train")["envs_per_split"]
    assert split_params(k, "train").shape[0] == 7
    np.testing.assert_array_equal(split_params(k, "test"), split_params(base, "test"))
    with pytest.raises(ValueError, match="train_envs"):
        dataclasses.replace(base, train_envs=0)


def _res(diffs: list[float]) -> dict:
    runs = []
    for s, d in enumerate(diffs):
        runs += [{"method": "dr", "seed": s, "test_mse": 1.0},
                 {"method": "iida-mean", "seed": s, "test_mse": 1.0 + d}]
    return {"runs": runs, "config": {"task": "hopper"}}


def test_an_interval_that_covers_zero_says_so():
    clear = paired_interval(_res([-0.2, -0.25, -0.15, -0.3, -0.2]), "iida-mean", "dr")
    assert clear["distinguishable"] and clear["high"] < 0
    assert "not distinguishable" not in interval_sentence("iida-mean", "dr", clear)
    noisy = paired_interval(_res([-0.3, 0.25, -0.1, 0.2, 0.05]), "iida-mean", "dr")
    assert not noisy["distinguishable"] and noisy["low"] < 0 < noisy["high"]
    assert "not distinguishable from zero" in interval_sentence("iida-mean", "dr", noisy)
    two = paired_interval(_res([-0.3, -0.2]), "iida-mean", "dr")
    assert not two["distinguishable"] and "too few seeds" in interval_sentence(
        "iida-mean", "dr", two)


def test_the_bootstrap_interval_covers_the_mean_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(0)
    small, large = rng.normal(0.1, 1.0, 5), rng.normal(0.1, 1.0, 200)
    lo, hi = bootstrap_mean(small)
    assert lo < small.mean() < hi
    lo2, hi2 = bootstrap_mean(large)
    assert hi2 - lo2 < hi - lo


def test_k_lines_count_the_seeds_where_iida_beats_explicit_id():
    runs = [{"body": "swimmer", "k": k, "seed": s, "method": m, "test_mse": v}
            for k, vals in ((10, {"explicit": 2.0, "iida-mean": 1.0, "dr": 3.0}),
                            (100, {"explicit": 1.0, "iida-mean": 1.5, "dr": 3.0}))
            for s in range(3) for m, v in vals.items()]
    lines = k_lines({"runs": runs})
    assert "K = 10" in lines[0] and "below explicit ID on 3 of 3 seeds" in lines[0]
    assert "K = 100" in lines[1] and "below explicit ID on 0 of 3 seeds" in lines[1]


def test_ceiling_lines_say_when_a_method_passes_the_oracle_and_hide_shares_of_nothing():
    def summary(ceiling):
        c = np.array(ceiling)
        return {"hopper/cpu": {"seeds": [0, 1], "ceiling": c, "oracle": c,
                               "dr": np.ones(2), "dr_mismatch": np.zeros(2),
                               "gain_share": {"iida-mean": np.array([2.0, -1.0])}}}

    (line,) = ceiling_lines(summary([0.6, 0.8]))
    assert "remove at most 30%" in line and "200%/-100%" in line and "above 100%" in line
    (small,) = ceiling_lines(summary([0.99, 0.98]))
    assert "remove at most 2%" in small and "not shown" in small and "200%" not in small


def test_data_of_another_behaviour_policy_gets_a_ceiling_entry_of_its_own(tmp_path,
                                                                             monkeypatch):
    """The SAC-policy Humanoid rows are their own ceiling entry (``humanoid/cpu/sac-policy``,
    named "SAC policy data" in the sentences and the figure), while a control variant (here
    ``seeds10``) is not a source: the ceiling is a property of the data, not of the seeds."""
    import json

    from iida_lite.experiments import ceiling_study as cs

    def write(name, policy=None, variant=""):
        cfg = {"task": "humanoid", "scale": "cpu", "seeds": [0], "methods": ["dr"],
               "edits": "mjspec", "select_on": None, "variant": variant,
               **({"policy": policy} if policy else {})}
        (tmp_path / name).write_text(json.dumps(
            {"format": "iida-lite-results", "version": 2, "config": cfg,
             "runs": [{"method": "dr", "seed": 0, "test_mse": 1.0}]}))

    write("table1-humanoid-cpu.json")
    write("table1-humanoid-cpu-sac-policy.json", policy="sac")
    write("table1-humanoid-cpu-seeds10.json", variant="seeds10")
    monkeypatch.setattr(cs, "shipped_files", lambda pattern: sorted(tmp_path.glob(pattern)))
    names = [p.name for p in cs.ceiling_sources()]
    assert names == ["table1-humanoid-cpu-sac-policy.json", "table1-humanoid-cpu.json"]
    key = cs.entry_key("humanoid", "cpu", "sac-policy")
    assert key == "humanoid/cpu/sac-policy" and cs.entry_key("humanoid", "cpu") == "humanoid/cpu"
    assert cs.entry_parts(key) == ("humanoid", "cpu", "sac-policy")
    assert cs.entry_parts("humanoid/cpu") == ("humanoid", "cpu", "")
    c = np.array([0.5])
    entry = {"seeds": [0], "ceiling": c, "oracle": c, "dr": np.ones(1),
             "dr_mismatch": np.zeros(1), "gain_share": {"iida-mean": np.array([0.4])}}
    (line,) = cs.ceiling_lines({key: entry})
    assert line.startswith("Humanoid, cpu scale, SAC-policy data (1 seed)")
    assert cs.entry_label("humanoid/cpu") == "Humanoid, cpu scale, standing-policy data"
    assert cs.entry_label("hopper/paper") == "Hopper, paper scale"


def test_an_outlier_seed_is_named_with_its_cause_and_the_interval_without_it():
    """A seed ten times above the others' median is named, with how far its test states reach
    (``extrapolation``'s keys), and the interval is given once more without it; a block
    without such a seed gets no line."""
    from iida_lite.experiments.results import outlier_lines, outlier_seeds

    res = _res([-0.2, -0.25, -0.15, -0.3, -0.2])
    assert outlier_seeds(res, ("dr", "iida-mean")) == {} and outlier_lines(
        res, "iida-mean", "dr") == []
    for r in res["runs"]:
        if r["seed"] == 2:
            r["test_mse"] *= 40.0  # both methods fail on seed 2's test split
    assert list(outlier_seeds(res, ("dr", "iida-mean"))) == [2]
    facts = {s: {"max_z": 90.0 if s == 2 else 5.0 + s, "shortest_path": 50 if s == 2 else 200}
             for s in range(5)}
    first, rest = outlier_lines(res, "iida-mean", "dr", facts)
    assert first.startswith("seed 2 is an outlier: its test MSE is 40 times the median")
    assert "reach 90 training standard deviations" in first and "at most 9)" in first
    assert "ends after 50 steps (the other seeds' after at least 200)" in first
    facts[2]["shortest_path"] = 300  # not shorter than the others': no path clause
    assert "ends after" not in outlier_lines(res, "iida-mean", "dr", facts)[0]
    assert rest.startswith("without it: ") and "over 4 seeds" in rest


def test_extrapolation_measures_how_far_test_states_leave_the_training_ones():
    from types import SimpleNamespace

    from iida_lite.analysis.floors import extrapolation

    rng = np.random.default_rng(0)
    train = SimpleNamespace(states=rng.normal(size=(500, 3)), meta={})
    inside = SimpleNamespace(states=rng.normal(size=(100, 3)) * 0.5,
                             meta={"path_lengths": [60, 40]})
    far = SimpleNamespace(states=np.vstack([inside.states, [[0.0, 30.0, 0.0]]]), meta={})
    a, b = extrapolation(train, inside), extrapolation(train, far)
    assert a["max_z"] < 3 and a["outside_share"] == 0.0 and a["shortest_path"] == 40
    assert b["max_z"] > 25 and b["outside_share"] == pytest.approx(1 / 101)
    assert b["shortest_path"] == -1
    with pytest.raises(ValueError, match="same ds"):
        extrapolation(train, SimpleNamespace(states=np.zeros((3, 2)), meta={}))


def test_the_ceiling_study_measures_a_results_file_end_to_end(tmp_path, monkeypatch):
    """``run_ceiling_study`` on a smoke Table I file of each behaviour policy: one entry per
    (task, scale label, policy variant), keyed as the tables name them, with the table's DR
    re-measured on the same model and an oracle below it; a rerun resumes without work."""
    from iida_lite.experiments import ceiling_study as cs
    from iida_lite.experiments.results import load_results, merge_results
    from iida_lite.experiments.scales import ExperimentConfig
    from iida_lite.experiments.table1 import run_experiment

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    files = []
    for policy in ("linear", "sac"):
        cfg = ExperimentConfig(task="humanoid", scale="smoke", methods=("dr",), seeds=(0,),
                               steps=50, policy=policy)
        path = tmp_path / f"table1-humanoid-smoke-{policy}.json"
        run_experiment(cfg, path, progress=False)
        files.append(path)
    monkeypatch.setattr(cs, "shipped_results",
                        lambda pattern: merge_results([load_results(p) for p in files]))
    out = tmp_path / "ceiling.json"
    res = cs.run_ceiling_study(files, path=out, max_train_envs=4, progress=False)
    assert sorted(res["entries"]) == ["humanoid/smoke", "humanoid/smoke/sac-policy"]
    for entry in res["entries"].values():
        seed = entry["seeds"]["0"]
        assert seed["dr_mse"] == pytest.approx(seed["dr_mse_table"], rel=1e-6)
        assert 0.0 < seed["oracle_mse"] < seed["dr_mse"] and seed["n_train_envs"] == 4
    again = cs.run_ceiling_study(files, path=out, max_train_envs=4, progress=False)
    assert again["entries"] == res["entries"]
