"""The oracle ceiling (``iida_lite.analysis.ceiling``): what it holds fixed, its algebra, and the
robot replay it stands on."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from iida_lite.analysis.ceiling import (
    environment_shift,
    gain_share,
    oracle_dataset,
    oracle_mse,
)
from iida_lite.data.context import ContextDataset
from iida_lite.data.relabel import random_transitions, relabel
from iida_lite.envs.bodies import get_body
from iida_lite.models.registry import make_model


def _relabelled(family, params, s, a):
    nxt = relabel(family, family.build_models(params), s, a)  # (E, M, ds)
    n_env, m = nxt.shape[:2]
    return ContextDataset.from_arrays(np.tile(s, (n_env, 1)), np.tile(a, (n_env, 1)),
                                      nxt.reshape(n_env * m, -1), np.repeat(np.arange(n_env), m),
                                      params=params, param_names=family.space.names)


@pytest.fixture(scope="module")
def swimmer_splits():
    family = get_body("swimmer")
    rng = np.random.default_rng(3)
    s, a = random_transitions(family, 40, rng)
    space = family.space
    train_p = space.low + (space.high - space.low) * rng.uniform(0.0, 0.8, (4, space.dim))
    test_p = space.low + (space.high - space.low) * rng.uniform(0.8, 1.0, (3, space.dim))
    return family, _relabelled(family, train_p, s, a), _relabelled(family, test_p, s, a)


def test_gain_share_is_zero_at_dr_one_at_the_oracle_and_negative_when_worse():
    assert gain_share(2.0, 1.0, 2.0) == 0.0
    assert gain_share(2.0, 1.0, 1.0) == 1.0
    assert gain_share(2.0, 1.0, 1.5) == 0.5
    assert gain_share(2.0, 1.0, 3.0) == -1.0
    assert np.isnan(gain_share(1.0, 1.0, 0.5))  # no room: no share


def test_the_oracle_targets_are_the_training_mean_whatever_the_test_environment(swimmer_splits):
    """On a deterministic body, s' - shift is the training environments' mean next state: the
    same for every test environment (the oracle removes all of the environment), and the
    simulation of the test environments reproduces the split (no residual)."""
    family, train, test = swimmer_splits
    out = environment_shift("swimmer", train, test)
    assert out["sim_residual_ms"] == 0.0 and out["n_train_envs"] == 4
    targets = (test.next_states - out["shift"]).reshape(test.n_envs, -1, test.state_dim)
    m = test.n_transitions // test.n_envs
    want = relabel(family, family.build_models(train.params), test.states[:m],
                   test.actions[:m]).mean(axis=0)
    np.testing.assert_allclose(targets, np.broadcast_to(want, targets.shape), rtol=0, atol=1e-9)
    # the environments differ, so the shift is not zero: the oracle has something to remove
    assert float((out["shift"] ** 2).mean()) > 1e-8
    assert out["mean_bias"] > 0.0


def test_the_oracle_error_is_dr_against_the_training_mean(swimmer_splits):
    """oracle MSE = mean over test transitions of |f_DR(s, a) - mean_train s'|^2, computed here
    straight from the model's forward pass; and the oracle never reads a context."""
    family, train, test = swimmer_splits
    torch.manual_seed(0)
    model = make_model("dr", test.state_dim, test.action_dim)
    out = environment_shift("swimmer", train, test)
    got = oracle_mse(model, test, out["shift"], n_context=2, seed=0)
    target = test.next_states - out["shift"]
    with torch.no_grad():
        model.eval()
        pred = model(torch.as_tensor(test.states, dtype=torch.float32),
                     torch.as_tensor(test.actions, dtype=torch.float32))
    want = float(((pred.double().numpy() - target) ** 2).mean())
    assert got == pytest.approx(want, rel=1e-5)
    iida = make_model("iida-mean", test.state_dim, test.action_dim)
    with pytest.raises(ValueError, match="context-free"):
        oracle_mse(iida, test, out["shift"], n_context=2, seed=0)
    with pytest.raises(ValueError, match="shape"):
        oracle_dataset(test, out["shift"][:-1])


def test_the_oracle_needs_true_parameters(swimmer_splits):
    _, train, test = swimmer_splits
    blind = ContextDataset.from_arrays(test.states, test.actions, test.next_states, test.env_ids)
    with pytest.raises(ValueError, match="true environment parameters"):
        environment_shift("swimmer", train, blind)


def test_replaying_a_logged_slide_with_its_own_object_gives_the_logged_end(tmp_path):
    """The robot's shift stands on ``replay_slides``: the very slides of a simulated arm's log,
    re-simulated under their own nuisance, end where the log says; another object's mass and
    friction move them."""
    from iida_lite.robot.collect import collect
    from iida_lite.robot.sim import ROBOT_SPACE, SimSliderRobot, replay_slides

    robot = SimSliderRobot(seed=0, use_camera=False)
    obj = robot.object_named("wood_puck_train00")
    with robot:
        log = collect(robot, [obj], n_slides=3, log_path=tmp_path / "slides.jsonl", seed=0)
    own = np.array([[float(obj.params[n]) for n in ROBOT_SPACE.names]])
    heavy = own.copy()
    heavy[0, ROBOT_SPACE.names.index("object_friction")] *= 1.5
    rep = replay_slides(log, np.concatenate([own, heavy]))
    assert rep["ends"].shape == (2, 3, 2)
    np.testing.assert_array_equal(rep["own_ends"], rep["true_ends"])
    np.testing.assert_array_equal(rep["ends"][0], rep["true_ends"])
    assert np.abs(rep["ends"][1] - rep["true_ends"]).max() > 1e-3


def test_the_gain_figure_cuts_a_far_worse_method_at_its_floor_and_says_so():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iida_lite.experiments import plot_ceiling

    summary = {"push_box/cpu": {"ceiling": np.array([0.3, 0.3]),
                                  "gain_share": {"imaml": np.array([-2.0, -4.0]),
                                                 "iida-mean": np.array([0.5, 0.6])}}}
    fig, ax = plt.subplots()
    plot_ceiling(ax, summary)
    assert ax.get_ylim()[0] >= -110  # the other bars keep their room
    texts = [t.get_text() for t in ax.texts]
    assert any("mean -300%" in t and "off the axis" in t for t in texts)
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 1 and hatched[0].get_height() == -100
    plt.close(fig)
    fig, ax = plt.subplots()
    plot_ceiling(ax, {"x/cpu": {"ceiling": np.array([0.3]),
                                "gain_share": {"iida-mean": np.array([0.5])}}})
    assert not ax.texts and not any(p.get_hatch() for p in ax.patches)  # nothing to cut
    plt.close(fig)
