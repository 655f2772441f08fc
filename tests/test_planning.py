"""CEM finds known optima, stays inside its bounds, is deterministic; slide planning through a
model and through the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from iida_lite.models import DynamicsModel
from iida_lite.planning import (
    CEMConfig,
    PlannerConfig,
    VelocityBox,
    cem,
    plan_with_model,
    plan_with_simulator,
)

LOW, HIGH = torch.tensor([-2.0, -1.0, 0.0]), torch.tensor([2.0, 3.0, 1.0])


def test_cem_finds_the_optimum_of_a_shifted_quadratic():
    target = torch.tensor([0.7, 2.1, 0.25], dtype=torch.float64)
    best, c = cem(lambda x: ((x - target) ** 2).sum(-1), LOW, HIGH, population=300, elites=30,
                  iterations=25, alpha=0.1, seed=0, min_std=1e-6)
    assert torch.allclose(best, target, atol=1e-3) and float(c) < 1e-5


def test_cem_finds_an_optimum_on_a_bound():
    target = torch.tensor([5.0, -3.0, 0.5], dtype=torch.float64)  # outside in two dimensions
    best, _ = cem(lambda x: ((x - target) ** 2).sum(-1), LOW, HIGH, population=300, elites=30,
                  iterations=40, alpha=0.0, seed=1, min_std=1e-6)
    assert abs(float(best[0]) - 2.0) < 1e-6 and abs(float(best[1]) + 1.0) < 1e-6  # on the bounds
    assert abs(float(best[2]) - 0.5) < 1e-3


def test_cem_is_batched_over_goals_deterministic_and_never_leaves_the_box():
    goals = torch.tensor([[1.0, 0.0, 0.9], [-1.5, 2.5, 0.1]], dtype=torch.float64)

    def cost(x):  # (G, P, d) -> (G, P)
        return ((x - goals[:, None]) ** 2).sum(-1)

    mean = torch.zeros(2, 3, dtype=torch.float64)
    std = torch.full((2, 3), 3.0, dtype=torch.float64)  # wide: many draws fall outside
    a = cem(cost, LOW, HIGH, mean, std, population=100, elites=10, iterations=15, alpha=0.1,
            seed=3, return_history=True)
    b = cem(cost, LOW, HIGH, mean, std, population=100, elites=10, iterations=15, alpha=0.1,
            seed=3)
    assert a[0].shape == (2, 3) and a[1].shape == (2,)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert torch.allclose(a[0], goals, atol=2e-2)
    for x, c in a[2]:
        assert x.shape == (2, 100, 3) and c.shape == (2, 100)
        assert bool(((x >= LOW) & (x <= HIGH)).all())
    c = cem(cost, LOW, HIGH, mean, std, population=100, elites=10, iterations=15, alpha=0.1,
            seed=4)
    assert not torch.equal(a[0], c[0])


def test_nan_costs_count_as_the_worst_and_bad_settings_are_refused():
    target = torch.tensor([1.0, 1.0, 0.5], dtype=torch.float64)

    def cost(x):
        c = ((x - target) ** 2).sum(-1)
        return torch.where(x[:, 0] < 0, torch.full_like(c, math.nan), c)  # NaN on half the box

    best, value = cem(cost, LOW, HIGH, population=200, elites=20, iterations=10, seed=0)
    assert float(best[0]) >= 0 and math.isfinite(float(value))
    for kw, match in (({"elites": 1}, "at least 2"), ({"elites": 300}, "cannot exceed"),
                      ({"alpha": 1.0}, "alpha"), ({"population": 0}, "population")):
        with pytest.raises(ValueError, match=match):
            cem(cost, LOW, HIGH, **{"population": 200, "elites": 20, **kw})
    with pytest.raises(ValueError, match="low < high"):
        cem(cost, HIGH, LOW)
    with pytest.raises(ValueError, match="at least 2"):
        CEMConfig(elites=1)


BOX = VelocityBox(math.pi / 4, 3 * math.pi / 4, 0.2, (math.pi / 4, 3 * math.pi / 4), (0.6, 1.0))


def test_the_search_box_maps_onto_feasible_actions_only():
    u = torch.tensor([[math.pi / 4, 0.0], [math.pi / 4, 1.0], [math.pi / 2, 1.0],
                      [3 * math.pi / 4, 0.5]], dtype=torch.float64)
    a = BOX.to_action(u)
    assert torch.allclose(a[:, 1], torch.tensor([0.2, 0.6, 0.8, 0.6], dtype=torch.float64))
    assert torch.allclose(BOX.to_search(a), u)
    u = torch.as_tensor(np.random.default_rng(0).uniform([BOX.angle_min, 0.0],
                                                         [BOX.angle_max, 1.0], size=(500, 2)))
    acts = BOX.to_action(u).numpy()
    vmax = np.interp(acts[:, 0], BOX.v_max_angles, BOX.v_max_values)
    assert np.all((acts[:, 1] >= 0.2 - 1e-12) & (acts[:, 1] <= vmax + 1e-12))
    with pytest.raises(ValueError, match="v_min"):
        VelocityBox(0.0, 1.0, 2.0, (0.0,), (1.0,))


class LinearSlide(torch.nn.Module):
    """A stand-in dynamics model: s' = s + (k v) (cos angle, sin angle), k from the context."""

    device = torch.device("cpu")
    predict_candidates = DynamicsModel.predict_candidates  # repeats the batch, calls predict

    def predict(self, batch):
        k = batch.context[:, :, 5].mean(dim=1, keepdim=True) if batch.n_context else 1.0
        d = torch.stack([torch.cos(batch.a[:, 0]), torch.sin(batch.a[:, 0])], dim=1)
        return batch.s + k * batch.a[:, 1:2] * d


