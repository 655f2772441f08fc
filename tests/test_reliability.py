"""Nothing lost, nothing stale: one test (or more) for every item of the reliability issue.

Each test names the item it guards: (1) the model cache and dataset identity, (2) concurrent
results writers, (3) duplicate seeds and methods, (4) resume of table1, latent and openloop,
(5) unwritable folders, (6) corrupt checkpoints and dataset files, (7) late or bare errors,
(8) silently odd inputs, (9) litter and overwrites.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import iida_lite
import iida_lite.experiments.latent_study as latent_study_mod
import iida_lite.experiments.open_loop_study as open_loop_mod
import iida_lite.experiments.table1 as table1_mod
from iida_lite.__main__ import main as cli
from iida_lite.course import ExerciseError, check
from iida_lite.data import ContextDataset, SimulatorResetError, random_transitions, relabel
from iida_lite.envs import get_body
from iida_lite.experiments import ExperimentConfig, load_results, merge_results, run_experiment
from iida_lite.experiments.latent_study import LatentStudyConfig, run_study
from iida_lite.experiments.results import migrate, record_run
from iida_lite.io import atomic_path, remove_stale_temps, update_json
from iida_lite.models import make_model
from iida_lite.train import TrainConfig, evaluate, load_model, save_model, train_method
from tests.golden import check_golden
from tests.test_experiment import toy_split

ROOT = Path(__file__).resolve().parent.parent
CFG = TrainConfig(steps=60, eval_every=30, n_context=4, device="cpu")


def fake_task_datasets(task, scale, seed, *args, **kwargs):
    return toy_data_of(seed)


def curve(history: dict) -> tuple:
    """What a training run learnt (its losses), without its wall-clock times."""
    return tuple(history["train_loss"]), tuple(history["val_mse"])


def without_times(obj):
    """``obj`` with every ``wall_time_s`` entry removed (they differ between any two runs)."""
    if isinstance(obj, dict):
        return {k: without_times(v) for k, v in obj.items() if k != "wall_time_s"}
    return obj


def toy_data_of(seed: int) -> dict[str, ContextDataset]:
    return {"train": toy_split(20, 12, seed, "train"), "val": toy_split(6, 12, seed + 10, "val"),
            "test": toy_split(6, 12, seed + 20, "test")}


# ---------------------------------------------------------------------- (1) the model cache
def test_item1_same_size_datasets_without_metadata_never_share_a_model(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    a, b = toy_split(20, 12, 0, "train"), toy_split(20, 12, 5, "train")
    strip = {"family": None, "split": None, "seed": None}
    a = ContextDataset.from_arrays(a.states, a.actions, a.next_states, a.env_ids, **strip)
    b = ContextDataset.from_arrays(b.states, b.actions, b.next_states, b.env_ids, **strip)
    val = toy_split(6, 12, 1, "val")
    assert a.n_transitions == b.n_transitions and a.content_hash() != b.content_hash()
    first = train_method("dr", a, val, CFG, seed=0)
    second = train_method("dr", b, val, CFG, seed=0)
    fresh = train_method("dr", b, val, CFG, seed=0, cache=False)
    assert curve(second.history) == curve(fresh.history)  # B's own model, not A's from the cache
    assert curve(first.history) != curve(second.history)
    assert len(list((tmp_path / "models").glob("*.pt"))) == 2


def test_item1_the_validation_set_and_subset_halves_are_part_of_the_key(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    data = toy_split(20, 12, 0, "train")
    half_a, half_b = data.subset_envs(range(10)), data.subset_envs(range(10, 20))
    val1, val2 = toy_split(6, 12, 1, "val"), toy_split(6, 12, 2, "val")
    ra = train_method("dr", half_a, val1, CFG, seed=0)
    rb = train_method("dr", half_b, val1, CFG, seed=0)
    assert curve(ra.history) != curve(rb.history)
    r2 = train_method("dr", half_a, val2, CFG, seed=0)
    assert r2.history["val_mse"] != ra.history["val_mse"]
    assert half_a.content_hash() == data.subset_envs(range(10)).content_hash()  # stable


# ---------------------------------------------------------------------- (2) concurrent writers
def _write_runs(path: str, worker: int, n: int) -> None:
    config = ExperimentConfig(task="slide_puck", methods=("dr",), seeds=(0,), scale="smoke")
    for k in range(n):
        seed = worker * n + k
        record_run(path, config.to_json(), {"method": "dr", "seed": seed, "test_mse": 1.0 + seed,
                                            "wall_time_s": 0.0}, "test")


def test_item2_eight_processes_times_25_runs_into_one_results_file_keep_all_200(tmp_path):
    path = tmp_path / "results" / "table1.json"
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_write_runs, args=(str(path), w, 25)) for w in range(8)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    res = load_results(path)
    assert sorted(r["seed"] for r in res["runs"]) == list(range(200))
    assert not list(path.parent.glob(".*.tmp*")), "a writer left a temporary file"


def test_item2_a_run_recorded_by_another_process_meanwhile_is_kept(tmp_path, monkeypatch):
    """While this runner trains, "another process" records a run into the same file; this
    runner's write must re-read the file and keep it (a runner that wrote its start-time copy
    back would lose it)."""
    monkeypatch.setattr(table1_mod, "task_datasets", fake_task_datasets)
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "t.json"
    cfg = ExperimentConfig(task="slide_puck", methods=("dr",), seeds=(0,), scale="smoke",
                           steps=40, device="cpu")
    real_train = table1_mod.train_method

    def train_while_another_writes(*args, **kwargs):
        record_run(path, cfg.to_json(), {"method": "iida-mean", "seed": 7, "test_mse": 1.0},
                   "another process")
        return real_train(*args, **kwargs)

    monkeypatch.setattr(table1_mod, "train_method", train_while_another_writes)
    run_experiment(cfg, path, progress=False)
    assert {(r["method"], r["seed"]) for r in load_results(path)["runs"]} == {
        ("dr", 0), ("iida-mean", 7)}


# ---------------------------------------------------------------------- (3) duplicates
def test_item3_duplicate_seeds_and_methods_run_once(tmp_path, monkeypatch):
    monkeypatch.setattr(table1_mod, "task_datasets", fake_task_datasets)
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    with pytest.warns(UserWarning, match="twice"):
        cfg = ExperimentConfig(task="slide_puck", methods=("dr", "dr"), seeds=(0, 0),
                               scale="smoke", steps=40, device="cpu")
    assert cfg.methods == ("dr",) and cfg.seeds == (0,)
    res = run_experiment(cfg, tmp_path / "t.json", progress=False)
    assert len(res["runs"]) == 1


def test_item3_a_file_with_a_run_twice_is_refused_and_merge_refuses_duplicates(tmp_path):
    run = {"method": "dr", "seed": 0, "test_mse": 1.0}
    res = {"format": "iida-lite-results", "version": 1, "runs": [run, dict(run)],
           "config": {"task": "slide_puck", "scale": "smoke", "methods": ["dr"], "seeds": [0]}}
    with pytest.raises(ValueError, match="recorded twice"):
        migrate(res)
    one = migrate({**res, "runs": [run]})
    with pytest.raises(ValueError, match="more than one results file"):
        merge_results([one, one])


# ---------------------------------------------------------------------- (4) resume
TABLE1_SCRIPT = textwrap.dedent("""
    import sys
    import iida_lite.experiments.table1 as t
    from iida_lite.experiments import ExperimentConfig
    from tests.test_reliability import toy_data_of
    t.task_datasets = lambda task, scale, seed, *a, **k: toy_data_of(seed)
    cfg = ExperimentConfig(task="slide_puck", methods=("dr", "iida-mean"), seeds=(0, 1),
                           scale="smoke", steps=200, device="cpu")
    t.run_experiment(cfg, sys.argv[1], progress=False, cache=False)
