"""End statuses: datasets keep them, evaluation and model selection can leave out the slides that
did not come to rest, results tables pair seeds, and the shipped stop causes re-simulate."""

import json

import numpy as np
import pytest

from iida_lite.data.context import ContextDataset
from iida_lite.envs.task import STATUS_NOT_STOPPED, STATUS_OFF_TABLE, STATUS_OK
from iida_lite.experiments.results import paired, render_table
from iida_lite.paths import DATA_DIR
from iida_lite.train.loop import TrainConfig, evaluate, evaluate_subsets, fit
from tests.test_experiment import toy_split


def with_status(ds, status, **meta):
    return ContextDataset(ds.states, ds.actions, ds.next_states, ds.env_ids, ds.params,
                          ds.param_names, {**ds.meta, "status": list(status), **meta})


def test_status_counts_at_rest_and_subsets_keep_each_transition_its_status():
    ds = toy_split(4, 5, 0, "val")
    status = np.full(20, STATUS_OK)
    status[[3, 12]] = STATUS_NOT_STOPPED
    status[17] = STATUS_OFF_TABLE
    ds = with_status(ds, status, duration_s=list(range(20)))
    assert ds.status_counts() == {"ok": 17, "not_stopped": 2, "off_table": 1,
                                  "start_overlap": 0}
    assert ds.at_rest().sum() == 17 and not ds.at_rest()[3]
    sub = ds.subset_envs([3, 0])  # env 3 holds rows 15..19, env 0 rows 0..4
    kept = np.flatnonzero(np.isin(ds.env_ids, [0, 3]))
    np.testing.assert_array_equal(sub.status, ds.status[kept])
    assert sub.meta["duration_s"] == kept.tolist()
    plain = toy_split(2, 3, 0, "x")
    assert plain.status is None and plain.status_counts() is None
    with pytest.raises(ValueError, match="no end statuses"):
        plain.at_rest()
    bad = with_status(toy_split(2, 3, 0, "x"), [0, 0])
    with pytest.raises(ValueError, match="one per"):
        _ = bad.status


def test_at_rest_mse_is_the_mean_over_the_resting_slides_with_the_same_contexts():
    from iida_lite import make_model

    train = toy_split(20, 10, 0, "train")
    test = toy_split(6, 10, 2, "test")
    status = np.zeros(60, dtype=int)
    status[::7] = STATUS_NOT_STOPPED
    test = with_status(test, status)
    model = make_model("iida-mean", 1, 1, seed=0)
    model.fit_normalizer(train)
    from iida_lite.train.loop import per_transition_mse

    err = per_transition_mse(model, test, 4, seed=3)
    both = evaluate_subsets(model, test, 4, seed=3)
    assert both["mse"] == pytest.approx(err.mean())
    assert both["mse_at_rest"] == pytest.approx(err[status == 0].mean())
    assert both["n_at_rest"] == int((status == 0).sum()) and both["n"] == 60
    assert evaluate(model, test, 4, seed=3, subset="at_rest") == pytest.approx(
        both["mse_at_rest"])
    with pytest.raises(ValueError, match="subset"):
        evaluate(model, test, 4, subset="resting")
    with pytest.raises(ValueError, match="no end statuses"):
        evaluate(model, toy_split(6, 10, 2, "test"), 4, subset="at_rest")


def test_at_rest_selection_ignores_a_slide_that_never_stopped():
    """A validation target far off (a slide that never stopped) makes the all-slides validation
    MSE pick another step than the at-rest one; each rule keeps its own argmin."""
    from iida_lite import make_model

    train = toy_split(20, 10, 0, "train")
    val = toy_split(6, 10, 1, "val")
    nxt = val.next_states.copy()
    nxt[5] += 50.0  # one slide that drifted away
    status = np.zeros(60, dtype=int)
    status[5] = STATUS_NOT_STOPPED
    val = ContextDataset(val.states, val.actions, nxt, val.env_ids, val.params,
                         val.param_names, {**val.meta, "status": status.tolist()})
    runs = {}
    for rule in ("all", "at_rest"):
        cfg = TrainConfig(steps=200, eval_every=20, n_context=4, device="cpu", select_on=rule)
        runs[rule] = fit(make_model("iida-mean", 1, 1, seed=0), train, val, cfg)
    h = runs["all"].history
    assert h["val_mse"] == runs["at_rest"].history["val_mse"]  # the same training
    assert runs["all"].best_step == h["step"][int(np.argmin(h["val_mse"]))]
    assert runs["at_rest"].best_step == h["step"][int(np.argmin(h["val_mse_at_rest"]))]
    assert runs["at_rest"].best_val_mse == pytest.approx(min(h["val_mse_at_rest"]))
    assert min(h["val_mse_at_rest"]) < 0.01 * min(h["val_mse"])  # the drifted slide dominates
    with pytest.raises(ValueError, match="no end statuses"):
        fit(make_model("dr", 1, 1), train, toy_split(6, 10, 1, "val"),
            TrainConfig(steps=5, n_context=4, device="cpu", select_on="at_rest"))
    with pytest.raises(ValueError, match="select_on"):
        TrainConfig(select_on="best")


