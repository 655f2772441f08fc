"""The latent study (notebook 09 in full): configuration checks, results file, resume, report."""

import matplotlib
import numpy as np
import pytest

from iida_lite.experiments.latent_study import (
    LatentStudyConfig,
    contact_frictions,
    load_study,
    plot_study,
    render_study,
    run_study,
)

matplotlib.use("Agg")


def test_bad_configurations_fail_at_once():
    with pytest.raises(KeyError, match="single-step"):
        LatentStudyConfig(task="hopper")
    with pytest.raises(KeyError, match="allowed"):
        LatentStudyConfig(encoders=("dr",))
    with pytest.raises(ValueError, match="wide_per_env"):
        LatentStudyConfig(wide_per_env=20)  # N = 32 needs 33 per environment
    with pytest.raises(ValueError, match="scale"):
        LatentStudyConfig(scale="huge")


def test_contact_friction_is_the_mean_of_the_two_geoms():
    names = ["puck_mass", "floor_friction", "puck_friction"]
    f = contact_frictions("slide_puck", names)["contact_friction"]
    np.testing.assert_allclose(f(np.array([[1.0, 0.2, 0.4]])), [0.3])
    assert contact_frictions("slide_puck", ["k"]) == {}


def test_study_is_written_per_seed_and_resumed(tmp_path, monkeypatch, toy_data):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    calls = toy_data  # seeds whose datasets were built
    cfg = LatentStudyConfig(task="slide_puck", scale="smoke", seeds=(0, 1), steps=30,
                            encoders=("iida-mean",), variable_n=("iida-mean",),
                            sizes=(0, 1, 2, 4), sc_sizes=(1, 2, 4), sc_envs=4, n_sets=5,
                            grid_train_sizes=(1, (0, 5)), wide_per_env=8, device="cpu")
    path = tmp_path / "study.json"
    res = run_study(cfg, path, progress=False)
    assert sorted(res["seeds"]) == ["0", "1"] and res["grid"]["seed"] == 0
    seed0 = load_study(path)["seeds"]["0"]
    assert set(seed0["sweep"]["mse"]) == {"iida-mean", "iida-mean (variable N)"}
    assert len(seed0["sweep"]["mse"]["iida-mean"]) == 4
    assert all(0.0 <= v <= 1.0 for v in seed0["self_consistency"]["scores"]["random-init"])
    assert 0.0 < seed0["self_consistency"]["chance"] < 0.25
    assert np.asarray(res["grid"]["mse"]).shape == (2, 4)
    n_calls = len(calls)
    again = run_study(cfg, path, progress=False)
    assert len(calls) == n_calls and again["seeds"] == res["seeds"]  # nothing redone
    text = render_study(again)
    assert "self-consistency" in text and "4.5/4.4/3.9/3.8" in text and "grid" in text
    assert "±" in text and "mean±std over seeds" in text
    one = render_study({**again, "seeds": {"0": again["seeds"]["0"]}})
    assert "±" not in one and "one seed" in one  # a std over one seed is no spread
    assert len(plot_study(again).axes) >= 3
    from iida_lite.style import apply_style

    with matplotlib.rc_context():
        apply_style()  # the notebooks' style (constrained layout) must not clash
        assert len(plot_study(again).axes) >= 3
    other = LatentStudyConfig(**{**cfg.__dict__, "n_sets": 6})
    with pytest.raises(ValueError, match="another configuration"):
        run_study(other, path, progress=False)
