"""Probes of issue #31, item 1: every file is checked against what it claims to be.

Datasets in the data cache, models in the model cache, shipped checkpoints and results files
copied over another's name (or edited by hand) are refused or rebuilt, never taken for what
was asked; bad dataset arguments are clear errors naming the argument. Each test is one probe
case; all are fast (toy data, a few-step models, a 24-transition simulation).
"""

import json
import shutil
import warnings

import numpy as np
import pytest

import iida_lite.train.cached as cached
from iida_lite.course.checkpoints import verify_checkpoints
from iida_lite.data import ContextDataset, ContextSampling, DatasetConfig, build_datasets
from iida_lite.data.context import DatasetMismatchError, load_or_build
from iida_lite.data.single_step import simulate_split
from iida_lite.experiments.results import (
    ResultsFileError,
    load_results,
    record_run,
    render_table,
    shipped_files,
)
from iida_lite.paths import DATA_DIR
from iida_lite.train import TrainConfig, train_method
from iida_lite.train.cached import cached_model_path, load_shipped
from iida_lite.train.checkpoints import save_model
from tests.test_experiment import toy_split

# ---------------------------------------------------------------- 1. cached datasets

#: A tiny single-step configuration: 24 + 12 slides, simulated in well under a second.
TINY = DatasetConfig("slide_puck", (("train", 6, 4), ("val", 3, 4)), 0)


