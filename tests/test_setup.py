"""The notebook setup helper, paths, style and exercise checks."""

import os
import subprocess
import sys

import numpy as np
import pytest

import iida_lite
from iida_lite import paths, style
from iida_lite.course import exercises, solutions
from iida_lite.course.setup import smoke_mode


def test_version_and_import_from_anywhere(tmp_path):
    out = subprocess.run([sys.executable, "-c", "import iida_lite; print(iida_lite.__version__)"],
                         cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == iida_lite.__version__


@pytest.mark.parametrize("value,expected", [("1", True), ("0", False), ("no", False),
                                            ("true", True)])
def test_smoke_flag(monkeypatch, value, expected):
    monkeypatch.setenv("IIDA_SMOKE", value)
    assert smoke_mode() is expected


def test_unknown_smoke_value_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("IIDA_SMOKE", "maybe")
    with pytest.raises(ValueError, match="IIDA_SMOKE=1"):
        iida_lite.notebook_setup()


def test_setup_seeds_and_picks_a_device(monkeypatch, capsys):
    import torch

    monkeypatch.setenv("IIDA_SMOKE", "1")
    cfg = iida_lite.notebook_setup(seed=3)
    assert cfg.smoke and cfg.device in ("cpu", "cuda") and cfg.pick(1, 2) == 1
    first = torch.rand(3)
    iida_lite.notebook_setup(seed=3, verbose=False)
    assert torch.equal(first, torch.rand(3))
    assert "mode smoke" in capsys.readouterr().out


def test_paths_are_package_relative(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert paths.DATA_DIR.is_absolute() and paths.DATA_DIR.parent == paths.PACKAGE_DIR.parent
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "c"))
    assert paths.cache_dir() == tmp_path / "c" and (tmp_path / "c").is_dir()


def test_every_method_has_a_colour():
    for name in ("iida-mean", "iida-lstm", "iida-transformer", "dr", "imaml", "explicit"):
        assert style.method_color(name).startswith("#")
    assert len(set(style.METHOD_COLORS.values())) == len(style.METHOD_COLORS)
    with pytest.raises(KeyError, match="known"):
        style.method_color("pearl")


def test_exercise_checks_accept_the_reference_and_reject_wrong_answers(capsys):
    assert exercises.check("slide-distance", lambda v, mu: v**2 / (2 * mu * 9.81))
    assert not exercises.check("slide-distance", None)
    with pytest.raises(exercises.ExerciseError):
        exercises.check("slide-distance", lambda v, mu: v / (2 * mu * 9.81))
    with pytest.raises(KeyError):
        exercises.check("no-such-exercise", None)


def test_ribbon_exercise_check_rejects_plain_uniform_sampling():
    import numpy as np

    assert exercises._CHECKS["ribbon-sample"](solutions.ribbon_sample)  # the check is sound
    with pytest.raises(exercises.ExerciseError, match="outside"):
        exercises.check("ribbon-sample",
                        lambda allowed, nr, lo, hi, n, rng: rng.uniform(lo, hi, n))
    with pytest.raises(exercises.ExerciseError, match="uniformly"):
        exercises.check("ribbon-sample", lambda allowed, nr, lo, hi, n, rng:
                        lo + (rng.choice(allowed, n) + 0.5) / nr * (hi - lo) + 0 * np.ones(n))


def test_every_exercise_has_a_reference_solution_that_passes(capsys):
    from iida_lite.course.exercise_kit import load_solutions

    solutions = load_solutions()
    for name in exercises._CHECKS:
        fn = getattr(solutions, name.replace("-", "_"), None)
        assert fn is not None, f"no reference solution for exercise {name!r}"
        assert exercises._CHECKS[name](fn)  # its check's test passes (check() itself refuses
        # the reference in self-study: tests/test_grading.py)


def test_wrong_answers_are_rejected_for_every_exercise():
    import torch

    wrong = {
        "slide-distance": lambda v, mu: v / mu,
        "ribbon-sample": lambda allowed, nr, lo, hi, n, rng: rng.uniform(lo, hi, n),
        "context-sampler": lambda env_ids, q, n, rng: rng.choice(len(env_ids), n, replace=False),
        "mean-encoder": lambda c, latent=8, hidden=256: torch.nn.Sequential(
            torch.nn.Flatten(), torch.nn.LazyLinear(latent)),
        "order-spread": lambda *args: 0.0,
        "attention-weights": lambda q, k: torch.softmax(q @ k.transpose(1, 2), dim=-1),
        "relabel-step": lambda model, state, action, frame_skip: state,
        "conjugate-gradient": lambda matvec, b, steps: b,
        "self-consistency": lambda z, labels: 1.0,
        "context-free-floor": lambda nxt: float(nxt.var(axis=1).mean()),
        "cem-update": lambda x, c, m, s, k, a: (x[np.argsort(c)[:k]].mean(0),
                                                 x[np.argsort(c)[:k]].std(0, ddof=1)),
        "iida-loss": lambda g, f, norm, s, a, s_next, context: torch.mean((s_next - s) ** 2),
        "lstm-encoder": lambda lstm, head, no_context, context: head(lstm(context)[0].mean(1)),
        "set-attention": lambda embed, wq, wk, wv, head, context: head(embed(context).mean(1)),
        "imaml-inner": lambda loss_fn, theta, lam, steps, lr: dict(theta),
    }
    assert set(wrong) == set(exercises._CHECKS)
    for name, fn in wrong.items():
        with pytest.raises((exercises.ExerciseError, RuntimeError, ValueError)):
            exercises.check(name, fn)


def test_headless_rendering_is_chosen_before_any_room_imports_mujoco(tmp_path):
    """``notebook_setup`` resolves through ``iida_lite.course``, whose exercise checks import
    MuJoCo at the top: the backend must already be chosen by then (it was not, and every
    rendering cell of a headless kernel without MUJOCO_GL failed)."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY",
                                                             "PYOPENGL_PLATFORM")}
    code = ("import os, iida_lite\n"
            "cfg = iida_lite.notebook_setup(verbose=False)\n"
            "import mujoco\n"
            "print(os.environ.get('MUJOCO_GL'), cfg.render_backend)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["egl", "egl"]