def test_the_velocity_bound_matches_the_robot_limits_between_and_beyond_the_knots():
    from iida_lite.robot import SlideLimits

    knots, values = (0.9, 1.3, 1.9, 2.2), (0.5, 0.9, 0.7, 0.95)
    limits = SlideLimits(math.pi / 4, 3 * math.pi / 4, 0.3, knots, values, 0.15, 10.0, 0.075,
                         0.015, (-0.6, 0.6, -0.45, 0.45), (-0.75, 0.75, -0.6, 0.6))
    box = VelocityBox.from_limits(limits)
    angles = np.linspace(math.pi / 4, 3 * math.pi / 4, 101)
    ours = box.v_max(torch.as_tensor(angles)).numpy()
    assert np.allclose(ours, limits.v_max(angles), atol=1e-12)


def test_planning_through_a_model_hits_reachable_goals_and_retries_unreachable_ones():
    starts = np.array([[0.0, 0.0], [0.2, -0.1], [-0.1, 0.1]])
    goals = np.array([[0.0, 0.5], [0.0, 0.2], [0.0, 5.0]])  # the last is out of reach
    ctx = np.zeros((3, 4, 6))
    ctx[:, :, 5] = np.array([1.0, 0.5, 1.0])[:, None]  # each goal's own gain k
    cfg = PlannerConfig(CEMConfig(population=200, elites=20, iterations=8), retries=2)
    plans = plan_with_model(LinearSlide(), starts, goals, ctx, BOX, cfg, seed=0,
                            keep_history=True)
    assert plans.actions.shape == (3, 2) and np.all(plans.predicted_miss[:2] < 5e-3)
    k = ctx[:, 0, 5]
    d = np.stack([np.cos(plans.actions[:, 0]), np.sin(plans.actions[:, 0])], axis=1)
    truth = starts + k[:, None] * plans.actions[:, 1:2] * d  # each goal with its start and k
    assert np.allclose(truth[:2], plans.predicted_end[:2], atol=1e-5)
    assert np.all(np.linalg.norm(truth[:2] - goals[:2], axis=1) < 5e-3)
    assert plans.searches.tolist() == [1, 1, 3]  # only the unreachable goal was retried
    assert len(plans.history) == 3 and plans.history[0][0].shape == (200, 2)
    again = plan_with_model(LinearSlide(), starts, goals, ctx, BOX, cfg, seed=0)
    assert np.array_equal(plans.actions, again.actions)


def test_the_oracle_plans_through_the_simulator_it_is_given():
    def probe(start, actions):
        d = np.stack([np.cos(actions[:, 0]), np.sin(actions[:, 0])], axis=1)
        return start + 0.5 * actions[:, 1:2] * d

    plans = plan_with_simulator(probe, np.zeros((2, 2)), np.array([[0.1, 0.3], [0.0, 0.38]]),
                                BOX, PlannerConfig(CEMConfig(100, 10, 8)), seed=0)
    assert np.all(plans.predicted_miss < 5e-3)
