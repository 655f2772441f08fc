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
    for var in ("IIDA_MODE", "IIDA_SMOKE", "IIDA_CHECKPOINTS_BUILD", "IIDA_CHECKPOINTS_COMMAND",
                "IIDA_CHECKPOINTS_STRICT"):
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


def test_the_docs_state_the_shipped_set_as_the_manifest_has_it():
    """The modes page's count and size of the shipped checkpoints come from the manifest."""
    import re

    from iida_lite.paths import DATA_DIR, REPO_DIR

    text = " ".join((REPO_DIR / "docs" / "modes.md").read_text().split())
    found = re.search(r"The shipped set is (\d+) checkpoints, ([\d.]+) MiB", text)
    assert found, "docs/modes.md no longer states the shipped set's count and size"
    models = manifest(DATA_DIR / "checkpoints")["models"]
    assert int(found.group(1)) == len(models)
    assert float(found.group(2)) == round(sum(e["bytes"] for e in models.values()) / 2**20, 1)


# ------------------------------------------------------------ recipes and recorded numbers
def _with_recipes(data):
    return {split: d.with_recipe({"kind": "toy", "split": split, "seed": d.meta["seed"]})
            for split, d in data.items()}


def _moved(data, shift):
    """The same recipe, its next states moved by ``shift`` (another simulator build)."""
    return data.with_recipe(data.recipe).__class__.from_arrays(
        data.states, data.actions, data.next_states + shift, data.env_ids, params=data.params,
        param_names=data.param_names, **data.meta)


def _ship(clean_env, monkeypatch, toy, cfg, seed=0):
    monkeypatch.setenv("IIDA_MODE", "load")
    monkeypatch.setenv("IIDA_CHECKPOINTS_BUILD", "1")
    monkeypatch.setenv("IIDA_CHECKPOINTS_COMMAND", "python -m iida_lite checkpoints build x")
    trained = train_method("iida-mean", toy["train"], toy["val"], cfg, seed=seed)
    monkeypatch.delenv("IIDA_CHECKPOINTS_BUILD")
    monkeypatch.setenv("IIDA_CACHE", str(clean_env / f"empty-cache-{seed}"))
    return trained


def test_a_shipped_model_is_found_by_its_recipe_whatever_the_last_bits(clean_env, monkeypatch,
                                                                         toy):
    """Load mode finds a shipped model by what made its data, not by their bytes: data of the
    same recipe whose next states moved by 1e-6 (another MuJoCo build) load it without
    training; data that moved in substance are named, not shown as if the model fitted them."""
    toy = _with_recipes(toy)
    cfg = TrainConfig(steps=60, eval_every=30, n_context=4, device="cpu")
    shipped = _ship(clean_env, monkeypatch, toy, cfg)
    monkeypatch.setenv("IIDA_CHECKPOINTS_STRICT", "1")

    def no_training(*args, **kwargs):
        raise AssertionError("load mode trained a model that was shipped")

    real_fit = cached.fit
    monkeypatch.setattr(cached, "fit", no_training)
    near = {"train": _moved(toy["train"], 1e-6), "val": _moved(toy["val"], 1e-6)}
    assert near["val"].content_hash() != toy["val"].content_hash()
    assert near["val"].recipe == toy["val"].recipe
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = train_method("iida-mean", near["train"], near["val"], cfg, seed=0)
    assert loaded.best_val_mse == shipped.best_val_mse
    far = {"train": toy["train"], "val": _moved(toy["val"], 0.5)}
    with pytest.raises(cached.ShippedCheckpointError, match="MuJoCo .* this is MuJoCo"):
        train_method("iida-mean", far["train"], far["val"], cfg, seed=0)
    # without strict mode the reader is told, and the model is trained on their data
    monkeypatch.delenv("IIDA_CHECKPOINTS_STRICT")
    monkeypatch.setattr(cached, "fit", real_fit)
    with pytest.warns(UserWarning, match="validation MSE"):
        train_method("iida-mean", far["train"], far["val"], cfg, seed=0)
    # another recipe (another data seed, say) finds nothing
    other = {s: d.with_recipe({**d.recipe, "seed": 7}) for s, d in toy.items()}
    monkeypatch.setenv("IIDA_CHECKPOINTS_STRICT", "1")
    with pytest.raises(FileNotFoundError, match="no shipped checkpoint"):
        train_method("iida-mean", other["train"], other["val"], cfg, seed=0)


