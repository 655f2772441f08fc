"""The Table I runner: results file, resume, table rendering, errors."""

import json

import numpy as np
import pytest

from iida_lite.experiments.results import (
    best_reduction,
    block_verdict,
    in_method_order,
    load_results,
    merge_results,
    plot_table,
    render_table,
    seed_verdict,
)
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import run_experiment
from iida_lite.paths import DATA_DIR


def test_results_are_written_per_run_and_resumed(tmp_path, toy_data):
    cfg = ExperimentConfig(task="slide_puck", methods=("dr", "iida-mean"), seeds=(0, 1),
                           scale="smoke", n_context=4, steps=60, device="cpu")
    path = tmp_path / "r.json"
    res = run_experiment(cfg, path, progress=False)
    assert [(r["method"], r["seed"]) for r in res["runs"]] == [
        ("dr", 0), ("iida-mean", 0), ("dr", 1), ("iida-mean", 1)]
    on_disk = load_results(path)
    assert on_disk["runs"] == res["runs"] and on_disk["versions"]["torch"]
    # drop the last run, as if the process had died during it: only that run is redone
    on_disk["runs"] = on_disk["runs"][:3]
    path.write_text(json.dumps(on_disk))
    n_calls = len(toy_data)
    again = run_experiment(cfg, path, progress=False)
    assert len(again["runs"]) == 4 and again["runs"][:3] == on_disk["runs"]
    assert len(toy_data) == n_calls + 1  # datasets of seed 1 only
    text = render_table(again)
    assert "paper" in text and "18.64" in text and "less error" in text


def test_resume_refuses_a_file_of_another_configuration(tmp_path, toy_data):
    cfg = ExperimentConfig(task="slide_puck", methods=("dr",), seeds=(0,), scale="smoke",
                           n_context=4, steps=20, device="cpu")
    path = tmp_path / "r.json"
    run_experiment(cfg, path, progress=False)
    other = ExperimentConfig(task="slide_puck", methods=("dr",), seeds=(0,), scale="smoke",
                             n_context=4, steps=30, device="cpu")
    with pytest.raises(ValueError, match="another configuration"):
        run_experiment(other, path, progress=False)


def test_more_seeds_and_methods_extend_a_results_file(tmp_path, toy_data):
    base = dict(task="slide_puck", scale="smoke", n_context=4, steps=20, device="cpu")
    path = tmp_path / "r.json"
    first = run_experiment(ExperimentConfig(methods=("dr",), seeds=(0,), **base), path,
                           progress=False)
    more = run_experiment(ExperimentConfig(methods=("iida-mean", "dr"), seeds=(1, 0), **base),
                          path, progress=False)
    assert more["runs"][0] == first["runs"][0]  # seed 0 of DR is kept, not redone
    assert sorted((r["method"], r["seed"]) for r in more["runs"]) == [
        ("dr", 0), ("dr", 1), ("iida-mean", 0), ("iida-mean", 1)]
    assert load_results(path)["config"]["methods"] == ["dr", "iida-mean"]
    assert load_results(path)["config"]["seeds"] == [0, 1]


def test_bad_names_fail_at_once():
    with pytest.raises(KeyError, match="allowed"):
        ExperimentConfig(methods=("dr", "pearl"))
    with pytest.raises(KeyError, match="allowed"):
        ExperimentConfig(task="cartpole")
    with pytest.raises(ValueError, match="scale"):
        ExperimentConfig(scale="huge")


def test_best_reduction():
    mse = {"dr": np.array([4.0]), "imaml": np.array([5.0]), "iida-mean": np.array([1.0]),
           "iida-lstm": np.array([2.0])}
    assert best_reduction(mse) == ("iida-mean", "dr", 0.75)
    assert best_reduction({"dr": np.array([1.0])}) is None


def test_damaged_results_file(tmp_path):
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="damaged"):
        load_results(tmp_path / "bad.json")


