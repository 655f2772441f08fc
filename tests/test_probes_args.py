"""Issue #31, item 2: every bad argument is refused at the boundary, before any work, with a
message that names the argument, the value and what is allowed. One test per probe of main
(each failed there: accepted silently, truncated, or crashed with an unclear message)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from iida_lite import checks
from iida_lite.__main__ import _parse_overrides
from iida_lite.experiments.launch import LaunchSettings
from iida_lite.experiments.scales import ExperimentConfig

ROOT = Path(__file__).resolve().parent.parent
LOW, HIGH = [0.0, 0.0], [1.0, 1.0]
SMALL = {"population": 20, "elites": 4, "iterations": 2}


# ---------------------------------------------------------------------- shared helpers
@pytest.mark.parametrize("value", [-1, 2**32, 2**70, 2.7, "a", True, None])
def test_seed_helper_refuses_what_numpy_cannot_seed(value):
    with pytest.raises(ValueError, match=r"seed must be an int in \[0, 2\*\*32\)"):
        checks.seed("seed", value)
    assert checks.seed("seed", np.int64(7)) == 7 and checks.seed("seed", 2**32 - 1) == 2**32 - 1


@pytest.mark.parametrize("value", [1.9, 0, -3, "2", True])
def test_count_helper_refuses_rather_than_truncating(value):
    with pytest.raises(ValueError, match=rf"n must be a positive int; got {value!r}"):
        checks.count("n", value)
    assert checks.count("n", np.int32(3)) == 3 and checks.count("n", None, optional=True) is None


@pytest.mark.parametrize("value", [-0.1, 1.5, math.nan, "0.5", True])
def test_fraction_helper(value):
    with pytest.raises(ValueError, match=r"p must be a finite number in \[0, 1\]"):
        checks.fraction("p", value)
    assert checks.fraction("p", 0) == 0.0 and checks.fraction("p", np.float32(1.0)) == 1.0


def test_path_helpers_refuse_a_file_for_a_folder_and_a_folder_for_a_file(tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("x")
    with pytest.raises(ValueError, match="out must be a folder; .*a.txt' is an existing file"):
        checks.folder("out", f)
    with pytest.raises(ValueError, match="out must be a folder path; .* which is a file"):
        checks.folder("out", f / "sub")
    with pytest.raises(ValueError, match="log must be a file; .* is a folder"):
        checks.file("log", tmp_path)
    with pytest.raises(ValueError, match="must be an existing file"):
        checks.file("log", tmp_path / "missing", must_exist=True)
    assert checks.folder("out", tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # a check creates nothing


def test_names_helper_refuses_a_bare_string():
    with pytest.raises(TypeError, match=r"methods must be a sequence .* not a bare str"):
        checks.names("methods", "dr", ["dr", "imaml"])
    with pytest.raises(KeyError, match=r"unknown methods \['pearl'\]; allowed"):
        checks.names("methods", ["dr", "pearl"], ["dr", "imaml"])
    assert checks.names("methods", ["dr"], ["dr"]) == ("dr",)


# ---------------------------------------------------------------------- ExperimentConfig
@pytest.mark.parametrize("seeds,match", [
    ((-1,), r"seeds\[0\] must be an int in \[0, 2\*\*32\).*got -1"),
    ((2**70,), r"seeds\[0\] must be an int in \[0, 2\*\*32\).*got 1180591620717411303424"),
    (("a",), r"seeds\[0\] must be an int .*got 'a'"),
    ((1.0,), r"seeds\[0\] must be an int .*not a bool or a float.*got 1.0"),
    ("a", r"seeds must be a non-empty sequence .*not a bare str; got 'a'"),
    (0, r"seeds must be a non-empty sequence .*not a bare int; got 0"),
])
def test_experiment_seeds(seeds, match):
    with pytest.raises(ValueError, match=match):
        ExperimentConfig(seeds=seeds)


@pytest.mark.parametrize("steps", ["50", 1.5, 0, True])
def test_experiment_steps(steps):
    with pytest.raises(ValueError, match=rf"steps must be a positive int or None; got {steps!r}"):
        ExperimentConfig(steps=steps)
    assert ExperimentConfig(steps=np.int64(50)).steps == 50


def test_experiment_methods_bare_string_is_not_read_as_letters():
    with pytest.raises(ValueError, match=r"methods must be a sequence .* not a bare str "
                                         r"\(one name: \('dr',\)\); got 'dr'"):
        ExperimentConfig(methods="dr")


@pytest.mark.parametrize("item,match", [
    ("dr.hidden=abc", r"override dr.hidden .*positive ints; got 'abc'"),
    ("iida-lstm.num_layers=two", r"override iida-lstm.num_layers must be an int, like its "
                                 r"default 2; got 'two'"),
    ("imaml.inner_lr=fast", r"override imaml.inner_lr must be a finite number.*got 'fast'"),
    ("imaml.first_order=yes", r"override imaml.first_order must be a bool.*got 'yes'"),
    ("imaml.inner_lr=nan", r"override imaml.inner_lr must be a finite number"),
])
def test_experiment_non_numeric_override_value_is_refused(item, match):
    method = item.split(".")[0]
    with pytest.raises(ValueError, match=match):
        ExperimentConfig(methods=(method,), overrides=_parse_overrides([item]))


def test_experiment_override_values_of_their_kind_still_pass():
    cfg = ExperimentConfig(methods=("imaml", "iida-transformer"), overrides=_parse_overrides(
        ["imaml.hidden=8,8", "imaml.first_order=True", "imaml.task_chunk=4",
         "iida-transformer.block=faithful", "imaml.inner_lr=1e-2"]))
    assert cfg.method_overrides("imaml")["hidden"] == (8, 8)
    assert cfg.method_overrides("iida-transformer")["block"] == "faithful"


def test_experiment_override_of_a_method_not_run_is_refused():
    with pytest.raises(ValueError, match=r"overrides name method 'imaml', which this "
                                         r"experiment does not run \(methods: \['dr'\]\)"):
        ExperimentConfig(methods=("dr",), overrides=_parse_overrides(["imaml.hidden=8,8"]))


def test_a_launcher_job_keeps_the_other_methods_overrides():
    from iida_lite.experiments.launch import table1_jobs

    cfg = ExperimentConfig(methods=("dr", "imaml"), seeds=(0, 1),
                           overrides=_parse_overrides(["imaml.hidden=8,8"]))
    jobs = table1_jobs(cfg, "unused.json")
    assert [(j.method, j.seed) for j in jobs] == [("dr", 0), ("imaml", 0), ("dr", 1),
                                                  ("imaml", 1)]
    # the file they share: every job records the experiment's settings (methods, seeds apart)
    assert all(j.config.overrides == cfg.overrides for j in jobs)
    assert jobs[1].config.method_overrides("imaml")["hidden"] == (8, 8)
    with pytest.raises(KeyError, match="unknown method 'explicit'"):
        cfg.single("explicit", 0)


# ---------------------------------------------------------------------- robot
@pytest.mark.parametrize("kw,match", [
    ({"seed": 2.7}, r"seed must be an int in \[0, 2\*\*32\) .*got 2.7"),
    ({"seed": "a"}, r"seed must be an int .*got 'a'"),
    ({"seed": -1}, r"seed must be an int .*got -1"),
    ({"cell_seed": 1.5}, r"cell_seed must be an int .*got 1.5"),
    ({"catalogue_seed": True}, r"catalogue_seed must be an int .*got True"),
    ({"nthread": 1.5}, r"nthread must be a positive int or None; got 1.5"),
])
def test_make_robot_seed_is_not_truncated(kw, match):
    from iida_lite.robot.factory import make_robot

    with pytest.raises(ValueError, match=match):
        make_robot("sim", use_camera=False, **kw)
    with pytest.raises(TypeError, match=r"kind must be a robot name .*got \['sim'\]"):
        make_robot(["sim"])


@pytest.fixture
def sim_robot():
    from iida_lite.robot.sim import SimSliderRobot

    robot = SimSliderRobot(seed=0, preset="clean", use_camera=False)
    with robot:
        yield robot, [robot.catalogue.get("sponge")]


@pytest.mark.parametrize("kw,match", [
    ({"n_slides": 1.9}, r"n_slides must be a positive int; got 1.9"),
    ({"n_slides": 0}, r"n_slides must be a positive int; got 0"),
    ({"seed": 0.5}, r"seed must be an int .*got 0.5"),
])
def test_collect_counts_and_seeds_are_not_truncated(sim_robot, tmp_path, kw, match):
    from iida_lite.robot.collect import collect

    robot, objs = sim_robot
    log = tmp_path / "slides.jsonl"
    with pytest.raises(ValueError, match=match):
        collect(robot, objs, **{"n_slides": 1, **kw}, log_path=log)
    assert not log.exists() and "slide" not in " ".join(robot.motion_log)


def test_collect_refuses_a_file_as_frames_dir_before_any_motion(sim_robot, tmp_path):
    from iida_lite.robot.collect import collect

    robot, objs = sim_robot
    frames, log = tmp_path / "frames.png", tmp_path / "slides.jsonl"
    frames.write_bytes(b"not a folder")
    with pytest.raises(ValueError, match=r"frames_dir must be a folder; .*frames.png' is an "
                                         r"existing file"):
        collect(robot, objs, n_slides=1, log_path=log, frames_dir=frames)
    with pytest.raises(ValueError, match=r"log_path must be a file; .* is a folder"):
        collect(robot, objs, n_slides=1, log_path=tmp_path)
    assert robot.motion_log == [] and not log.exists()
    assert frames.read_bytes() == b"not a folder"


# ---------------------------------------------------------------------- Table II
@pytest.mark.parametrize("kw,match", [
    ({"launch_settings": "local"}, r"launch_settings must be a LaunchSettings .*got 'local'"),
    ({"launch_settings": LaunchSettings(), "cache": False}, r"trained twice"),
    ({"only_seeds": (5,)}, r"only_seeds \[5\] must be among the seeds \[0, 1, 2\]"),
    ({"only_seeds": 0}, r"only_seeds must be a non-empty sequence"),
])
def test_run_table2_refuses_bad_arguments_before_it_starts(tmp_path, monkeypatch, kw, match):
    import iida_lite.experiments.table2 as t2

    def started(*args, **kwargs):
        raise AssertionError("run_table2 started working")

    monkeypatch.setattr(t2, "task_datasets", started)
    path = tmp_path / "t2.json"
    with pytest.raises(ValueError, match=match):
        t2.run_table2(t2.TableIIConfig(), path, progress=False, **kw)
    with pytest.raises(ValueError, match=r"path must be a file; .* is a folder"):
        t2.run_table2(t2.TableIIConfig(), tmp_path, progress=False)
    assert not path.exists()


# ---------------------------------------------------------------------- CEM
def test_cem_with_every_cost_nan_raises():
    from iida_lite.planning import NoFiniteCostError, cem

    with pytest.raises(NoFiniteCostError, match=r"cost was NaN or inf for every candidate of "
                                                r"every iteration \(2 x 20 candidates\)"):
        cem(lambda x: torch.full(x.shape[:-1], math.nan), LOW, HIGH, **SMALL)

    def second_goal_nan(x):  # (G, P, d) -> (G, P); only goal 1 has no finite cost
        c = x.sum(-1)
        c[1] = math.inf
        return c

    with pytest.raises(ValueError, match=r"for goal\(s\) \[1\]"):
        cem(second_goal_nan, LOW, HIGH, [[0.5, 0.5]] * 3, **SMALL)


@pytest.mark.parametrize("cost,mean,match", [
    (lambda x: x.sum(), None, r"cost must return one cost per candidate: shape \(20,\) for "
                              r"candidates of shape \(20, 2\); got shape \(\)"),
    (lambda x: x, None, r"cost must return .*got shape \(20, 2\)"),
    (lambda x: x.sum(-1).flatten(), [[0.5, 0.5]] * 2, r"shape \(2, 20\) for candidates of "
                                                      r"shape \(2, 20, 2\); got shape \(40,\)"),
])
def test_cem_cost_of_the_wrong_shape(cost, mean, match):
    from iida_lite.planning import cem

    with pytest.raises(ValueError, match=match):
        cem(cost, LOW, HIGH, mean, **SMALL)


@pytest.mark.parametrize("kw,match", [
    ({"mean": [0.5, 0.5, 0.5]}, r"mean must have shape \(d,\) = \(2,\) or \(G, 2\) .*got "
                                r"shape \(3,\)"),
    ({"mean": [[0.5, 0.5, 0.5]]}, r"mean must have shape .*got shape \(1, 3\)"),
    ({"mean": "abc"}, r"mean must be an array of numbers; got 'abc'"),
    ({"mean": [[0.5, 0.5]] * 3, "std": [[0.1, 0.1]] * 2},
     r"std must have shape \(2,\), \(1, 2\) or \(3, 2\) as mean; got shape \(2, 2\)"),
    ({"std": [0.1]}, r"std must have shape \(2,\); got shape \(1,\)"),
    ({"seed": 1.5}, r"seed must be an int in \[0, 2\*\*64\)"),
])
def test_cem_mean_std_and_seed_are_checked(kw, match):
    from iida_lite.planning import cem

    with pytest.raises(ValueError, match=match):
        cem(lambda x: x.sum(-1), LOW, HIGH, **{**SMALL, **kw})


# ---------------------------------------------------------------------- tasks
def test_get_task_refuses_a_list():
    from iida_lite.envs import get_task

    with pytest.raises(TypeError, match=r"task must be one name \(a str\) of .*got "
                                        r"\['slide_puck'\]"):
        get_task(["slide_puck"])


def test_task_kind_and_get_body_refuse_a_list():
    from iida_lite.envs import get_body, task_kind

    with pytest.raises(TypeError, match=r"task must be one name \(a str\) .*\['slide_puck'\]"):
        task_kind(["slide_puck"])
    with pytest.raises(TypeError, match=r"body must be one name \(a str\) .*\['hopper'\]"):
        get_body(["hopper"])
    with pytest.raises(KeyError, match=r"unknown task 'cartpole'; allowed"):
        task_kind("cartpole")


@pytest.mark.parametrize("which,match", [
    (0, r"slide_puck: params must be an array of numbers; got 'abc'"),
    (1, r"slide_puck: states must be an array of numbers; got 'abc'"),
    (2, r"slide_puck: actions must be an array of numbers; got 'abc'"),
])
def test_simulate_refuses_a_string(which, match):
    from iida_lite.envs import get_task

    task = get_task("slide_puck")
    args = [task.space.nominal()[None], np.zeros((1, 1, 2)), np.array([[[1.0, 0.5]]])]
    args[which] = "abc"
    with pytest.raises(ValueError, match=match):
        task.simulate(*args)
    with pytest.raises(ValueError, match=r"nthread must be a positive int or None; got 2.5"):
        task.simulate(*[task.space.nominal()[None], np.zeros((1, 1, 2)),
                        np.array([[[1.0, 0.5]]])], nthread=2.5)


# ---------------------------------------------------------------------- rendering backend
def test_mujoco_gl_check_names_the_variable_and_the_backends():
    from iida_lite.gl import RenderBackendError, check_backend

    with pytest.raises(RenderBackendError, match=r"MUJOCO_GL='vulkan9' is not an OpenGL backend"
                                                 r".*allowed: egl, osmesa, glfw"):
        check_backend("vulkan9")
    for ok in (None, "egl", " EGL ", "osmesa", "glfw", "disable", ""):
        assert check_backend(ok) == ok


@pytest.mark.skipif(sys.platform != "linux", reason="the Linux list of backends")
def test_bad_mujoco_gl_is_refused_before_mujoco_is_imported():
    code = ("import sys, iida_lite; print('package imports'); import iida_lite.envs; "
            "print('mujoco imported' if 'mujoco' in sys.modules else '')")
    env = {**os.environ, "MUJOCO_GL": "vulkan9", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode != 0 and "package imports" in out.stdout
    assert "mujoco imported" not in out.stdout
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("iida_lite.gl.RenderBackendError: MUJOCO_GL='vulkan9'"), out.stderr
    assert "allowed: egl, osmesa, glfw" in last
