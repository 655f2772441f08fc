"""Open-loop multi-step prediction error."""

import numpy as np
import pytest
import torch

from iida_lite.analysis.open_loop import open_loop_error, true_rollouts
from iida_lite.data.multi_step import MultiStepConfig, build_multistep
from iida_lite.envs.bodies import get_body
from iida_lite.models.registry import make_model


@pytest.fixture(scope="module")
def swimmer(tmp_path_factory):
    import os

    old = os.environ.get("IIDA_CACHE")
    os.environ["IIDA_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    try:
        return build_multistep(MultiStepConfig.smoke("swimmer"), progress=False)["test"]
    finally:
        if old is None:
            del os.environ["IIDA_CACHE"]
        else:
            os.environ["IIDA_CACHE"] = old


def test_true_rollouts_match_chained_single_steps(swimmer):
    fam = get_body("swimmer")
    model = fam.build_model(swimmer.params[0])
    s0 = swimmer.states[:3].astype(np.float64)
    acts = np.stack([swimmer.actions[i:i + 5] for i in range(3)]).astype(np.float64)
    traj = true_rollouts(fam, model, s0, acts)
    for i in range(3):
        s = s0[i]
        for k in range(5):
            s = fam.step_loop(model, s, acts[i, k])
            np.testing.assert_allclose(traj[i, k], s, rtol=0, atol=1e-12)


def test_an_oracle_has_no_open_loop_error_and_a_model_has_some(swimmer):
    fam = get_body("swimmer")
    model = fam.build_model(swimmer.params[1])

    def oracle(s, a, context):
        nxt = [fam.step_loop(model, si.double().numpy(), ai.double().numpy())
               for si, ai in zip(s, a, strict=True)]
        return torch.as_tensor(np.stack(nxt))

    err = open_loop_error(oracle, fam, swimmer, horizon=6, n_starts=3, n_context=4, envs=[1])
    assert err.shape == (6,) and np.all(err < 1e-8)
    dr = make_model("dr", swimmer.state_dim, swimmer.action_dim, seed=0)
    dr.fit_normalizer(swimmer)
    err_dr = open_loop_error(dr.eval(), fam, swimmer, horizon=6, n_starts=3, n_context=4)
    assert np.all(np.isfinite(err_dr)) and err_dr[-1] > 1e-6


def test_open_loop_needs_paths_and_params(swimmer):
    from iida_lite.data.context import ContextDataset

    flat = ContextDataset.from_arrays(swimmer.states, swimmer.actions, swimmer.next_states,
                                      swimmer.env_ids)
    with pytest.raises(ValueError, match="params"):
        open_loop_error(lambda s, a, c: s, get_body("swimmer"), flat)


def test_open_loop_study_reuses_the_table1_models_and_plots(tmp_path, monkeypatch):
    """The study trains through the runner's cache: after it, a table1 run with the same
    settings is a cache hit with the same test MSE; curves have one row per seed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iida_lite.analysis.open_loop import plot_open_loop
    from iida_lite.experiments.open_loop_study import load_open_loop, run_open_loop_study
    from iida_lite.experiments.scales import ExperimentConfig
    from iida_lite.experiments.table1 import run_experiment
    from iida_lite.io import write_json

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    with pytest.raises(ValueError, match="multi-step body"):
        run_open_loop_study("slide_puck")
    with pytest.raises(ValueError, match="horizon"):
        run_open_loop_study("swimmer", horizon=0)
    res = run_open_loop_study("swimmer", "smoke", seeds=(0,),
                              methods=("dr", "explicit", "iida-mean"), horizon=5, n_starts=4,
                              steps=20, device="cpu", progress=False)
    assert set(res["curves"]) == {"dr", "explicit", "iida-mean"}
    assert np.asarray(res["curves"]["dr"]).shape == (1, 5)
    assert np.all(np.isfinite(res["curves"]["iida-mean"]))
    write_json(tmp_path / "ol.json", res)
    assert load_open_loop(tmp_path / "ol.json")["curves"] == res["curves"]
    fig, ax = plt.subplots()
    plot_open_loop(ax, res)
    assert len(ax.lines) == 3
    plt.close(fig)
    (model_file,) = (tmp_path / "cache" / "models").glob("dr-*.pt")
    stamp = model_file.stat().st_mtime_ns
    cfg = ExperimentConfig(task="swimmer", methods=("dr",), seeds=(0,), scale="smoke", steps=20,
                           device="cpu")
    run_experiment(cfg, tmp_path / "t.json", progress=False)
    assert model_file.stat().st_mtime_ns == stamp  # loaded, not retrained and saved again
