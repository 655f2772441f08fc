"""Run modes (smoke, load, full) and the shipped checkpoints behind load mode."""

import json
import warnings

import numpy as np
import pytest

import iida_lite
import iida_lite.train.cached as cached
from iida_lite.course.checkpoints import MAX_TOTAL_BYTES, manifest, verify_checkpoints
from iida_lite.modes import run_mode
from iida_lite.train import TrainConfig, train_method
from iida_lite.train.cached import load_shipped, shipped_model_path
from tests.test_experiment import toy_split


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    for var in ("IIDA_MODE", "IIDA_SMOKE", "IIDA_CHECKPOINTS_BUILD", "IIDA_CHECKPOINTS_COMMAND"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("IIDA_CHECKPOINTS", str(tmp_path / "ship"))
    return tmp_path


@pytest.mark.parametrize("env,mode", [({}, "load"), ({"IIDA_SMOKE": "1"}, "smoke"),
                                      ({"IIDA_SMOKE": "0"}, "full"),
                                      ({"IIDA_MODE": "Full"}, "full"),
                                      ({"IIDA_MODE": "smoke", "IIDA_SMOKE": "yes"}, "smoke")])
def test_mode_from_the_environment(clean_env, monkeypatch, env, mode):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert run_mode() == mode
    cfg = iida_lite.notebook_setup(verbose=False)
    assert cfg.mode == mode and cfg.smoke is (mode == "smoke") and cfg.load is (mode == "load")
    # load falls back to the full value unless given
    assert cfg.pick(smoke=1, full=2) == (1 if mode == "smoke" else 2)
    assert cfg.pick(smoke=1, full=2, load=3) == {"smoke": 1, "load": 3, "full": 2}[mode]


@pytest.mark.parametrize("env,match", [({"IIDA_MODE": "fast"}, "IIDA_MODE='fast'"),
                                       ({"IIDA_MODE": "load", "IIDA_SMOKE": "1"}, "disagree"),
                                       ({"IIDA_SMOKE": ""}, "IIDA_SMOKE=1")])
def test_bad_modes_are_clear_errors(clean_env, monkeypatch, env, match):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    with pytest.raises(ValueError, match=match):
        iida_lite.notebook_setup(verbose=False)


@pytest.fixture
def toy():
    return {"train": toy_split(20, 12, 0, "train"), "val": toy_split(6, 12, 1, "val")}


def test_load_mode_ships_then_loads_without_training(clean_env, monkeypatch, toy):
    cfg = TrainConfig(steps=60, eval_every=30, n_context=4, device="cpu")
    monkeypatch.setenv("IIDA_MODE", "load")
    with pytest.warns(UserWarning, match="no shipped checkpoint"):
        first = train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    ship = clean_env / "ship"
    assert not list(ship.glob("*.pt"))  # nothing ships without IIDA_CHECKPOINTS_BUILD
    monkeypatch.setenv("IIDA_CHECKPOINTS_STRICT", "1")  # a release check: a miss is an error
    with pytest.raises(FileNotFoundError, match="no shipped checkpoint"):
        train_method("iida-mean", toy["train"], toy["val"], cfg, seed=1)
    monkeypatch.delenv("IIDA_CHECKPOINTS_STRICT")

    monkeypatch.setenv("IIDA_CHECKPOINTS_BUILD", "1")
    monkeypatch.setenv("IIDA_CHECKPOINTS_COMMAND", "python -m iida_lite checkpoints build x")
    built = train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)  # from the cache
    path = shipped_model_path("iida-mean", toy["train"], toy["val"], cfg, 0)
    assert path.is_file() and built.best_val_mse == first.best_val_mse
    entry = manifest(ship)["models"][path.name]
    assert entry["command"] == "python -m iida_lite checkpoints build x"
    assert entry["precision"] in ("float16", "float32") and entry["steps"] == 60
    if entry["precision"] == "float16":  # float16 only where it moves validation MSE <= 0.1%
        assert abs(entry["val_mse_float16"] / entry["val_mse_float32"] - 1) <= 1e-3
    assert verify_checkpoints(ship) == []
    # found by its recipe, without the training data; another recipe is a clear error
    by_recipe = load_shipped("iida-mean", "toy", cfg, seed=0)
    assert by_recipe.best_val_mse == first.best_val_mse
    with pytest.raises(FileNotFoundError, match="no shipped checkpoint of iida-mean on toy"):
        load_shipped("iida-mean", "toy", cfg.replace(steps=61), seed=0)
    with pytest.raises(FileNotFoundError):
        load_shipped("iida-mean", "push_box", cfg, seed=0)

    # load mode with the cache gone: the shipped file is read, nothing trains
    monkeypatch.delenv("IIDA_CHECKPOINTS_BUILD")
    monkeypatch.setenv("IIDA_CACHE", str(clean_env / "empty-cache"))

    def no_training(*args, **kwargs):
        raise AssertionError("load mode trained a model that was shipped")

    monkeypatch.setattr(cached, "fit", no_training)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    a = next(iter(first.model.parameters())).detach().numpy()
    b = next(iter(loaded.model.parameters())).detach().numpy()
    assert np.allclose(a, b, atol=2e-3 * np.abs(a).max())
    # smoke and full modes never read shipped checkpoints
    monkeypatch.setenv("IIDA_MODE", "full")
    with pytest.raises(AssertionError, match="shipped"):
        train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)


