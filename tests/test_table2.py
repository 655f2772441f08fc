"""Table II on the simulated arm: the protocol's structure, resume, paired summaries."""

from __future__ import annotations

import json

import numpy as np
import pytest

import iida_lite.experiments.table2 as t2
from iida_lite.experiments.table2 import TableIIConfig, load_table2, run_table2
from iida_lite.experiments.table2_render import render_table2
from iida_lite.experiments.table2_stats import context_sweep, per_object_table, summarize_table2
from tests.golden import check_golden


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    root = tmp_path_factory.mktemp("t2")
    mp = pytest.MonkeyPatch()
    mp.setenv("IIDA_CACHE", str(root / "cache"))
    cfg = TableIIConfig(methods=("dr", "iida-mean"), seeds=(0, 1), scale="smoke", steps=150,
                        sweep_methods=("iida-mean",), sweep_sizes=(0,), goals_per_object=2,
                        objects=("sponge", "green_cup"), use_camera=False, device="cpu")
    path = root / "table2.json"
    res = run_table2(cfg, path, progress=False)
    yield cfg, path, res, mp
    mp.undo()


def test_the_trials_are_the_golden_ones(table):
    check_golden("table2-smoke", table[2])
    check_golden("table2-smoke", load_table2(table[1]))  # as written, as read back


def test_every_block_has_one_trial_per_goal_with_the_same_goals_for_every_row(table):
    cfg, path, res, _ = table
    assert set(res["blocks"]) == {f"{r}/{s}/4" for r in ("dr", "iida-mean", "oracle", "random")
                                  for s in (0, 1)} | {"iida-mean/0/0"}
    goals = None
    for block in res["blocks"].values():
        trials = block["trials"]
        assert len(trials) == 4 and {t["object"] for t in trials} == {"sponge", "green_cup"}
        g = [(t["object"], t["goal_index"], tuple(t["goal"])) for t in trials]
        goals = goals or g
        assert g == goals  # fixed goals for every row and seed
        for t in trials:  # judged on the detected end, as a real camera would; true kept
            assert cfg.judge == "detected"
            assert t["success"] == (t["status"] == "ok" and t["miss_m"] <= 0.05)
            assert t["success_true"] == (t["status"] == "ok" and t["miss_true_m"] <= 0.05)
            assert np.isclose(t["miss_m"], np.linalg.norm(np.subtract(t["end_observed"],
                                                                      t["goal"])))
            assert np.isclose(t["miss_true_m"], np.linalg.norm(np.subtract(t["end_true"],
                                                                           t["goal"])))
    starts = {}  # fresh starts: one per goal, the same for every row and seed
    for block in res["blocks"].values():
        for t in block["trials"]:
            key = (t["object"], t["goal_index"])
            starts.setdefault(key, t["fresh_start"])
            assert t["fresh_start"] == starts[key]
    assert any(starts.values()), "no trial got a fresh start"


def test_fresh_starts_are_not_the_goal_slides_own(table):
    from iida_lite.robot.dataset import task_datasets

    cfg, path, res, _ = table
    test = task_datasets("robot_slide", "smoke", 0, False)["test"]
    names = list(test.meta["object_names"])
    for t in res["blocks"]["dr/0/4"]["trials"]:
        e = names.index(t["object"])
        q = np.flatnonzero(test.env_ids == e)[t["goal_index"]]
        own = test.states[q]
        if t["fresh_start"]:  # drawn anew, not replayed (2 cm: beyond placement and detection)
            assert np.linalg.norm(np.subtract(t["start"], own)) > 0.02
    assert cfg.start == "fresh"
    with pytest.raises(ValueError, match="start must be"):
        TableIIConfig(start="anywhere")
    with pytest.raises(ValueError, match="judge must be"):
        TableIIConfig(judge="eyes")


def test_resume_does_no_work_and_other_settings_are_refused(table, monkeypatch):
    cfg, path, res, _ = table
    before = path.read_bytes()

    def no_work(*a, **k):
        raise AssertionError("a finished block ran again")

    monkeypatch.setattr(t2, "_trials", no_work)
    again = run_table2(cfg, path, progress=False)
    assert again["blocks"] == res["blocks"] and path.read_bytes() == before
    with pytest.raises(ValueError, match="another configuration"):
        run_table2(TableIIConfig(**{**cfg.__dict__, "goals_per_object": 1}), path,
                   progress=False)


