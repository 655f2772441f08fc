"""Hardening probes of the command line and the checkpoints (issue 31, items 3-5): a fast
``--help``, robot commands that import only what they use, checkpoints that say "cuda" and
load on a CPU machine, and errors that a genuine bug cannot pass for."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent


def _modules_after(argv: list[str]) -> set[str]:
    """The heavy modules imported by ``python -m iida_lite ARGV`` (run in a fresh process)."""
    code = ("import sys\nfrom iida_lite.__main__ import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "heavy = ('torch', 'mujoco', 'gymnasium', 'matplotlib', 'scipy')\n"
            "print(' '.join(m for m in heavy if m in sys.modules), file=sys.stderr)")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-c", code, *argv], env=env, capture_output=True,
                         text=True, timeout=120)
    return set(out.stderr.strip().splitlines()[-1].split()) if out.stderr.strip() else set()


def test_help_imports_neither_torch_nor_mujoco():
    assert _modules_after(["--help"]) == set()


def test_a_robot_dry_run_on_the_simulated_arm_imports_mujoco_but_no_torch():
    used = _modules_after(["robot", "dry-run", "--robot", "sim", "--no-camera", "--object",
                           "green_cup", "--angle", "1.57", "--velocity", "0.8"])
    assert "mujoco" in used and "torch" not in used and "matplotlib" not in used


def test_every_documented_subcommand_still_parses_with_the_lazy_parser():
    from iida_lite.__main__ import build_parser

    full = build_parser()
    names = full._subparsers._group_actions[0].choices  # every subcommand, with its arguments
    for name in names:
        lazy = build_parser(commands=[name])._subparsers._group_actions[0].choices
        assert set(lazy) == set(names)  # --help lists every command either way
        assert ([a.dest for a in lazy[name]._actions]
                == [a.dest for a in names[name]._actions]), name


def _tiny_checkpoint(tmp_path: Path, device: str) -> Path:
    from iida_lite.models import make_model
    from iida_lite.train import TrainConfig
    from iida_lite.train.checkpoints import save_model

    model = make_model("dr", 2, 2, seed=0)
    return save_model(model, tmp_path / "m.pt", config=TrainConfig(steps=10, device=device))


def test_a_checkpoint_trained_on_cuda_loads_on_a_cpu_machine(tmp_path):
    """The config says where a model was trained; loading it needs no such device (the device
    is resolved when training starts, not when a config is built)."""
    from iida_lite.train.checkpoints import load_model

    path = _tiny_checkpoint(tmp_path, "cuda")
    model = load_model(path)  # on the CPU, whatever this machine has
    assert model.train_config.device == "cuda"
    assert next(model.parameters()).device.type == "cpu"


@pytest.mark.skipif(torch.cuda.is_available(), reason="the refusal needs a machine without CUDA")
def test_training_on_a_device_this_machine_lacks_is_refused_before_any_step():
    from iida_lite.data.context import ContextDataset
    from iida_lite.models import make_model
    from iida_lite.train import TrainConfig, fit

    rng = np.random.default_rng(0)
    s, a = rng.normal(size=(40, 2)), rng.normal(size=(40, 2))
    data = ContextDataset.from_arrays(s, a, s + 0.1 * a, np.repeat(np.arange(4), 10))
    with pytest.raises(ValueError, match="usable CUDA device"):
        fit(make_model("dr", 2, 2, seed=0), data, data, TrainConfig(steps=5, device="cuda"))
    with pytest.raises(ValueError, match="unknown device 'gpu'"):
        TrainConfig(device="gpu")


def test_a_results_file_records_the_command_main_was_given(tmp_path, monkeypatch):
    """Provenance: the command a file records is the one ``main`` ran, not this process's
    ``sys.argv`` (what ``reproduce`` runs through ``main`` records its own command)."""
    from iida_lite.__main__ import main

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(sys, "argv", ["pytest", "--whatever"])
    out = tmp_path / "t1.json"
    argv = ["table1", "--task", "robot_slide", "--scale", "smoke", "--methods", "dr",
            "--seeds", "0", "--steps", "20", "--device", "cpu", "--out", str(out)]
    assert main(argv) == 0
    assert json.loads(out.read_text())["command"] == "python -m iida_lite " + " ".join(argv)



def test_a_bug_is_not_printed_as_an_input_error(monkeypatch, capsys):
    """``main`` turns the package's input errors into one line and exit status 2 (an unknown
    name, a ``KeyError`` and a ``ValueError``, prints without quotes), but a bare ``KeyError``
    from a bug propagates with its traceback."""
    import iida_lite.__main__ as cli
    from iida_lite.checks import UnknownNameError

    def unknown(args):
        raise UnknownNameError("unknown task 'nosuch'; allowed: ['slide_puck']")

    def bug(args):
        return {}["missing"]

    for func, raises in ((unknown, False), (bug, True)):
        monkeypatch.setattr(cli, "_ceiling", func)
        if raises:
            with pytest.raises(KeyError, match="missing"):
                cli.main(["ceiling"])
        else:
            assert cli.main(["ceiling"]) == 2
            assert capsys.readouterr().err == (
                "error: unknown task 'nosuch'; allowed: ['slide_puck']\n")


def test_a_bad_mujoco_gl_is_one_line_and_never_blocks_help():
    env = {**os.environ, "MUJOCO_GL": "vulkan9", "PYTHONPATH": str(ROOT)}
    run = [sys.executable, "-m", "iida_lite"]
    ok = subprocess.run([*run, "--help"], env=env, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "table1" in ok.stdout
    bad = subprocess.run([*run, "table1", "--help"], env=env, capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.startswith("error: MUJOCO_GL='vulkan9' is not an OpenGL backend")