def test_an_edited_recorded_number_or_evaluation_set_is_refused(clean_env, monkeypatch, toy):
    """The manifest's MSE on the shipped evaluation set is re-measured on every load: an
    edited number, or an edited evaluation set, fails ``verify`` and strict load mode."""
    toy = _with_recipes(toy)
    cfg = TrainConfig(steps=40, eval_every=20, n_context=4, device="cpu")
    _ship(clean_env, monkeypatch, toy, cfg)
    ship = clean_env / "ship"
    assert verify_checkpoints(ship) == []
    doc = json.loads((ship / "manifest.json").read_text())
    (name, entry), = doc["models"].items()
    assert entry["recipe"]["data"]["val"] == toy["val"].recipe
    assert entry["eval"]["transitions"] == toy["val"].n_transitions  # small: the whole split
    entry["eval"]["mse"] *= 1.001
    (ship / "manifest.json").write_text(json.dumps(doc))
    assert "manifest records" in "\n".join(verify_checkpoints(ship))
    monkeypatch.setenv("IIDA_CHECKPOINTS_STRICT", "1")
    with pytest.raises(cached.ShippedCheckpointError, match="evaluation set .* manifest records"):
        train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    with pytest.raises(cached.ShippedCheckpointError, match="manifest records"):
        load_shipped("iida-mean", "toy", cfg, seed=0)
    entry["eval"]["mse"] /= 1.001
    (ship / "manifest.json").write_text(json.dumps(doc))
    assert verify_checkpoints(ship) == []
    eval_file = ship / entry["eval"]["file"]
    eval_file.write_bytes(eval_file.read_bytes() + b"\0")
    assert "evaluation set" in "\n".join(verify_checkpoints(ship))
    eval_file.unlink()
    assert "missing" in "\n".join(verify_checkpoints(ship))
    assert verify_checkpoints(clean_env / "nonexistent") != []  # never "all good" on nothing


def test_recipes_name_what_made_the_data(monkeypatch, tmp_path):
    """A split's recipe is the same whether it is built alone or with the others, differs with
    the seed, the size and the task's simulation version, and a subset carries none."""
    from iida_lite.data import DatasetConfig, build_datasets
    from iida_lite.envs import get_task

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    cfg = DatasetConfig("slide_puck", (("train", 4, 3), ("val", 3, 3), ("test", 3, 3)), seed=0)
    alone = DatasetConfig("slide_puck", (("test", 3, 3),), seed=0)
    both = build_datasets(cfg, progress=False)
    assert build_datasets(alone, progress=False)["test"].recipe == both["test"].recipe
    assert cfg.recipe("test") == both["test"].recipe
    assert cfg.recipe("test") != cfg.with_seed(1).recipe("test")
    wider = DatasetConfig("slide_puck", (("test", 4, 3),), seed=0)
    assert wider.recipe("test") != alone.recipe("test")
    assert "content" in both["test"].subset_envs([0, 1]).recipe  # not its parent's recipe
    task = get_task("slide_puck")
    before = cfg.recipe("test")
    monkeypatch.setattr(type(task), "version", 99)
    assert cfg.recipe("test")["task_version"] == 99 and cfg.recipe("test") != before
    monkeypatch.undo()
    import dataclasses as dc  # a changed parameter range changes the space's digest

    first = task.space.params[0]
    wide = dc.replace(task.space, params=(dc.replace(first, high=2 * first.high),
                                          *task.space.params[1:]))
    assert wide.digest() != task.space.digest()
    monkeypatch.setattr(type(task), "space", wide)
    assert cfg.recipe("test") != before