def test_paired_counts_seeds_that_agree_and_the_table_prints_them():
    res = {"config": {"task": "slide_puck", "scale": "cpu", "methods": ["dr", "iida-mean"],
                      "seeds": [0, 1, 2], "select_on": None},
           "runs": [{"method": "dr", "seed": k, "test_mse": v, "metrics": {}}
                    for k, v in enumerate((4e-4, 5e-4, 3e-3))]
           + [{"method": "iida-mean", "seed": k, "test_mse": v, "metrics": {}}
              for k, v in enumerate((1e-4, 6e-4, 1e-3))],
           "data": {"1": {"status": {"val": {"ok": 990, "not_stopped": 10, "off_table": 0,
                                             "start_overlap": 0}}}}}
    p = paired(res, "iida-mean", "dr")
    assert p["n_lower"] == 2 and p["n"] == 3 and p["sign"] == "mixed" and not p["all_agree"]
    np.testing.assert_allclose(p["diff"], [-3e-4, 1e-4, -2e-3])
    text = render_table(res)
    assert "(2/3 lower)" in text and "-3.00 +1.00 -20.00" in text
    assert "val 10/1000 not at rest (10 never stopped" in text
    assert paired(res, "iida-mean", "imaml") is None


STOPS = DATA_DIR / "results" / "stops-slide_puck.json"


@pytest.mark.skipif(not STOPS.exists(), reason="no shipped stops study")
def test_shipped_never_stopping_slides_stop_with_the_tilt_off_and_nearly_all_with_wind_off():
    """Re-simulate shipped slides that did not end at rest: unchanged they do it again; with the
    tilt off they stop; with the wind off they stop too, for the seed-1 validation slides that
    decided Table I's model selection -- drag plus tilt, not tilt beyond the friction angle
    (tan(tilt)/mu < 1 in every one of their environments)."""
    from iida_lite.analysis.stops import VARIANTS, resimulate

    res = json.loads(STOPS.read_text())
    rows = []
    for seed, per in res["seeds"].items():
        for split, facts in per.items():
            assert sum(facts["status"].values()) == facts["n_transitions"]
            assert facts["n_suspect"] == facts["n_transitions"] - facts["status"]["ok"]
            assert all(v < 1 for v in facts["tan_tilt_over_mu"].values())
            if facts["rows"]:
                rows += [(seed, split, r) for r in facts["rows"][:2]]
    val1 = [r for s, sp, r in rows if (s, sp) == ("1", "val")]
    assert val1, "seed 1's validation slides that never stop are the point of this test"
    assert all(r["status"]["wind off"] == STATUS_OK for r in val1)
    pick = rows[:6]
    params = np.array([r["params"] for _, _, r in pick])
    states = np.array([r["state"] for _, _, r in pick])
    actions = np.array([r["action"] for _, _, r in pick])
    for variant in ("as drawn", "tilt off", "wind off"):
        got = resimulate(params, states, actions, VARIANTS[variant], nthread=1)
        want = [r["status"][variant] for _, _, r in pick]
        np.testing.assert_array_equal(got, want, err_msg=variant)
    assert all(r["status"]["as drawn"] != STATUS_OK for _, _, r in pick)
    assert all(r["status"]["tilt off"] == STATUS_OK for _, _, r in pick)


def test_the_default_rule_is_at_rest_only_where_simulation_records_statuses():
    from iida_lite.experiments.scales import ExperimentConfig

    assert ExperimentConfig(task="slide_puck", scale="smoke").selection == "at_rest"
    assert ExperimentConfig(task="hopper", scale="smoke").selection == "all"
    toy = toy_split(4, 5, 0, "val")  # no statuses: the runner's rule falls back to "all"
    cfg = ExperimentConfig(task="slide_puck", scale="smoke")
    assert cfg.train_config("dr", 0, toy).select_on == "all"
    assert cfg.train_config("dr", 0).select_on == "at_rest"
    assert ExperimentConfig(task="slide_puck", scale="smoke", select_on="all").train_config(
        "dr", 0).select_on == "all"
    with pytest.raises(ValueError, match="end statuses"):
        ExperimentConfig(task="hopper", select_on="at_rest")
    with pytest.raises(ValueError, match="select_on"):
        ExperimentConfig(task="slide_puck", select_on="rest")
