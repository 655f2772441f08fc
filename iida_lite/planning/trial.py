"""One slide trial on an arm: plan -> execute -> measure, shared by Table II and the game.

A *trial* slides one object toward one goal:

1. **place** (``place``): the arm puts the object at a start (with its placement noise) and
   the camera locates it; the planner only ever sees that reading;
2. **plan**: a *chooser* ``(seen start (2,), goal (2,)) -> (action, predicted end (2,))``
   picks the push: CEM through a model (``model_chooser``), CEM through the simulator with the
   object's true parameters (``simulator_chooser``, the oracle), a random feasible action
   (``random_chooser``) or a given one (``given_action``: a student's);
3. **execute** (``execute``): the action is clipped into the arm's limits (CEM stays inside
   its box: at most rounding) and slid, optionally from an exact true start (two players
   sliding from one placement, as the game does);
4. **measure** (``outcome``): the true and detected ends against the goal, both misses and
   success within a radius, judged on the detected end (as a real camera would) or the true
   one.

``run_trial`` does all four and returns the trial's record (JSON values). Units: metres,
radians and metres per second throughout.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from iida_lite.planning.slides import (
    PlannerConfig,
    VelocityBox,
    plan_with_model,
    plan_with_simulator,
)

Chooser = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``(seen start (2,), goal (2,)) -> (action (2,) angle rad, velocity m/s; predicted end (2,)
m, NaN where the chooser predicts nothing)``."""

JUDGES = ("detected", "true")


def model_chooser(model: Any, context: np.ndarray, box: VelocityBox, planner: PlannerConfig,
                  prior: tuple[np.ndarray, np.ndarray] | None = None,
                  params: np.ndarray | None = None, seed: int = 0) -> Chooser:
    """CEM through ``model``'s prediction given ``context`` (N, point dim) of the object
    (``params`` (1, P): the true parameters, read by explicit identification only), inside
    ``box``, from the action ``prior`` ``(mean, std)`` in search coordinates (None: the box's
    centre and width)."""
    def choose(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        plan = plan_with_model(model, start[None], goal[None], context[None], box, planner,
                               *(prior or (None, None)), params=params, seed=seed)
        return plan.actions[0], plan.predicted_end[0]
    return choose


def simulator_chooser(probe: Callable[[np.ndarray, np.ndarray], np.ndarray], box: VelocityBox,
                      planner: PlannerConfig, prior: tuple[np.ndarray, np.ndarray] | None = None,
                      seed: int = 0) -> Chooser:
    """CEM through the simulator (``probe(start (2,), actions (K, 2)) -> ends (K, 2)``, the
    object's true parameters): the best a model could do under the arm's noise."""
    def choose(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        plan = plan_with_simulator(probe, start[None], goal[None], box, planner,
                                   *(prior or (None, None)), seed=seed)
        return plan.actions[0], plan.predicted_end[0]
    return choose


def random_chooser(limits: Any, rng: np.random.Generator) -> Chooser:
    """A random feasible action of ``limits`` (``SlideLimits``), drawn from ``rng``."""
    def choose(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return limits.sample(1, rng)[0], np.full(2, np.nan)
    return choose


def given_action(action: Sequence[float]) -> Chooser:
    """Always ``action`` (a student's choice); predicts nothing."""
    fixed = np.asarray(action, dtype=np.float64)

    def choose(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return fixed, np.full(2, np.nan)
    return choose


def place(robot: Any, start: np.ndarray) -> np.ndarray:
    """Put the object at ``start`` (m; the arm's placement noise applies) and return where the
    camera sees it (2,)."""
    robot.reset_object(start)
    return robot.observe_object()


def execute(robot: Any, action: np.ndarray, exact_start: np.ndarray | None = None) -> Any:
    """Slide ``action`` clipped into ``robot.limits`` (from exactly ``exact_start``, a true
    position, when given: no new placement noise); the ``SlideResult``."""
    if exact_start is not None:
        robot.place_exactly(exact_start)
    with warnings.catch_warnings():  # CEM stays inside the box: at most rounding
        warnings.simplefilter("ignore")
        act = robot.limits.clip(action)
    return robot.slide(act)


def outcome(end_true: Sequence[float], end_observed: Sequence[float], goal: Sequence[float],
            status: str, radius: float, judge: str = "detected") -> dict[str, Any]:
    """How a slide ended against ``goal`` (m): both misses (m), the judged miss ``miss_m``
    (``judge``: ``"detected"`` or ``"true"``) and success within ``radius`` (m) on the judged
    and on the true end (a slide whose status is not ``"ok"`` never succeeds)."""
    if judge not in JUDGES:
        raise ValueError(f"judge must be one of {list(JUDGES)}; got {judge!r}")
    goal = np.asarray(goal, dtype=np.float64)
    miss_true = float(np.linalg.norm(np.asarray(end_true, np.float64) - goal))
    miss_seen = float(np.linalg.norm(np.asarray(end_observed, np.float64) - goal))
    miss = miss_seen if judge == "detected" else miss_true
    ok = status == "ok"
    return {"miss_m": miss, "miss_true_m": miss_true, "miss_detected_m": miss_seen,
            "success": bool(ok and miss <= radius),
            "success_true": bool(ok and miss_true <= radius)}


def slide_record(res: Any, goal: np.ndarray, radius: float, judge: str = "detected"
                 ) -> dict[str, Any]:
    """A ``SlideResult``'s ends and status with their ``outcome`` against ``goal``."""
    true_end = np.asarray(res.meta.get("true_end_xy", res.end_xy), float)
    ends = {"end_true": true_end.tolist(), "end_observed": [float(v) for v in res.end_xy],
            "status": res.status}
    return {**ends, **outcome(ends["end_true"], ends["end_observed"], goal, res.status, radius,
                              judge)}


def run_trial(robot: Any, goal: np.ndarray, choose: Chooser, radius: float, *,
              start: np.ndarray | None = None, seen: np.ndarray | None = None,
              exact_start: np.ndarray | None = None, judge: str = "detected") -> dict[str, Any]:
    """One trial toward ``goal`` (m): place the object at ``start`` and look (or plan from
    ``seen``, an object already placed), choose, execute (from ``exact_start`` when given),
    measure. Returns ``{"start" (seen), "action", "predicted_end", "end_true",
    "end_observed", "status", "miss_m", "miss_true_m", "miss_detected_m", "success",
    "success_true"}``."""
    if (start is None) == (seen is None):
        raise ValueError("give either start (the arm places the object) or seen (it is placed)")
    seen = place(robot, start) if start is not None else np.asarray(seen, np.float64)
    action, predicted = choose(seen, goal)
    res = execute(robot, action, exact_start)
    return {"start": seen.tolist(), "action": [float(v) for v in action],
            "predicted_end": [float(v) for v in predicted],
            **slide_record(res, goal, radius, judge)}
