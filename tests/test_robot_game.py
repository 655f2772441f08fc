"""The "you versus IIDA" game: a round runs both actions from the same start on the arm."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

from iida_lite.course.robot_game import SlideGame
from iida_lite.experiments import ExperimentConfig
from iida_lite.robot.dataset import task_datasets
from iida_lite.train import train_method

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def game(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("IIDA_CACHE", str(tmp_path_factory.mktemp("cache")))
    data = task_datasets("robot_slide", "smoke", 0, False)
    exp = ExperimentConfig(task="robot_slide", methods=("iida-mean",), seeds=(0,),
                           scale="smoke", steps=150, device="cpu")
    model = train_method("iida-mean", data["train"], data["val"],
                         exp.train_config("iida-mean", 0).replace(progress=False), 0).model
    g = SlideGame(model, data, "green_cup", seed=0, method="iida-mean")
    yield g
    g.close()
    mp.undo()


def test_a_round_executes_both_actions_from_the_same_start(game):
    start, goal = game.next_goal
    starts = []
    real_place = game.robot.place_exactly

    def spy(true_start):  # every execution of the trial places the object exactly first
        starts.append(np.array(true_start))
        return real_place(true_start)

    game.robot.place_exactly = spy
    try:
        rnd = game.play(math.radians(90.0), 0.5)  # clipped into the object's velocity range
    finally:
        game.robot.place_exactly = real_place
    assert len(starts) == 2 and np.array_equal(starts[0], starts[1])  # one start for both
    assert np.array_equal(rnd.start, starts[0]) and np.array_equal(rnd.goal, goal)
    assert 0 < np.linalg.norm(rnd.start - start) < 0.02  # placed near it, with noise
    lo, hi = game.velocity_range(rnd.you[0])
    assert lo <= rnd.you[1] <= hi
    assert all(np.isfinite(m) for m in rnd.misses_cm)
    assert "1 round(s) of yours: you miss by" in game.score() and "19 cm" in game.score()
    assert "IIDA (average) by" in game.score()  # the encoder it plays, by name
    assert len(game.context) == 4 and not set(game.context_idx) & set(game.goal_idx)
    with pytest.raises(ValueError, match="finite"):
        game.play(float("nan"), 0.5)


def test_a_scripted_round_is_a_demo_that_is_not_counted_as_yours(game):
    """Issue #32: the widget's scripted round used to count as the student's."""
    n_yours = sum(not r.demo for r in game.rounds)
    demo = game.scripted_round()
    assert demo.demo and sum(not r.demo for r in game.rounds) == n_yours
    you, iida = demo.misses_cm
    assert f"demo round (the context slides' mean action, not yours) missed by {you:.1f}" in (
        game.score())
    fresh = SlideGame(game.model, game.datasets, "green_cup", seed=0, method="iida-mean")
    try:
        fresh.scripted_round()
        assert fresh.score().startswith("no round of yours yet; the demo round")
    finally:
        fresh.close()
    with pytest.raises(ValueError, match="unknown method 'iida-typo'"):
        SlideGame(game.model, game.datasets, "green_cup", method="iida-typo")
    with pytest.raises(TypeError, match="method"):
        SlideGame(game.model, game.datasets, "green_cup")  # say which model plays


def test_the_widget_plays_on_click_and_the_fallback_draws_a_scripted_round(game):
    n = len(game.rounds)
    fig = game.widget(interactive=False)
    assert len(game.rounds) == n + 1 and fig.axes[0].get_title().startswith("green_cup")
    box = game.widget(interactive=True)  # plays a scripted round first
    controls = box.children[0].children
    controls[2].click()  # the slide button
    assert len(game.rounds) == n + 3
    assert "after" in box.children[1].value