@pytest.fixture
def cache(monkeypatch, tmp_path):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    for var in ("IIDA_MODE", "IIDA_SMOKE", "IIDA_CHECKPOINTS_BUILD", "IIDA_CHECKPOINTS_STRICT"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("IIDA_CHECKPOINTS", str(tmp_path / "ship"))  # nothing shipped
    return tmp_path / "cache"


def _split_files(cache):
    files = sorted((cache / "datasets").glob("*.npz"))
    train = next(f for f in files if "-train-" in f.name)
    val = next(f for f in files if "-val-" in f.name)
    return train, val


def test_a_val_split_copied_over_the_train_file_is_rebuilt_not_loaded_as_train(cache):
    first = build_datasets(TINY, progress=False)
    train_file, val_file = _split_files(cache)
    assert ContextDataset.load(train_file).meta["recipe"] == TINY.recipe("train")  # recorded
    shutil.copy(val_file, train_file)
    with pytest.warns(UserWarning, match=r"holds slide_puck/val .* not the dataset asked for "
                                         r".*slide_puck/train.*differs in \['n_envs', 'split'\]"):
        again = build_datasets(TINY, progress=False)
    assert again["train"].n_transitions == 24 and again["train"].meta["split"] == "train"
    assert again["train"].content_hash() == first["train"].content_hash()
    with warnings.catch_warnings():  # the rebuilt file is the training split again
        warnings.simplefilter("error")
        assert build_datasets(TINY, progress=False)["train"].n_transitions == 24


def test_load_with_a_recipe_refuses_a_file_of_another_dataset(cache):
    build_datasets(TINY, progress=False)
    _, val_file = _split_files(cache)
    with pytest.raises(DatasetMismatchError, match=r"slide_puck/val \(seed 0\), not the "
                                                   r"dataset asked for .*'split'"):
        ContextDataset.load(val_file, TINY.recipe("train"))
    other_seed = TINY.with_seed(3).recipe("val")
    with pytest.raises(DatasetMismatchError, match=r"differs in \['seed'\]"):
        ContextDataset.load(val_file, other_seed)
    assert ContextDataset.load(val_file, TINY.recipe("val")).recipe == TINY.recipe("val")


def test_a_cache_file_without_a_recipe_is_judged_by_family_split_seed_and_config(cache,
                                                                                 tmp_path):
    """Files written before datasets recorded their recipe: kept when their recorded identity
    is the one asked for, rebuilt with a warning when it is another split's."""
    val = simulate_split(TINY, "val", 3, 4)
    assert "recipe" not in val.meta
    path = tmp_path / "old.npz"
    val.save(path)
    identity = {"family": "slide_puck", "split": "val", "seed": 0,
                "config": json.loads(json.dumps(val.meta["config"]))}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kept = load_or_build(path, lambda: pytest.fail("rebuilt a valid old file"), True, "val",
                             TINY.recipe("val"), identity)
    assert kept.recipe == TINY.recipe("val") and kept.n_transitions == 12
    train = simulate_split(TINY, "train", 6, 4)
    with pytest.warns(UserWarning, match=r"its \['split'\] differ .*'val'.*'train'"):
        built = load_or_build(path, lambda: train, True, "train", TINY.recipe("train"),
                              {**identity, "split": "train"})
    assert built.n_transitions == 24
    assert ContextDataset.load(path).meta["recipe"] == TINY.recipe("train")  # saved with it
    with pytest.raises(DatasetMismatchError, match="records no recipe"):
        val.save(path)
        ContextDataset.load(path, TINY.recipe("val"))


# ---------------------------------------------------------------- 2. the model cache

CFG = TrainConfig(steps=20, eval_every=10, n_context=4, device="cpu")


@pytest.fixture
def toy():
    return {"train": toy_split(8, 10, 0, "train"), "val": toy_split(4, 10, 1, "val")}


def _quiet_train(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="load mode: no shipped checkpoint")
        return train_method(*args, **kwargs)


@pytest.mark.parametrize("other,asked,match", [
    (("dr", 0, {}), ("iida-mean", 0, {}), "method: file 'dr', asked 'iida-mean'"),
    (("iida-mean", 1, {}), ("iida-mean", 0, {}), "seed: file 1, asked 0"),
    (("iida-mean", 0, {"latent_dim": 4}), ("iida-mean", 0, {}),
     r"overrides: file \{'latent_dim': 4\}, asked \{\}"),
])
def test_a_checkpoint_of_another_model_at_a_cache_path_is_not_a_hit(cache, toy, other, asked,
                                                                    match):
    method, seed, overrides = other
    _quiet_train(method, toy["train"], toy["val"], CFG, seed=seed, overrides=overrides)
    src = cached_model_path(method, toy["train"], toy["val"], CFG, seed, overrides)
    dst = cached_model_path(asked[0], toy["train"], toy["val"], CFG, asked[1], asked[2])
    shutil.copy(src, dst)
    with pytest.warns(UserWarning, match=r"cached model .* is not the model asked for "
                                         rf"\(.*{match}.*\); training again"):
        got = _quiet_train(asked[0], toy["train"], toy["val"], CFG, seed=asked[1],
                           overrides=asked[2])
    assert got.model.spec["name"] == asked[0] and got.model.spec["seed"] == asked[1]
    assert got.model.spec["overrides"] == asked[2]
    with warnings.catch_warnings():  # retrained and saved over the wrong file: a hit now
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message="load mode: no shipped checkpoint")
        monkey = pytest.MonkeyPatch()
        monkey.setattr(cached, "fit", lambda *a, **k: pytest.fail("trained a cached model"))
        try:
            again = train_method(asked[0], toy["train"], toy["val"], CFG, seed=asked[1],
                                 overrides=asked[2])
        finally:
            monkey.undo()
    assert again.best_val_mse == got.best_val_mse


def test_a_checkpoint_of_other_training_settings_or_data_is_not_a_hit(cache, toy):
    longer = CFG.replace(steps=30)
    _quiet_train("dr", toy["train"], toy["val"], longer, seed=0)
    shutil.copy(cached_model_path("dr", toy["train"], toy["val"], longer, 0),
                cached_model_path("dr", toy["train"], toy["val"], CFG, 0))
    with pytest.warns(UserWarning, match=r"not the model asked for \(config: .*'steps': 30"):
        _quiet_train("dr", toy["train"], toy["val"], CFG, seed=0)
    other = toy_split(8, 10, 5, "train")
    _quiet_train("dr", other, toy["val"], CFG, seed=0)
    shutil.copy(cached_model_path("dr", other, toy["val"], CFG, 0),
                cached_model_path("dr", toy["train"], toy["val"], CFG, 0))
    with pytest.warns(UserWarning, match=r"not the model asked for \(data: "):
        _quiet_train("dr", toy["train"], toy["val"], CFG, seed=0)


