"""The experiments' settings: one table of scales x tasks, one merge (``scales.resolve``)."""

from __future__ import annotations

import json

import pytest

from iida_lite.envs.registry import ALL_TASKS
from iida_lite.experiments import scales
from iida_lite.experiments.scales import SCALE_TABLE, SCALES, ExperimentConfig, resolve
from tests.resolved_configs import GOLDEN, resolved


def test_every_resolved_setting_is_what_it_was_before_the_tables_became_one():
    """324 (scale, task, method, steps) settings, recorded before the refactor."""
    gold = json.loads(GOLDEN.read_text())
    now = resolved()
    assert len(now) == len(gold) == len(SCALES) * len(ALL_TASKS) * 3 * 6
    diffs = [(a["scale"], a["task"], a["method"], a["steps"]) for a, b in
             zip(now, gold, strict=True) if a != b]
    assert not diffs, f"settings that resolve differently now: {diffs[:5]}"


def test_the_table_covers_every_scale_and_task_and_refuses_others():
    assert set(SCALE_TABLE) == {(s, t) for s in SCALES for t in ALL_TASKS}
    with pytest.raises(ValueError, match="scale"):
        resolve("huge", "slide_puck", "dr")
    with pytest.raises(ValueError, match="task"):
        resolve("cpu", "walker", "dr")


def test_steps_override_all_but_a_methods_own_budget_and_move_the_decay():
    train, model = resolve("cpu", "slide_puck", "dr", steps=4000)
    assert train["steps"] == 4000 and train["lr_decay_step"] == 2000 and model == {}
    train, model = resolve("cpu", "slide_puck", "imaml", steps=4000)
    assert train["steps"] == 1000 and model == {"hidden": (128, 128)}  # its own budget
    train, _ = resolve("paper", "slide_puck", "imaml", steps=4000)
    assert train["steps"] == 4000 and train["batch_size"] == 16 and train["lr"] == 2.5e-3
    exp = ExperimentConfig(task="hopper", scale="cpu", device="cpu")
    assert exp.context_size == SCALE_TABLE[("cpu", "hopper")].n_context == 32
    assert scales.scale_of("paper", "hopper").train["steps"] == exp.train_config(
        "dr", 0).steps * 10