def test_the_summary_pairs_seeds_and_the_oracle_plans_through_the_truth(table):
    cfg, path, res, _ = table
    s = summarize_table2(load_table2(path))
    assert set(s) == {"dr", "iida-mean", "oracle", "random"}
    for row, e in s.items():
        assert e["n_seeds"] == 2 and e["n_goals"] == 4
        assert e["success_ci"][0] <= e["success"] <= e["success_ci"][1]
        assert np.isclose(e["success"], np.mean(e["success_per_seed"]))
        if row != "dr":
            assert np.allclose(e["vs_dr_per_seed"], np.subtract(e["success_per_seed"],
                                                                s["dr"]["success_per_seed"]))
    oracle = [t for k, b in res["blocks"].items() if k.startswith("oracle/") for t in b["trials"]]
    assert np.median([t["miss_m"] for t in oracle]) < 0.05  # the simulator knows the physics
    table_ = per_object_table(res)
    assert set(table_) == {"sponge", "green_cup"} and "oracle" in table_["sponge"]
    sweep = context_sweep(res)
    assert set(sweep["iida-mean"]) == {0, 4}
    text = render_table2(res)
    assert "oracle" in text and "42.6" in text and "agree" in text


def test_bad_settings_are_refused_before_any_work():
    with pytest.raises(ValueError, match="context sizes"):
        TableIIConfig(n_context=25)
    with pytest.raises(ValueError, match="sweep_methods"):
        TableIIConfig(methods=("dr",), sweep_methods=("iida-mean",))
    with pytest.raises(ValueError, match="goals_per_object"):
        TableIIConfig(goals_per_object=0)
    with pytest.raises(KeyError, match="unknown method"):
        TableIIConfig(methods=("nope",), sweep_methods=())


def test_a_results_file_of_another_kind_is_refused(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"format": "iida-lite-results", "version": 2}))
    with pytest.raises(ValueError, match="Table II"):
        load_table2(bad)


def test_a_file_gains_a_context_sweep_and_refuses_other_changes(table):
    """A finished Table II may gain a sweep (new methods or sizes): only the new blocks run,
    the old ones stay byte for byte, and the file records the extension; any other change of
    configuration is refused before any work."""
    import dataclasses

    cfg, path, res, _ = table
    before = load_table2(path)["blocks"]
    wider = dataclasses.replace(cfg, sweep_sizes=(0, 2))
    assert wider.extends(cfg.to_json()) and not cfg.extends(wider.to_json())
    out = run_table2(wider, path, progress=False, command="wider")
    assert set(out["blocks"]) - set(before) == {"iida-mean/0/2"}
    assert all(out["blocks"][k] == v for k, v in before.items())
    assert out["config"] == wider.to_json() and out["extended"][-1]["command"] == "wider"
    for other in (dataclasses.replace(wider, preset="clean"),
                  dataclasses.replace(wider, sweep_methods=(), sweep_sizes=(0,)),
                  dataclasses.replace(wider, seeds=(0,))):
        with pytest.raises(ValueError, match="another configuration"):
            run_table2(other, path, progress=False)


def test_rms_euclidean_error_is_the_root_of_the_mean_squared_distance(table):
    """``rms_euclidean_m`` (sqrt(2 x test MSE)) equals the RMS of the predicted ends' distances
    computed here from the model's predictions, and the mean distance is never above it."""
    import torch

    from iida_lite.experiments import ExperimentConfig, rms_euclidean_m, run_experiment
    from iida_lite.robot.dataset import task_datasets
    from iida_lite.train import train_method
    from iida_lite.train.loop import evaluation_seed

    cfg, path, _, _ = table
    exp = ExperimentConfig(task="robot_slide", methods=("dr",), seeds=(0,), scale="smoke",
                           steps=150, device="cpu")
    run = run_experiment(exp, path.parent / "t1.json", progress=False)["runs"][0]
    data = task_datasets("robot_slide", "smoke", 0, False)
    tc = exp.train_config("dr", 0).replace(progress=False)
    model = train_method("dr", data["train"], data["val"], tc, 0).model  # from the cache
    sq = [((model.predict(b).double() - b.s_next.double()) ** 2).sum(dim=1)
          for b in data["test"].iter_batches(1024, tc.n_context, evaluation_seed(0), "cpu",
                                             tc.sampling)]
    direct = float(torch.cat(sq).mean().sqrt())
    assert rms_euclidean_m(run) == pytest.approx(direct, rel=1e-5)
    assert run["metrics"]["mean_euclidean_m"] <= rms_euclidean_m(run)