""")


def _table1_cfg() -> ExperimentConfig:
    return ExperimentConfig(task="slide_puck", methods=("dr", "iida-mean"), seeds=(0, 1),
                            scale="smoke", steps=200, device="cpu")


def test_item4_table1_killed_with_sigkill_resumes_to_the_uninterrupted_result(tmp_path,
                                                                              monkeypatch):
    path = tmp_path / "killed.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "IIDA_CACHE": str(tmp_path / "c1")}
    proc = subprocess.Popen([sys.executable, "-c", TABLE1_SCRIPT, str(path)], cwd=ROOT, env=env)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if path.exists() and len(json.loads(path.read_text())["runs"]) >= 1:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    kept = load_results(path)["runs"]
    assert 1 <= len(kept) < 4
    monkeypatch.setattr(table1_mod, "task_datasets", fake_task_datasets)
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "c2"))
    resumed = run_experiment(_table1_cfg(), path, progress=False, cache=False)
    fresh = run_experiment(_table1_cfg(), tmp_path / "fresh.json", progress=False, cache=False)

    def mse(res):
        return {(r["method"], r["seed"]): r["test_mse"] for r in res["runs"]}

    assert mse(resumed) == mse(fresh)  # bit for bit: the same floats
    check_golden("table1-smoke", fresh)  # and the same as before any refactor
    assert resumed["runs"][:len(kept)] == kept  # the runs finished before the kill, unchanged
    assert not list(tmp_path.glob(".*.tmp*"))


def _latent_cfg() -> LatentStudyConfig:
    return LatentStudyConfig(task="slide_puck", scale="smoke", seeds=(0, 1), steps=30,
                             encoders=("iida-mean",), variable_n=(), sizes=(0, 1, 2, 4),
                             sc_sizes=(1, 2), sc_envs=4, n_sets=3, grid_train_sizes=(1, 2),
                             wide_per_env=8, device="cpu")


def test_item4_latent_study_interrupted_in_the_grid_resumes_it_on_the_first_seed(
        tmp_path, monkeypatch, toy_data):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    real = latent_study_mod.train_test_grid
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(kwargs.get("seed"))
        raise KeyboardInterrupt

    monkeypatch.setattr(latent_study_mod, "train_test_grid", interrupted)
    path = tmp_path / "study.json"
    with pytest.raises(KeyboardInterrupt):
        run_study(_latent_cfg(), path, progress=False)
    assert calls == [0] and json.loads(path.read_text())["grid"] is None
    monkeypatch.setattr(latent_study_mod, "train_test_grid", real)
    resumed = run_study(_latent_cfg(), path, progress=False)
    fresh = run_study(_latent_cfg(), tmp_path / "fresh.json", progress=False)
    assert resumed["grid"] is not None and resumed["grid"]["seed"] == 0
    assert resumed["grid"]["mse"] == fresh["grid"]["mse"]
    assert without_times(resumed["seeds"]) == without_times(fresh["seeds"])
    check_golden("latent-smoke", fresh)


def test_item4_openloop_interrupted_resumes_to_the_uninterrupted_curves(tmp_path, monkeypatch):
    class Out:
        model = None

    calls = []

    def fake_error(model, family, test, horizon, n_starts, n_context, seed):
        calls.append(seed)
        if len(calls) == 3 and os.environ.get("IIDA_TEST_INTERRUPT") == "1":
            raise KeyboardInterrupt
        return np.arange(1, horizon + 1) * (seed + len(calls) * 0)  # depends on the seed only

    monkeypatch.setattr(open_loop_mod, "task_datasets", lambda *a, **k: {"train": None,
                                                                          "val": None,
                                                                          "test": None})
    monkeypatch.setattr(open_loop_mod, "train_method", lambda *a, **k: Out())
    monkeypatch.setattr(open_loop_mod, "open_loop_error", fake_error)
    args = dict(body="hopper", scale="smoke", seeds=(0, 1), methods=("dr", "iida-mean"),
                horizon=4, n_starts=2, device="cpu", progress=False)
    path = tmp_path / "ol.json"
    monkeypatch.setenv("IIDA_TEST_INTERRUPT", "1")
    with pytest.raises(KeyboardInterrupt):
        open_loop_mod.run_open_loop_study(**args, path=path)
    assert len(json.loads(path.read_text())["partial"]) == 2
    monkeypatch.setenv("IIDA_TEST_INTERRUPT", "0")
    calls.clear()
    resumed = open_loop_mod.run_open_loop_study(**args, path=path)
    assert len(calls) == 2  # only the two missing (seed, method) pairs
    fresh = open_loop_mod.run_open_loop_study(**args, path=tmp_path / "fresh.json")
    assert resumed["curves"] == fresh["curves"]
    assert "partial" not in json.loads(path.read_text())


# ---------------------------------------------------------------------- (5) unwritable folders
def unwritable_folder(tmp_path: Path) -> Path:
    """A folder no one can write, root included: read-only for users, sysfs for root."""
    if os.geteuid() == 0:
        return Path("/sys/iida-lite-cannot-write-here")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    return folder


def test_item5_unwritable_results_folder_fails_before_any_work(tmp_path, monkeypatch):
    folder = unwritable_folder(tmp_path)
    called = []
    monkeypatch.setattr(table1_mod, "task_datasets", lambda *a, **k: called.append(1))
    with pytest.raises(PermissionError, match="nothing has been computed"):
        run_experiment(_table1_cfg(), folder / "t.json", progress=False)
    with pytest.raises(PermissionError, match="nothing has been computed"):
        run_study(_latent_cfg(), folder / "s.json", progress=False)
    assert not called


def test_item5_unwritable_dataset_cache_fails_before_simulating(tmp_path, monkeypatch):
    from iida_lite.data.context import load_or_build

    built = []
    with pytest.raises(PermissionError, match="dataset cache"):
        load_or_build(unwritable_folder(tmp_path) / "d.npz", lambda: built.append(1))
    assert not built


def test_item5_results_or_cache_path_that_is_a_file_fails_before_any_work(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    called = []
    monkeypatch.setattr(table1_mod, "task_datasets", lambda *a, **k: called.append(1))
    with pytest.raises(NotADirectoryError, match="is a file"):
        run_experiment(_table1_cfg(), blocker / "t.json", progress=False)
    with pytest.raises(NotADirectoryError, match="IIDA_CACHE"):
        monkeypatch.setenv("IIDA_CACHE", str(blocker))
        iida_lite.data.build_datasets(iida_lite.data.DatasetConfig.for_mode("slide_puck", True))
    assert not called


def test_item5_a_failed_cache_write_warns_and_keeps_the_model(tmp_path, monkeypatch):
    import iida_lite.train.cached as cached

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cached, "save_model", full_disk)
    data = toy_data_of(0)
    with pytest.warns(UserWarning, match="could not write the model cache"):
        out = train_method("dr", data["train"], data["val"], CFG, seed=0)
    assert out.model is not None and np.isfinite(evaluate(out.model, data["test"], 4))


def test_item5_a_failed_dataset_cache_write_keeps_the_dataset(tmp_path, monkeypatch):
    from iida_lite.data.context import load_or_build

    def full_disk(self, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ContextDataset, "save", full_disk)
    with pytest.warns(UserWarning, match="kept in memory"):
        data = load_or_build(tmp_path / "d.npz", lambda: toy_split(3, 5, 0, "train"))
    assert data.n_transitions == 15


# ---------------------------------------------------------------------- (6) corrupt files
def test_item6_every_single_byte_flip_of_a_checkpoint_is_refused(tmp_path):
    model = make_model("dr", 2, 1, hidden=(8,), seed=0)
    path = save_model(model, tmp_path / "m.pt")
    raw = path.read_bytes()
    rng = np.random.default_rng(0)
    loaded_changed = 0
    for pos in rng.choice(len(raw), size=40, replace=False):
        bad = bytearray(raw)
        bad[pos] ^= 0xFF
        path.write_bytes(bytes(bad))
        try:
            back = load_model(path)
        except ValueError:
            continue
        if any(not torch.equal(a, b) for a, b in zip(back.state_dict().values(),
                                                     model.state_dict().values(), strict=True)):
            loaded_changed += 1
    assert loaded_changed == 0


def test_item6_a_changed_dataset_file_is_refused_with_rebuild(tmp_path):
    data = toy_split(4, 5, 0, "train")
    path = data.save(tmp_path / "d.npz")
    back = ContextDataset.load(path)
    assert back.content_hash() == data.content_hash()
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays["next_states"] = arrays["next_states"] + 1e-3
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match="digest.*rebuild"):
        ContextDataset.load(path)


# ---------------------------------------------------------------------- (7) late or bare errors
def test_item7_cli_errors_are_messages_before_any_work(tmp_path, capsys):
    assert cli(["table1", "--task", "slide_puck", "--scale", "smoke", "--device", "cuda",
                "--out", str(tmp_path / "x.json")]) == 2
    assert "CUDA device" in capsys.readouterr().err
    assert cli(["table1", "--scale", "smoke", "--override", "dr.bogus=3",
                "--out", str(tmp_path / "x.json")]) == 2
    assert "no field(s) ['bogus']" in capsys.readouterr().err
    assert cli(["table1", "--scale", "smoke", "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "iida-lite-results", "version": 1}))
    assert cli(["show", str(bad)]) == 2
    assert "lacks ['config', 'runs']" in capsys.readouterr().err
    bad.write_text(json.dumps({"format": "iida-lite-results", "version": 1, "runs": 3,
                               "config": {}}))
    assert cli(["show", str(bad)]) == 2
    assert "not a complete results file" in capsys.readouterr().err


def test_item7_dataset_files_that_are_not_datasets_say_rebuild(tmp_path):
    npy = tmp_path / "a.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(ValueError, match="rebuild the dataset"):
        ContextDataset.load(npy)
    data = toy_split(2, 3, 0, "train")
    path = data.save(tmp_path / "d.npz")
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays["header"] = np.array(json.dumps({"format_version": 2}))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match="no dataset header.*rebuild"):
        ContextDataset.load(path)


def test_item7_bad_values_say_what_is_wrong_and_what_is_allowed(monkeypatch, tmp_path):
    data = toy_split(3, 6, 0, "train")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="batch_size must be a positive int"):
        data.sample_batch(0, 2, rng)
    model = make_model("dr", 1, 1, hidden=(4,))
    with pytest.raises(ValueError, match="batch_size must be a positive int"):
        evaluate(model, data, 2, batch_size=0)
    with pytest.raises(ValueError, match="needs an int seed"):
        iida_lite.notebook_setup(seed="0", verbose=False)
    with pytest.raises(ExerciseError, match="pass it"):
        check("slide-distance", 0.3)
    monkeypatch.setenv("IIDA_SMOKE", "")
    with pytest.raises(ValueError, match="IIDA_SMOKE=1"):
        iida_lite.notebook_setup(verbose=False)
    monkeypatch.setenv("IIDA_SMOKE", "1")
    blocker = tmp_path / "f"
    blocker.write_text("x")
    monkeypatch.setenv("IIDA_CACHE", str(blocker))
    with pytest.raises(NotADirectoryError, match="IIDA_CACHE"):
        iida_lite.paths.cache_dir()


# ---------------------------------------------------------------------- (8) odd inputs
def test_item8_negative_or_float_indices_and_counts_are_refused():
    data = toy_split(3, 6, 0, "train")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"query indices must lie in \[0, 18\)"):
        data.context_indices(np.array([-1]), 2, rng)
    with pytest.raises(ValueError, match="must be integers"):
        data.make_batch(np.array([0.5]), 2, rng)
    with pytest.raises(ValueError, match="n_context must be an int"):
        data.context_indices(np.array([0]), 2.7, rng)
    with pytest.raises(ValueError, match="n_context must be an int"):
        data.sample_batch(4, 2.5, rng)


def test_item8_empty_or_repeated_environment_subsets_are_refused():
    data = toy_split(3, 6, 0, "train")
    with pytest.raises(ValueError, match="non-empty"):
        data.subset_envs([])
    with pytest.raises(ValueError, match="twice"):
        data.subset_envs([0, 0])
    assert data.subset_envs([2, 0]).n_envs == 2


def test_item8_states_that_make_mujoco_reset_are_refused_by_relabelling():
    family = get_body("hopper")
    states, actions = random_transitions(family, 4, np.random.default_rng(0), path_steps=2)
    states[1, family.nq:] = 1e9  # absurd velocities: MuJoCo resets the step
    models = [family.nominal_model]
    with pytest.raises(SimulatorResetError, match=r"1 of 4 relabelled rows \(transitions \[1\]"):
        relabel(family, models, states, actions, nthread=1)
    ok = relabel(family, models, np.delete(states, 1, 0), np.delete(actions, 1, 0), nthread=1)
    assert np.isfinite(ok).all()


# ---------------------------------------------------------------------- (9) litter, overwrites
KILLED_WRITER = textwrap.dedent("""
    import sys, time
    from iida_lite.io import atomic_path
    with atomic_path(sys.argv[1]) as tmp:
        tmp.write_text("half")
        print("writing", flush=True)
        time.sleep(60)