def test_verify_finds_tampered_missing_and_unlisted_files(clean_env, monkeypatch, toy):
    cfg = TrainConfig(steps=20, eval_every=10, n_context=4, device="cpu")
    monkeypatch.setenv("IIDA_MODE", "load")
    monkeypatch.setenv("IIDA_CHECKPOINTS_BUILD", "1")
    train_method("dr", toy["train"], toy["val"], cfg, seed=0)
    train_method("dr", toy["train"], toy["val"], cfg, seed=1)
    ship = clean_env / "ship"
    first, second = sorted(ship.glob("*.pt"))
    data = bytearray(first.read_bytes())
    data[-5] ^= 0xFF
    first.write_bytes(bytes(data))
    second.unlink()
    (ship / "stray.pt").write_bytes(b"x")
    problems = "\n".join(verify_checkpoints(ship))
    assert "sha256 or size differs" in problems and "missing" in problems
    assert "stray.pt: not in the manifest" in problems


def test_the_shipped_checkpoints_match_their_manifest_and_budget():
    """Every file in data/checkpoints is listed, matches its digest and loads; 25 MiB in all."""
    from iida_lite.paths import DATA_DIR

    folder = DATA_DIR / "checkpoints"
    assert verify_checkpoints(folder) == []
    doc = manifest(folder)
    assert sum(e["bytes"] for e in doc["models"].values()) <= MAX_TOTAL_BYTES
    for entry in doc["models"].values():
        assert entry["command"].startswith("python -m iida_lite checkpoints build ")
        assert entry["seed"] == 0
    if (folder / "manifest.json").exists():
        assert json.loads((folder / "manifest.json").read_text())["versions"]["torch"]


def test_the_command_line_and_benchmarks_default_to_full_mode(clean_env, monkeypatch):
    """Experiments train what they are asked; only a reader's notebooks default to load."""
    import os

    from iida_lite.modes import default_to_full

    try:
        default_to_full()  # writes os.environ itself: undone below, never leaked to other tests
        assert run_mode() == "full"
        del os.environ["IIDA_MODE"]
        monkeypatch.setenv("IIDA_SMOKE", "1")
        default_to_full()
        assert run_mode() == "smoke"  # a mode set in the environment is kept
    finally:
        os.environ.pop("IIDA_MODE", None)


def test_the_readme_states_the_shipped_set_as_the_manifest_has_it():
    """The README's count and size of the shipped checkpoints come from the manifest."""
    import re

    from iida_lite.paths import DATA_DIR, REPO_DIR

    text = " ".join((REPO_DIR / "README.md").read_text().split())
    found = re.search(r"The shipped set is (\d+) checkpoints, ([\d.]+) MiB", text)
    assert found, "the README no longer states the shipped set's count and size"
    models = manifest(DATA_DIR / "checkpoints")["models"]
    assert int(found.group(1)) == len(models)
    assert float(found.group(2)) == round(sum(e["bytes"] for e in models.values()) / 2**20, 1)
