"""Launchers (issue 20): local worker processes and a submitit job array (its local executor)
run a Table I grid to the same results file as the serial runner; a failing job is reported
with its traceback while the others land; a relaunch resumes the half-finished array."""

from __future__ import annotations

import dataclasses
import os

import pytest
import torch

from iida_lite.experiments.launch import (
    LaunchSettings,
    expected_cost,
    launch,
    longest_first,
    model_jobs,
    table1_jobs,
    worker_threads,
)
from iida_lite.experiments.results import load_results
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import run_experiment

STEPS = 30


def _submitit():
    """submitit, which .ci/run installs: missing under CI=true is a failure, else a skip."""
    try:
        import submitit
    except ImportError:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("submitit is missing under CI=true (.ci/run installs it)", pytrace=False)
        pytest.skip("submitit is not installed (pip install 'iida_lite[slurm]')")
    return submitit


def _numbers(path):
    res = load_results(path)
    runs = [(r["method"], r["seed"], r["test_mse"], r["best_val_mse"], r["best_step"],
             r["metrics"].get("n_test")) for r in res["runs"]]
    return res["config"]["methods"], res["config"]["seeds"], runs


def _config(task: str) -> ExperimentConfig:
    return ExperimentConfig(task=task, methods=("dr", "iida-mean"), seeds=(0, 1), scale="smoke",
                            steps=STEPS, device="cpu")


def test_settings_checked_before_any_work():
    with pytest.raises(ValueError, match="unknown launcher"):
        LaunchSettings(launcher="ssh")
    with pytest.raises(ValueError, match="--jobs must be a positive int"):
        LaunchSettings(jobs=0)
    with pytest.raises(ValueError, match="needs --log-dir"):
        LaunchSettings(launcher="slurm")


def test_longest_jobs_start_first():
    cfg = ExperimentConfig(task="humanoid", scale="cpu", seeds=(0, 1), device="cpu")
    jobs = table1_jobs(cfg, "unused.json")
    order = [(j.method, j.seed) for j in longest_first(jobs)]
    # the order the Humanoid's CPU-scale runs took (data/results/table1-humanoid-cpu.json):
    # LSTM, transformer, iMAML, average pooling, then the context-free models
    assert [m for m, _ in order[:8]] == ["iida-lstm"] * 2 + ["iida-transformer"] * 2 + [
        "imaml"] * 2 + ["iida-mean"] * 2
    # equal costs keep the grid's seed-major order
    assert order[:2] == [("iida-lstm", 0), ("iida-lstm", 1)]
    assert order[8:] == [("dr", 0), ("explicit", 0), ("dr", 1), ("explicit", 1)]
    assert sorted(order) == sorted((j.method, j.seed) for j in jobs)  # nothing lost
    # the cost grows with the steps and, for a context model, with N; DR ignores N
    one = ExperimentConfig(task="hopper", scale="smoke", methods=("iida-mean",), seeds=(0,),
                           device="cpu")
    base = expected_cost(table1_jobs(one, "x.json")[0])
    assert expected_cost(table1_jobs(dataclasses.replace(one, steps=3000), "x.json")[0]) > base
    assert expected_cost(table1_jobs(dataclasses.replace(one, n_context=256), "x.json")[0]) > base
    dr = dataclasses.replace(one, methods=("dr",))
    assert expected_cost(table1_jobs(dataclasses.replace(dr, n_context=256), "x.json")[0]) == (
        expected_cost(table1_jobs(dr, "x.json")[0]))
    # a variable-N model job weighs by its largest N
    [fixed] = model_jobs(one)
    [wide] = model_jobs(one, (("var", {"variable_n": True, "n_context_range": (0, 500)}),))
    assert expected_cost(wide) > expected_cost(fixed)


def test_local_launcher_gives_the_serial_file(tmp_path, monkeypatch):
    cfg = _config("robot_slide")
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache-serial"))
    # the serial run at the workers' thread count: only then are the files equal bit for bit
    threads, before = worker_threads(2, 4), torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        run_experiment(cfg, tmp_path / "serial.json", progress=False)
    finally:
        torch.set_num_threads(before)
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache-local"))  # no shared model cache
    report = launch(table1_jobs(cfg, tmp_path / "local.json"),
                    LaunchSettings(launcher="local", jobs=2), progress=None)
    assert report.status == {f"table1/robot_slide/{m}/{s}": "done"
                             for s in (0, 1) for m in ("dr", "iida-mean")}
    assert _numbers(tmp_path / "local.json") == _numbers(tmp_path / "serial.json")
    # every run says how many torch threads trained it: the workers' share of the cores
    for name in ("local.json", "serial.json"):
        assert {r["torch_threads"] for r in load_results(tmp_path / name)["runs"]} == {threads}
    again = launch(table1_jobs(cfg, tmp_path / "local.json"),
                   LaunchSettings(launcher="local", jobs=2), progress=None)
    assert set(again.status.values()) == {"skipped"}


def test_submitit_array_reports_a_failure_and_resumes(tmp_path, monkeypatch):
    _submitit()
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    jobs = []
    for task in ("robot_slide", "hopper"):
        jobs += table1_jobs(_config(task), tmp_path / f"table1-{task}.json")
    assert len(jobs) == 8
    bad = "table1/hopper/iida-mean/1"
    broken = [dataclasses.replace(j, config=dataclasses.replace(j.config, n_context=100000))
              if j.key == bad else j for j in jobs]
    settings = LaunchSettings(launcher="slurm", cluster="local", log_dir=str(tmp_path / "logs"),
                              poll_s=0.5, time_limit_min=10)
    report = launch(broken, settings, progress=None)
    assert report.failed == [bad]
    assert "Traceback" in report.tracebacks[bad] and "ValueError" in report.tracebacks[bad]
    assert sum(v == "done" for v in report.status.values()) == 7
    _, _, hopper = _numbers(tmp_path / "table1-hopper.json")
    assert [(m, s) for m, s, *_ in hopper] == [("dr", 0), ("iida-mean", 0), ("dr", 1)]
    assert len(load_results(tmp_path / "table1-robot_slide.json")["runs"]) == 4
    assert (tmp_path / "logs" / "launch-state.json").exists()
    # relaunch the fixed grid in the same folder: only the failed job runs
    again = launch(jobs, settings, progress=None)
    assert again.status[bad] == "done"
    assert sum(v == "skipped" for v in again.status.values()) == 7
    methods, seeds, hopper = _numbers(tmp_path / "table1-hopper.json")
    assert (methods, seeds) == (["dr", "iida-mean"], [0, 1])
    assert [(m, s) for m, s, *_ in hopper] == [("dr", 0), ("iida-mean", 0), ("dr", 1),
                                                ("iida-mean", 1)]