def test_an_old_cache_file_without_its_record_is_judged_by_spec_and_config(cache, toy):
    """Checkpoints cached before they stored ``extra["cache"]``: the method, seed, overrides
    and training settings they do store decide."""
    dr = _quiet_train("dr", toy["train"], toy["val"], CFG, seed=0)
    path = cached_model_path("dr", toy["train"], toy["val"], CFG, 0)
    save_model(dr.model, path, extra=dr.extra())  # as written before the record existed
    monkey = pytest.MonkeyPatch()
    monkey.setattr(cached, "fit", lambda *a, **k: pytest.fail("trained a cached model"))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.filterwarnings("ignore", message="load mode: no shipped checkpoint")
            assert train_method("dr", toy["train"], toy["val"], CFG, seed=0).best_val_mse == (
                dr.best_val_mse)
    finally:
        monkey.undo()
    shutil.copy(path, cached_model_path("iida-mean", toy["train"], toy["val"], CFG, 0))
    with pytest.warns(UserWarning, match=r"not the model asked for \(method: file 'dr', "
                                         r"asked 'iida-mean'"):
        _quiet_train("iida-mean", toy["train"], toy["val"], CFG, seed=0)


# ---------------------------------------------------------------- 3. shipped checkpoints

def _shipped_entry(family, method):
    doc = json.loads((DATA_DIR / "checkpoints" / "manifest.json").read_text())
    return next((name, e) for name, e in sorted(doc["models"].items())
                if e["family"] == family and e["method"] == method)


def _config_of(entry):
    fields = dict(entry["config"])
    fields["sampling"] = ContextSampling(**fields["sampling"])
    return TrainConfig(**fields)


def test_a_shipped_checkpoint_copied_over_another_is_refused(monkeypatch, tmp_path):
    ship = tmp_path / "ship"
    ship.mkdir()
    dr_name, dr = _shipped_entry("slide_puck", "dr")
    ex_name, ex = _shipped_entry("slide_puck", "explicit")
    shutil.copy(DATA_DIR / "checkpoints" / "manifest.json", ship / "manifest.json")
    shutil.copy(DATA_DIR / "checkpoints" / dr_name, ship / ex_name)  # dr under explicit's name
    monkeypatch.setenv("IIDA_CHECKPOINTS", str(ship))
    with pytest.raises(cached.ShippedCheckpointError,
                       match=f"{ex_name}: its sha256 or size differs from the manifest"):
        load_shipped("explicit", "slide_puck", _config_of(ex), seed=ex["seed"])


def test_verify_checkpoints_reports_a_folder_that_does_not_exist(monkeypatch, tmp_path):
    missing = tmp_path / "nonexistent"
    monkeypatch.setenv("IIDA_CHECKPOINTS", str(missing))
    problems = verify_checkpoints()
    assert len(problems) == 1 and "no such folder" in problems[0] and str(missing) in problems[0]


# ---------------------------------------------------------------- 4., 5. results files

RESULTS = [p for p in shipped_files("*.json") + sorted((DATA_DIR / "results" / "v1").glob("*.json"))
           if json.loads(p.read_text()).get("format") == "iida-lite-results"]


@pytest.mark.parametrize("path", RESULTS, ids=lambda p: p.relative_to(DATA_DIR).as_posix())
def test_every_shipped_results_file_still_loads_and_renders(path):
    res = load_results(path)
    assert res["runs"] and render_table(res)


def _base_file(tmp_path, change_run=None, change_config=None, change=None):
    """A small valid results file (2 methods x 2 seeds), with one field changed."""
    runs = [{"method": m, "seed": s, "test_mse": v * (1 + s), "best_val_mse": v,
             "best_step": 10, "steps_done": 20, "wall_time_s": 1.0, "metrics": {}}
            for m, v in (("dr", 4e-4), ("iida-mean", 1e-4)) for s in (0, 1)]
    res = {"format": "iida-lite-results", "version": 2, "command": "test",
           "config": {"task": "slide_puck", "scale": "cpu", "methods": ["dr", "iida-mean"],
                      "seeds": [0, 1], "n_context": None, "steps": None, "device": "cpu",
                      "overrides": [], "edits": "mjspec", "select_on": None, "variant": ""},
           "runs": runs, "data": {}}
    if change_run:
        runs[1].update(change_run)
    if change_config:
        res["config"].update(change_config)
    if change:
        res.update(change)
    path = tmp_path / "table1-slide_puck.json"
    path.write_text(json.dumps(res))
    return path, res