""")


def test_item9_a_killed_writers_temporary_file_is_removed_by_the_next_write(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(target)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert target.read_text() == "old" and len(list(tmp_path.glob(".out.json.tmp*"))) == 1
    update_json(target.with_suffix(".other"), lambda old: {})  # another file: not touched
    assert len(list(tmp_path.glob(".out.json.tmp*"))) == 1
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and not list(tmp_path.glob(".out.json.tmp*"))
    assert remove_stale_temps(target) == []


def test_item9_a_failed_write_leaves_no_temporary_file(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "x.npz") as tmp:
        tmp.write_text("partial")
        raise RuntimeError("crash")
    assert list(tmp_path.iterdir()) == []


def test_item9_strip_script_never_overwrites_a_foreign_hook(tmp_path, monkeypatch):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import strip_notebooks
    finally:
        sys.path.pop(0)
    hook = tmp_path / "pre-commit"
    hook.write_text("#!/bin/sh\nmy own checks\n")
    assert strip_notebooks.install_hook(hook) == 1
    assert hook.read_text() == "#!/bin/sh\nmy own checks\n"
    hook.unlink()
    assert strip_notebooks.install_hook(hook) == 0 and os.access(hook, os.X_OK)
    assert strip_notebooks.install_hook(hook) == 0  # ours: may be rewritten
    nb = tmp_path / "n.ipynb"
    nb.write_text(json.dumps({"cells": [{"cell_type": "code", "source": "1", "metadata": {},
                                          "outputs": [{"x": 1}], "execution_count": 3}],
                              "metadata": {}, "nbformat": 4, "nbformat_minor": 5}))
    assert strip_notebooks.main([str(nb)]) == 0
    assert json.loads(nb.read_text())["cells"][0]["outputs"] == []
    assert not list(tmp_path.glob(".*.tmp*"))