# ---------------------------------------------------------------------- the run settings
def test_every_study_passes_its_run_settings_down_to_train_method():
    """The run mode is decided once (the command line, ``notebook_setup``) and passed down:
    every ``train_method`` call of the experiments room names ``run=``."""
    import ast
    from pathlib import Path

    missing = []
    for path in sorted((Path(scales.__file__).parent).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "train_method":
                if not any(k.arg == "run" for k in node.keywords):
                    missing.append(f"{path.name}:{node.lineno}")
    assert not missing, f"train_method calls without run=: {missing}"


def test_decided_settings_win_over_the_environment_and_travel_with_jobs(monkeypatch):
    from iida_lite.experiments.launch import model_jobs
    from iida_lite.modes import RunSettings, current_run_settings, decide, forget_decision

    monkeypatch.delenv("IIDA_SMOKE", raising=False)
    monkeypatch.setenv("IIDA_MODE", "load")
    assert current_run_settings().mode == "load"
    decided = decide(RunSettings(mode="smoke", strict=True))
    monkeypatch.setenv("IIDA_MODE", "full")  # read no more once decided
    assert current_run_settings() is decided
    exp = ExperimentConfig(task="slide_puck", methods=("dr",), seeds=(0,), scale="smoke",
                           device="cpu")
    assert [j.run for j in model_jobs(exp)] == [decided]
    other = RunSettings(mode="full")
    assert [j.run for j in model_jobs(exp, run=other)] == [other]
    forget_decision()
    assert current_run_settings().mode == "full"
    with pytest.raises(ValueError, match="mode must be one of"):
        RunSettings(mode="fast")
    with pytest.raises(TypeError, match="takes a RunSettings"):
        decide("smoke")


def test_notebook_setup_decides_the_kernels_settings(monkeypatch):
    from iida_lite.course.setup import notebook_setup
    from iida_lite.modes import current_run_settings

    monkeypatch.setenv("IIDA_MODE", "smoke")
    monkeypatch.delenv("IIDA_SMOKE", raising=False)
    cfg = notebook_setup(verbose=False)
    monkeypatch.setenv("IIDA_MODE", "load")
    assert cfg.mode == "smoke" and current_run_settings().mode == "smoke"


# ---------------------------------------------------------------------- one dotted syntax
def test_one_dotted_syntax_reaches_every_kind_of_setting():
    from iida_lite.__main__ import build_parser, table1_config

    args = build_parser(["table1"]).parse_args([
        "table1", "--task", "slide_puck", "--scale", "smoke", "--methods", "dr", "imaml",
        "--override", "imaml.hidden=64,64", "--set", "n_context=4", "--set", "seeds=0,1",
        "--set", "train.lr=0.002", "--set", "train.batch_size=32",
        "--set", "model.imaml.inner_steps=3", "--set", "device=cpu"])
    cfg = table1_config(args)
    assert cfg.n_context == 4 and cfg.seeds == (0, 1) and cfg.device == "cpu"
    assert dict(cfg.train) == {"lr": 0.002, "batch_size": 32}
    assert cfg.method_overrides("imaml") == {"hidden": (64, 64), "inner_steps": 3}
    t = cfg.train_config("dr", 0)
    assert (t.lr, t.batch_size, t.n_context) == (0.002, 32, 4)
    plain = ExperimentConfig(task="slide_puck", scale="smoke", methods=("dr",), device="cpu")
    assert plain.train_config("dr", 0).batch_size == 64  # nothing set: the scale's


@pytest.mark.parametrize("item,match", [
    ("lr", "takes KEY=VALUE"),
    ("train.nope=1", "TrainConfig has no field 'nope'"),
    ("train.steps=10", "is the experiment's own; set it with --steps"),
    ("train.lr=-1.0", "lr must be a positive number"),
    ("train.lr=fast", "must be a finite number"),
    ("model.dr.nope=1", "dr has no field"),
    ("colour=red", "is not a setting; allowed: an ExperimentConfig field"),
])
def test_a_bad_setting_is_refused_with_what_is_allowed(item, match):
    from iida_lite.__main__ import build_parser, table1_config

    args = build_parser(["table1"]).parse_args(["table1", "--scale", "smoke", "--methods",
                                                "dr", "--set", item])
    with pytest.raises((ValueError, KeyError), match=match):
        table1_config(args)


def test_the_default_results_file_is_named_after_the_config_set_included():
    from iida_lite.__main__ import build_parser, table1_config, table1_file_name

    args = build_parser(["table1"]).parse_args(["table1", "--set", "task=push_box", "--set",
                                                "scale=cpu", "--set", "variant=123"])
    cfg = table1_config(args)
    assert table1_file_name(cfg) == "table1-push_box-cpu.json" and cfg.variant == "123"
    body = ExperimentConfig(task="hopper", scale="cpu", policy="sac", methods=("dr",),
                            device="cpu")
    assert table1_file_name(body) == "table1-hopper-cpu-sac-policy.json"


def test_checkpoints_build_table1_ships_whatever_the_command_line_decided(monkeypatch):
    """The command line decides full mode; building the Table I checkpoints must still pass
    load mode with building on down to its runs."""
    import iida_lite.experiments.table1 as table1_mod
    from iida_lite.course import checkpoints as ck
    from iida_lite.modes import RunSettings, decide

    decide(RunSettings(mode="full"))
    seen = []

    def fake_run(exp, path, command=None, run=None, **kwargs):
        seen.append(run)
        return {"runs": []}

    monkeypatch.setattr(table1_mod, "run_experiment", fake_run)
    assert ck.build_table1("slide_puck", ["dr"]) == []
    assert len(seen) == 1 and seen[0].mode == "load" and seen[0].build
    assert "checkpoints build --table1 slide_puck" in seen[0].command


def test_a_file_with_other_training_settings_is_a_block_of_its_own():
    from iida_lite.experiments.results import block_key

    base = ExperimentConfig(task="slide_puck", scale="cpu", methods=("dr",), device="cpu")
    lr = ExperimentConfig(task="slide_puck", scale="cpu", methods=("dr",), device="cpu",
                          train=(("lr", 0.002),))
    keys = [block_key({"config": c.to_json(), "runs": []}) for c in (base, lr)]
    assert keys[0] != keys[1] and keys[1][-1] == "train-lr=0.002" and keys[0][-1] == ""