def test_a_valid_results_file_loads(tmp_path):
    path, _ = _base_file(tmp_path)
    assert "slide_puck" in render_table(load_results(path))


def test_string_seeds_are_refused_so_a_resume_cannot_duplicate_runs(tmp_path):
    path, res = _base_file(tmp_path)
    for r in res["runs"]:
        r["seed"] = str(r["seed"])
    path.write_text(json.dumps(res))
    before = path.read_text()
    with pytest.raises(ResultsFileError, match=r"table1-slide_puck.json: run 0 \('dr', seed "
                                               r"'0'\): field 'seed' is '0' \(str\); allowed: "
                                               r"an int >= 0"):
        load_results(path)
    # the writer of a resumed experiment re-reads the file: it refuses too, and writes nothing
    with pytest.raises(ResultsFileError, match="field 'seed' is '0'"):
        record_run(path, res["config"], {"method": "dr", "seed": 0, "test_mse": 1e-4})
    assert path.read_text() == before


@pytest.mark.parametrize("change,match", [
    ({"test_mse": float("nan")}, r"run 1 \('dr', seed 1\): field 'test_mse' is nan"),
    ({"test_mse": float("inf")}, r"field 'test_mse' is inf; allowed: a finite number >= 0"),
    ({"test_mse": -1e-4}, r"field 'test_mse' is -0.0001; allowed: a finite number >= 0"),
    ({"test_mse": None}, r"field 'test_mse' is None"),
    ({"test_mse": "1e-4"}, r"field 'test_mse' is '1e-4'"),
    ({"test_mse": True}, r"field 'test_mse' is True"),
    ({"metrics": [1, 2]}, r"field 'metrics' is \[1, 2\]; allowed: an object"),
    ({"metrics": {"test_mse_at_rest": float("nan")}}, r"field 'metrics.test_mse_at_rest' is nan"),
    ({"method": 3}, r"run 1 \(3, seed 1\): field 'method' is 3"),
    ({"seed": -1}, r"field 'seed' is -1 \(int\)"),
    ({"seed": 1.0}, r"field 'seed' is 1.0 \(float\)"),
    ({"best_step": "10"}, r"field 'best_step' is '10'; allowed: an int >= 0"),
    ({"wall_time_s": None}, r"field 'wall_time_s' is None"),
])
def test_a_bad_run_field_is_refused_on_read_naming_file_run_and_field(tmp_path, change, match):
    path, res = _base_file(tmp_path, change_run=change)
    with pytest.raises(ResultsFileError, match=f"table1-slide_puck.json: {match}"
                       if match.startswith("run") else match):
        load_results(path)
    with pytest.raises(ResultsFileError, match=match):  # and a dict built in memory
        render_table(res)


def test_a_run_missing_its_fields_or_recorded_twice_is_refused(tmp_path):
    path, res = _base_file(tmp_path)
    del res["runs"][2]["test_mse"]
    path.write_text(json.dumps(res))
    with pytest.raises(ResultsFileError, match="run 2 lacks method, seed or test_mse"):
        load_results(path)
    path, res = _base_file(tmp_path, change_run={"seed": 0})
    with pytest.raises(ResultsFileError, match=r"run \('dr', 0\) is recorded twice"):
        load_results(path)


@pytest.mark.parametrize("change,match", [
    ({"seeds": ["0", "1"]}, r"config field 'seeds' is \['0', '1'\]; allowed: a list of seeds"),
    ({"methods": "dr"}, r"config field 'methods' is 'dr'; allowed: a list of method names"),
    ({"task": 7}, r"config field 'task' is 7"),
    ({"steps": "10"}, r"config field 'steps' is '10'"),
    ({"n_context": 2.5}, r"config field 'n_context' is 2.5"),
])
def test_a_bad_config_field_is_refused_on_read(tmp_path, change, match):
    path, _ = _base_file(tmp_path, change_config=change)
    with pytest.raises(ResultsFileError, match=f"table1-slide_puck.json: {match}"):
        load_results(path)