def test_a_multistep_body_runs_through_the_same_runner(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    cfg = ExperimentConfig(task="swimmer", methods=("dr", "iida-mean"), seeds=(0,),
                           scale="smoke", steps=30, device="cpu")
    assert cfg.context_size == 32
    assert ExperimentConfig(task="swimmer", methods=("dr",)).context_size == 128
    res = run_experiment(cfg, tmp_path / "swimmer.json", progress=False)
    assert [r["method"] for r in res["runs"]] == ["dr", "iida-mean"]
    assert all(np.isfinite(r["test_mse"]) for r in res["runs"])
    assert "45.47" in render_table(res)  # the paper's Swimmer DR number is printed beside ours


def test_merge_joins_files_of_one_task_and_refuses_duplicates(tmp_path, toy_data):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = dict(task="slide_puck", scale="smoke", n_context=4, seeds=(0,), device="cpu")
    a = run_experiment(ExperimentConfig(methods=("dr",), steps=20, **base), tmp_path / "a.json",
                       progress=False)
    b = run_experiment(ExperimentConfig(methods=("iida-mean",), steps=30, **base),
                       tmp_path / "b.json", progress=False)
    (merged,) = merge_results([a, b])
    assert [r["method"] for r in merged["runs"]] == ["dr", "iida-mean"]
    assert merged["config"]["methods"] == ["dr", "iida-mean"] and len(merged["sources"]) == 2
    assert "less error" in render_table(merged)
    with pytest.raises(ValueError, match="more than one"):
        merge_results([a, a])
    other_scale = run_experiment(ExperimentConfig(methods=("dr",), steps=20,
                                                  **{**base, "scale": "cpu"}),
                                 tmp_path / "c.json", progress=False)
    assert [blk["config"]["scale"] for blk in merge_results([a, other_scale, b])] == [
        "smoke", "cpu"]  # the same (method, seed) at two scales: two blocks, no error
    fig, ax = plt.subplots()
    plot_table(ax, merged)
    assert len(ax.patches) == 2
    plt.close(fig)


def test_original_edits_build_another_dataset_and_label_their_results(tmp_path, monkeypatch):
    """``edits="original"`` keeps the (s, a) of the split and changes only s'; its results say so
    and never merge with MjSpec results; bad combinations fail before any work."""
    from iida_lite.data.multi_step import MultiStepConfig, build_multistep

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    cfg = MultiStepConfig.smoke("swimmer")
    ours = build_multistep(cfg, progress=False)["train"]
    orig = build_multistep(cfg.with_edits("original"), progress=False)["train"]
    assert cfg.key("train") != cfg.with_edits("original").key("train")
    np.testing.assert_array_equal(ours.states, orig.states)
    np.testing.assert_array_equal(ours.params, orig.params)
    assert not np.allclose(ours.next_states, orig.next_states)
    with pytest.raises(ValueError, match="allowed"):
        MultiStepConfig.smoke("swimmer").with_edits("bogus")
    with pytest.raises(ValueError, match="not 'humanoid'"):
        MultiStepConfig.smoke("humanoid").with_edits("original")
    with pytest.raises(ValueError, match="multi-step bodies"):
        ExperimentConfig(task="slide_puck", methods=("dr",), edits="original")

    base = dict(task="swimmer", methods=("dr",), seeds=(0,), scale="smoke", steps=20,
                device="cpu")
    a = run_experiment(ExperimentConfig(**base), tmp_path / "a.json", progress=False)
    b = run_experiment(ExperimentConfig(**base, edits="original"), tmp_path / "b.json",
                       progress=False)
    assert "original edits" in render_table(b) and "original edits" not in render_table(a)
    assert a["runs"][0]["test_mse"] != b["runs"][0]["test_mse"]
    blocks = merge_results([a, b])  # two blocks, never one
    assert [blk["config"].get("edits") for blk in blocks] == ["mjspec", "original"]
    assert [len(blk["runs"]) for blk in blocks] == [1, 1]
    with pytest.raises(ValueError, match="another configuration"):
        run_experiment(ExperimentConfig(**base, edits="original"), tmp_path / "a.json",
                       progress=False)
    # files written before the field existed (every shipped one) still extend
    old = json.loads((tmp_path / "a.json").read_text())
    del old["config"]["edits"]
    (tmp_path / "a.json").write_text(json.dumps(old))
    ext = run_experiment(ExperimentConfig(**{**base, "seeds": (0, 1)}), tmp_path / "a.json",
                         progress=False)
    assert [r["seed"] for r in ext["runs"]] == [0, 1]


def test_a_negative_reduction_reads_as_more_error():
    from iida_lite.experiments.results import describe_change

    assert describe_change(0.81) == "81% less error"
    assert describe_change(-0.031) == "3% more error"


def test_shipped_results_keep_scales_apart_and_filter_tasks():
    from iida_lite.experiments.results import block_key, shipped_results

    bodies = shipped_results("table1-hopper-*.json", ("hopper",))
    main = [b for b in bodies if not block_key(b)[4]]  # variants (seeds10) are blocks of their own
    assert sorted(b["config"]["scale"] for b in main) == ["cpu", "paper"]
    assert all(block_key(b)[4] == "seeds10" for b in bodies if b not in main)
    assert shipped_results("table1-hopper-*.json", ("swimmer",)) == []

    blocks = shipped_results("table1-slide_puck-*.json")  # superseded files left out
    (single,) = [b for b in blocks if not block_key(b)[4]]  # control variants: own blocks
    assert {r["method"] for r in single["runs"]} >= {"dr", "imaml"}
    assert all(block_key(b)[4] for b in blocks if b is not single)
    # the push box iMAML file (paper scale, --steps 1000) joins its task's CPU-scale block
    (box,) = shipped_results("table1-push_box-*.json")
    assert {r["method"] for r in box["runs"]} >= {"dr", "imaml"}
    old = [b for b in shipped_results("table1-slide_puck-*.json", superseded=True)
           if block_key(b) not in {block_key(x) for x in blocks}]
    assert len(old) == 1 and block_key(old[0])[3] == "all"  # the old rule's files, kept apart


SHIPPED_TABLE1 = sorted((DATA_DIR / "results").glob("table1-*.json")) + sorted(
    (DATA_DIR / "results").glob("edits-*.json"))


@pytest.mark.parametrize("path", SHIPPED_TABLE1, ids=lambda p: p.name)
def test_a_shipped_results_files_command_finds_its_runs_done(path, tmp_path, monkeypatch):
    """Re-running the command a shipped file records trains and simulates nothing and leaves the
    file as it is (the package layout may move code, never invalidate results)."""
    import shlex

    import iida_lite.experiments.table1 as table1_mod
    from iida_lite.__main__ import build_parser, table1_config

    res = load_results(path)
    # a file made before a default changed states the command that reproduces it now
    command = res.get("reproduce") or res["command"].split(" (")[0]  # some add a note
    argv = shlex.split(command)[3:]  # drop "python -m iida_lite"
    args = build_parser().parse_args(argv)
    copy = tmp_path / path.name
    copy.write_bytes(path.read_bytes())

    def no_work(*a, **k):
        raise AssertionError(f"{path.name}: its own command did work again")

    monkeypatch.setattr(table1_mod, "train_method", no_work)
    monkeypatch.setattr(table1_mod, "task_datasets", no_work)
    table1_mod.run_experiment(table1_config(args), copy, progress=False)
    assert copy.read_bytes() == path.read_bytes()


def test_seed_verdict_says_when_a_comparison_carries_no_information():
    one = seed_verdict([1.0], [2.0], "iida-mean", "dr")
    assert "50% less error" in one and "one seed" in one and "not evidence" in one
    assert "lower on all 3 seeds" in seed_verdict([1, 1, 1], [2, 2, 2], "iida-mean", "dr")
    assert "higher on all 2 seeds" in seed_verdict([3, 3], [2, 2], "iida-mean", "dr")
    mixed = seed_verdict([1.0, 3.0], [2.0, 2.0], "iida-mean", "dr")
    assert "lower on 1 of 2 seeds" in mixed and "not resolved" in mixed
    assert "smoke mode" in seed_verdict([1.0], [2.0], "dr", "imaml", smoke=True)
    with pytest.raises(ValueError, match="paired by seed"):
        seed_verdict([1.0, 2.0], [1.0], "dr", "imaml")


def test_tables_and_figures_list_methods_in_the_papers_order():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [{"method": m, "seed": s, "test_mse": v * 1e-4}
            for m, v in (("iida-mean", 1.0), ("explicit", 2.0), ("dr", 4.0)) for s, v in
            ((0, v), (1, 3 * v))]
    res = {"config": {"task": "slide_puck", "scale": "cpu"}, "runs": runs}
    assert list(in_method_order({"x": 0, "iida-mean": 1, "dr": 2})) == ["dr", "iida-mean", "x"]
    text = render_table(res)
    assert text.index("  dr ") < text.index("  explicit ") < text.index("  iida-mean ")
    assert "RMSE per coordinate, ours, all (cm): dr 2.73, explicit 1.93, iida-mean 1.37" in text
    one = render_table({**res, "runs": [r for r in runs if r["seed"] == 0]})
    dr_row = next(line for line in one.splitlines() if line.startswith("  dr "))
    assert dr_row.count("±") == 1  # the paper's; one seed of ours prints its mean only
    fig, ax = plt.subplots()
    plot_table(ax, res)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["Domain randomisation", "Explicit ID",
                                                            "IIDA (average)"]
    assert "lower on all 2 seeds" in block_verdict(res, "iida-mean", "dr")
    assert block_verdict(res, "iida-mean", "imaml") is None  # no iMAML run
    assert ax.get_ylim()[0] >= 0  # every seed a dot: nothing drawn below zero
    plt.close(fig)
    fig, ax = plt.subplots()
    plot_table(ax, res, log=True)
    assert ax.get_yscale() == "log" and not ax.patches  # no bars on a log axis
    plt.close(fig)


def test_a_table_without_details_leaves_its_bookkeeping_to_render_details():
    from iida_lite.experiments import render_details

    runs = [{"method": m, "seed": s, "test_mse": v * (1 + s) * 1e-4}
            for m, v in (("iida-mean", 1.0), ("dr", 4.0)) for s in (0, 1)]
    res = {"config": {"task": "slide_puck", "scale": "cpu"}, "runs": runs,
           "command": "python -m iida_lite table1 --task slide_puck", "note": "a test block",
           "wall_time_s": 7200.0,
           "data": {"0": {"status": {"train": {"ok": 9, "not_stopped": 1}}}}}
    full, short, details = render_table(res), render_table(res, details=False), \
        render_details(res)
    assert short.splitlines() == full.splitlines()[:len(short.splitlines())]  # the same table
    for bookkeeping in ("paired per-seed differences", "seed 0: train 1/10 not at rest"):
        assert bookkeeping in full and bookkeeping not in short and bookkeeping in details
    assert "best IIDA (iida-mean)" in short and "  dr " in short
    assert short.splitlines()[0] == details.splitlines()[0]  # each names its block
    assert "from: python -m iida_lite table1 --task slide_puck" in details
    assert "note: a test block" in details and "2.0 h of training in all" in details
    assert "6 min of training" in render_details({**res, "wall_time_s": 340.0})
    assert "  dr " not in details  # no second copy of the table
    resumed = {**res, "runs": [{**r, "command": res["command"] if r["seed"] == 0 else
                                "python -m iida_lite table1 --task slide_puck --seeds 0 1"}
                               for r in runs]}
    text = render_details(resumed)
    assert ("iida-mean seed 1, dr seed 1 from: python -m iida_lite table1 --task slide_puck "
            "--seeds 0 1") in text
    assert text.count("from: python -m iida_lite table1 --task slide_puck\n") <= 1


def test_robot_errors_print_a_spread_only_over_several_seeds():
    from iida_lite.experiments import render_robot_errors

    runs = [{"method": "dr", "seed": s, "test_mse": 2e-4 * (1 + s),
             "metrics": {"mean_euclidean_m": 0.015 * (1 + s)}} for s in (0, 1)]
    two = render_robot_errors({"runs": runs})
    one = render_robot_errors({"runs": runs[:1]})
    assert "±" in two and "over 2 seeds" in two
    assert "±" not in one and "RMS  2.00 cm, mean  1.50 cm over 1 seed " in one


def test_a_file_written_from_a_notebook_kernel_does_not_record_the_kernels_command_line(
        monkeypatch):
    import sys

    from iida_lite.io import this_command

    monkeypatch.setattr(sys, "argv", ["/x/site-packages/ipykernel_launcher.py", "-f",
                                      "/tmp/kernel-1.json"])
    assert this_command() == "the Python API, from a notebook kernel"
    monkeypatch.setattr(sys, "argv", ["/x/iida_lite/__main__.py", "table1", "--task", "hopper"])
    assert this_command() == "/x/iida_lite/__main__.py table1 --task hopper"
    monkeypatch.setattr(sys, "argv", ["/x/iida_lite/__main__.py", "latent", "--grid", "",
                                      "--note", "two words"])
    assert this_command() == "/x/iida_lite/__main__.py latent --grid '' --note 'two words'"