def test_multi_step_and_robot_recipes_name_what_made_the_data(tmp_path):
    """A body's recipe follows its seed, paths, environments and behaviour policy file; the
    robot's follows the log's bytes and the selection of splits."""
    from iida_lite.data import MultiStepConfig
    from iida_lite.data import multi_step as ms
    from iida_lite.robot.dataset import ROBOT_LOG, log_to_dataset

    cfg = MultiStepConfig.cpu("hopper")
    assert cfg.recipe("val") != cfg.with_seed(1).recipe("val")
    assert cfg.recipe("val") != cfg.recipe("test")
    assert cfg.recipe("val") != MultiStepConfig.smoke("hopper").recipe("val")
    assert cfg.recipe("val")["policy_sha256"] == __import__("hashlib").sha256(
        ms.policy_path("hopper").read_bytes()).hexdigest()
    val = log_to_dataset(ROBOT_LOG, splits=["val"])
    copy = tmp_path / "log.jsonl"
    copy.write_bytes(ROBOT_LOG.read_bytes())
    assert log_to_dataset(copy, splits=["val"]).recipe == val.recipe  # where it lies: no matter
    copy.write_bytes(ROBOT_LOG.read_bytes() + b'{"type": "resume", "time": "", "command": ""}\n')
    assert log_to_dataset(copy, splits=["val"]).recipe != val.recipe
    assert log_to_dataset(ROBOT_LOG, splits=["test"]).recipe != val.recipe


def test_a_manifest_that_cannot_be_read_is_named_not_a_crash(clean_env, monkeypatch, toy):
    """A damaged manifest: strict load mode names it, plain load mode warns and trains."""
    toy = _with_recipes(toy)
    cfg = TrainConfig(steps=20, eval_every=10, n_context=4, device="cpu")
    _ship(clean_env, monkeypatch, toy, cfg)
    (clean_env / "ship" / "manifest.json").write_text('{"format": "something else"}')
    monkeypatch.setenv("IIDA_CHECKPOINTS_STRICT", "1")
    with pytest.raises(cached.ShippedCheckpointError, match="manifest cannot be read"):
        train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    monkeypatch.delenv("IIDA_CHECKPOINTS_STRICT")
    with pytest.warns(UserWarning, match="manifest cannot be read"):
        train_method("iida-mean", toy["train"], toy["val"], cfg, seed=0)
    doc = {"format": "iida-lite-checkpoints", "models": {}}
    (clean_env / "ship" / "manifest.json").write_text(json.dumps(doc))
    assert "nothing" not in " ".join(verify_checkpoints(clean_env / "ship"))
    assert any("not in the manifest" in p for p in verify_checkpoints(clean_env / "ship"))


def test_evaluation_sets_are_compact_and_replay_with_the_simulator(monkeypatch, tmp_path):
    """An evaluation set keeps at most 1024 transitions; simulated again with the installed
    MuJoCo its next states move only by float32 rounding, and a changed environment moves
    them far (how a simulator that differs in substance is found)."""
    from iida_lite.data import DatasetConfig, MultiStepConfig, build_datasets, build_multistep
    from iida_lite.data.resimulate import can_resimulate, resimulate
    from iida_lite.train.cached import EVAL_MAX_TRANSITIONS, evaluation_set

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    puck = build_datasets(DatasetConfig("slide_puck", (("val", 6, 4),), seed=0),
                          progress=False)["val"]
    body = build_multistep(MultiStepConfig("hopper", (("val", 2),), envs_per_split=3,
                                           max_steps=700), progress=False)["val"]
    assert body.n_transitions > EVAL_MAX_TRANSITIONS
    for data, close in ((puck, 1e-6), (body, 1e-4)):
        ev = evaluation_set(data)
        assert ev.n_transitions <= EVAL_MAX_TRANSITIONS and can_resimulate(ev)
        assert ev.recipe["of"] == data.recipe
        replay = resimulate(ev)
        assert replay.max_abs_diff < close, replay.max_abs_diff
        params = ev.params.copy()
        params[:, 0] *= 1.5  # another environment than the one the data came from
        changed = ev.__class__(ev.states, ev.actions, ev.next_states, ev.env_ids, params,
                               ev.param_names, dict(ev.meta))
        assert resimulate(changed).max_abs_diff > 100 * max(replay.max_abs_diff, 1e-7)
    assert evaluation_set(puck).n_transitions == puck.n_transitions  # small: all of it
    rows = np.bincount(evaluation_set(body).env_ids)
    assert rows.min() == rows.max()  # the same rows of every environment