@pytest.mark.parametrize("change,match", [
    ({"format": "iida-lite-table2"}, "is not an iida-lite results file"),
    ({"version": 3}, "has results version 3"),
    ({"version": "2"}, "has results version '2'"),
    ({"config": []}, "lacks a valid config and runs list"),
    ({"data": [1]}, r"field 'data' is \[1\]"),
])
def test_a_bad_format_version_or_data_is_refused_on_read(tmp_path, change, match):
    path, _ = _base_file(tmp_path, change=change)
    with pytest.raises(ValueError, match=match):
        load_results(path)


def test_record_run_refuses_a_bad_run_before_touching_the_file(tmp_path):
    path, res = _base_file(tmp_path)
    before = path.read_text()
    with pytest.raises(ResultsFileError, match=r"the run to record\): run 0 \('dr', seed 2\): "
                                               r"field 'test_mse' is nan"):
        record_run(path, res["config"], {"method": "dr", "seed": 2, "test_mse": float("nan")})
    assert path.read_text() == before


# ---------------------------------------------------------------- 6. status codes

def _arrays(m=80, ds=1, da=1):
    return (np.zeros((m, ds)), np.zeros((m, da)), np.zeros((m, ds)), np.repeat(np.arange(8),
                                                                              m // 8))


@pytest.mark.parametrize("status,match", [
    ([9] * 80, r"unknown codes \[9\] in 80 of 80 transitions"),
    ([0] * 79 + [256], r"unknown codes \[256\] in 1 of 80 transitions \(first at \[79\]\)"),
    ([-1] + [0] * 79, r"unknown codes \[-1\]"),
    ([0.5] * 80, "must hold integer codes"),
    ([0] * 79, r"has shape \(79,\) but the dataset has 80 transitions"),
])
def test_unknown_status_codes_are_refused(status, match):
    with pytest.raises(ValueError, match=match):
        ContextDataset.from_arrays(*_arrays(), status=status)
    # a dataset built directly (no from_arrays) refuses them when its statuses are read
    ds = ContextDataset(*(np.asarray(a) for a in _arrays()), meta={"status": status})
    with pytest.raises(ValueError, match=match):
        ds.status_counts()


def test_known_status_codes_are_counted():
    status = [0] * 70 + [1] * 5 + [2] * 3 + [3] * 2
    ds = ContextDataset.from_arrays(*_arrays(), status=status)
    assert ds.status_counts() == {"ok": 70, "not_stopped": 5, "off_table": 3, "start_overlap": 2}
    assert sum(ds.status_counts().values()) == ds.n_transitions


# ---------------------------------------------------------------- 7. read-only arrays

def _array_fields(ds):
    return [ds.states, ds.actions, ds.next_states, ds.env_ids, ds.params]


def test_the_arrays_of_a_built_or_loaded_dataset_are_read_only(cache, tmp_path):
    s, a, s2, ids = _arrays()
    ds = ContextDataset.from_arrays(s.astype(np.float32), a, s2, ids, params=np.ones((8, 1)),
                                    param_names=["k"], status=[0] * 80)
    path = ds.save(tmp_path / "d.npz")
    built = build_datasets(TINY, progress=False)["train"]
    for d in (ds, ContextDataset.load(path), built, built.subset_envs([1, 0]),
              built.with_recipe({"kind": "test"})):
        for arr in _array_fields(d) + [d.status]:
            assert not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            d.states[0, 0] = np.nan
        with pytest.raises(ValueError, match="read-only"):
            d.next_states[:] += 1
    s[0, 0] = 5.0  # the caller's own arrays stay writeable (the dataset holds views)
    assert s.flags.writeable


def test_sampling_and_training_on_read_only_arrays_warn_nothing(cache):
    data = {"train": toy_split(8, 10, 0, "train"), "val": toy_split(4, 10, 1, "val")}
    assert not data["train"].states.flags.writeable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message="load mode: no shipped checkpoint")
        batch = data["train"].sample_batch(4, 2, np.random.default_rng(0))
        assert batch.context.shape == (4, 2, 3)
        trained = train_method("iida-mean", data["train"], data["val"], CFG, seed=0,
                               cache=False)
    assert np.isfinite(trained.best_val_mse)


# ---------------------------------------------------------------- 8. bad arguments

@pytest.mark.parametrize("ds,da,match", [
    (0, 1, r"states must have at least one column .* got shape \(80, 0\)"),
    (1, 0, r"actions must have at least one column .* got shape \(80, 0\)"),
])
def test_zero_width_states_or_actions_are_refused(ds, da, match):
    with pytest.raises(ValueError, match=match):
        ContextDataset.from_arrays(*_arrays(ds=ds, da=da))
    with pytest.raises(ValueError, match=match):
        ContextDataset(*_arrays(ds=ds, da=da))


@pytest.mark.parametrize("arrays,match", [
    ((np.zeros(80), np.zeros((80, 1)), np.zeros((80, 1)), np.zeros(80, int)),
     r"states must have shape \(M, d\); got shape \(80,\)"),
    ((np.zeros((80, 1)), np.zeros((79, 1)), np.zeros((80, 1)), np.zeros(80, int)),
     "actions has 79 rows but states has 80"),
    ((np.zeros((80, 1)), np.zeros((80, 1)), np.zeros((80, 1)), np.zeros(80)),
     "env_ids must be a 1-D integer array"),
    ((np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1)), np.zeros(0, int)),
     "at least one transition; got 0 rows"),
    (([[0.0]] * 80, np.zeros((80, 1)), np.zeros((80, 1)), np.zeros(80, int)),
     "ContextDataset.states must be a numpy array; got list"),
    ((np.zeros((80, 1)), np.zeros((80, 1)), np.zeros((80, 1)), np.full(80, -1)),
     "env_ids must be >= 0"),
])
def test_a_directly_built_dataset_checks_its_shapes(arrays, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ContextDataset(*arrays)


@pytest.mark.parametrize("args,error,match", [
    ((4, 2, 0), TypeError, "rng must be a numpy.random.Generator .* got 0"),
    ((4, 2, None), TypeError, "rng must be a numpy.random.Generator .* got None"),
    ((0, 2, "rng"), ValueError, "batch_size must be a positive int; got 0"),
    ((4.0, 2, "rng"), ValueError, "batch_size must be a positive int; got 4.0"),
    ((4, -1, "rng"), ValueError, "n_context must be an int >= 0 .* got -1"),
    ((4, 2.5, "rng"), ValueError, "n_context must be an int >= 0 .* got 2.5"),
    ((4, (3, 1), "rng"), ValueError, r"n_context range must be \(low, high\) .* got \(3, 1\)"),
    ((4, 2, "rng", "cpu", "bad"), TypeError, "sampling must be a ContextSampling .* got 'bad'"),
])
def test_sample_batch_bad_arguments_name_the_argument(args, error, match):
    ds = toy_split(8, 10, 0, "train")
    args = tuple(np.random.default_rng(0) if a == "rng" else a for a in args)
    with pytest.raises(error, match=match):
        ds.sample_batch(*args)


def test_context_indices_and_make_batch_check_rng_and_sampling():
    ds = toy_split(8, 10, 0, "train")
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        ds.make_batch(np.arange(3), 2, 7)
    with pytest.raises(TypeError, match="sampling must be a ContextSampling"):
        ds.context_indices(np.arange(3), 2, np.random.default_rng(0), sampling=True)
    with pytest.raises(TypeError, match="sampling must be a ContextSampling"):
        next(ds.iter_index_batches(4, 2, 0, sampling="original"))


def test_a_pickled_dataset_stays_read_only_and_evaluation_needs_a_seed():
    """A dataset sent to a worker process (pickled) keeps read-only arrays, and
    ``iter_batches`` refuses ``seed=None`` (its draws could not be repeated)."""
    import pickle

    from iida_lite.data.context import ContextDataset

    rng = np.random.default_rng(0)
    s, a = rng.normal(size=(12, 2)), rng.normal(size=(12, 2))
    data = ContextDataset.from_arrays(s, a, s + a, np.repeat(np.arange(3), 4))
    back = pickle.loads(pickle.dumps(data))
    for name in ("states", "actions", "next_states", "env_ids"):
        assert not getattr(back, name).flags.writeable, name
    np.testing.assert_array_equal(back.states, data.states)
    with pytest.raises(ValueError, match="seed must be an int"):
        next(data.iter_batches(4, 2, seed=None))
