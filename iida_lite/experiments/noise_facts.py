"""What a noise preset does on the simulated arm, measured against the paper's stated facts.

The ``paper`` preset (``robot.catalogue.PAPER``) is sized from physical arguments, one per source
(its comments); this module measures what the sources add up to and compares it with the few
facts the paper lets us infer about its real table (issue 27), never with a method's result:

* **Repeat spread.** An identical slide repeated ``repeats`` times (the object put back on the
  same mark, the same action) ends within an RMS radius that should be 2-3 cm for a 25 cm
  slide, and grow with the slide's length. Measured for every test object at
  ``actions_per_object`` actions across its feasible range, from the start region's centre;
  the spread at 25 cm is read off a least-squares line of spread against length.
* **The oracle on cloth_hand_cube.** CEM through the true simulator (the object's true
  parameters, from the detected start) reaches goals taken from noisy slides of the object: the
  paper's best model reached 90-95 % of cloth_hand_cube's goals within 5 cm with a 2.3-2.7 cm mean
  miss, so the noise must let the best possible planner do at least that: >= 90 % and <= 2.7 cm.
  Trials start from fresh starts from which the goal is reachable (``fresh_start``) and are
  judged on the detected end, as Table II's are.

Numbers only come from simulations here; ``noise-facts`` prints them and writes a results file.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from iida_lite.experiments import paper
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.table2 import trial_start
from iida_lite.io import check_writable
from iida_lite.planning import CEMConfig, PlannerConfig, VelocityBox, plan_with_simulator
from iida_lite.planning.trial import slide_record
from iida_lite.progress import progress_bar
from iida_lite.robot import catalogue as cat
from iida_lite.robot.collect import CollectConfig, feasible_bounds, limits_from_bounds
from iida_lite.robot.contract import SlideAction
from iida_lite.robot.factory import make_robot
from iida_lite.robot.sim import SimSliderRobot

NOISE_FACTS_FORMAT = "iida-lite-noise-facts"
NOISE_FACTS_VERSION = 1
NOISE_FACTS_FILE = ResultsKind(NOISE_FACTS_FORMAT, NOISE_FACTS_VERSION, "noise facts")
"""The noise facts file kind (``results_file``): header, blocks, locked writes."""
load_noise_facts = NOISE_FACTS_FILE.load

SPREAD_TARGET_M = (0.02, 0.03)
"""RMS repeat spread of a 25 cm slide that the paper's facts imply, m (issue 27)."""
SPREAD_AT_M = 0.25
"""Slide length at which the spread target is read, m."""
ORACLE_SUCCESS_MIN = 90.0
"""cloth_hand_cube: the paper's best model reached 90-95 % of its goals within 5 cm, %."""
ORACLE_MISS_MAX_CM = 2.7
"""cloth_hand_cube: the paper's best models missed by 2.3-2.7 cm on average, cm."""


@dataclass(frozen=True)
class NoiseFactsConfig:
    """One measurement of a preset.

    Attributes:
        preset: the noise preset (``catalogue.NOISE_PRESETS``).
        task_version: the task (``catalogue.TASKS``).
        seed: the arm's seed (its fixed errors and its noise).
        objects: objects of the repeat study (None: every test object).
        actions_per_object, repeats: the repeat study's size.
        oracle_object, oracle_goals: the oracle study's object and number of goals (100: five
            times the paper's 20, so that the measured rate's standard error, about 3 points,
            is small beside the margin it is held to; with 20 the rate moved by 15 points
            between presets that differ in a source the oracle never meets).
        oracle_planner: CEM and retries of the oracle (as Table II's).
    """

    preset: str = "paper"
    task_version: int = 2
    seed: int = 0
    objects: tuple[str, ...] | None = None
    actions_per_object: int = 4
    repeats: int = 30
    oracle_object: str = "cloth_hand_cube"
    oracle_goals: int = 100
    oracle_planner: PlannerConfig = PlannerConfig(
        CEMConfig(population=64, elites=8, iterations=4, alpha=0.1), retries=1)

    def __post_init__(self) -> None:
        if self.preset not in cat.NOISE_PRESETS:
            raise ValueError(f"preset must be one of {sorted(cat.NOISE_PRESETS)}; got "
                             f"{self.preset!r}")
        cat.task_spec(self.task_version)
        for name in ("actions_per_object", "repeats", "oracle_goals"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (2 if name == "repeats"
                                                                      else 1):
                raise ValueError(f"{name} must be an int >= {2 if name == 'repeats' else 1}; "
                                 f"got {v!r}")
        if self.objects is not None:
            object.__setattr__(self, "objects", tuple(self.objects))

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["objects"] = None if self.objects is None else list(self.objects)
        return d


def _arm(config: NoiseFactsConfig) -> SimSliderRobot:
    return make_robot("sim", seed=config.seed, preset=config.preset, use_camera=False,
                      task_version=config.task_version, nthread=1)


def _box(robot: SimSliderRobot) -> tuple[VelocityBox, dict[str, Any]]:
    bounds = feasible_bounds(robot, CollectConfig())
    robot.set_limits(limits_from_bounds(robot.base_limits, bounds))
    return VelocityBox.from_limits(robot.limits), bounds


def repeat_spread(config: NoiseFactsConfig, progress: bool = True) -> list[dict[str, Any]]:
    """Every (object, action) of the repeat study: ``{"object", "action", "length_m",
    "spread_m", "ends" (R, 2)}``: the mean distance from the start to the detected ends, and
    their RMS distance from their own mean (m)."""
    robot = _arm(config)
    spec = robot.spec
    x0, x1, y0, y1 = spec.start_region
    start = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
    out = []
    with robot:
        names = config.objects or [o.name for o in robot.catalogue.split("test")]
        bar = progress_bar(total=len(names) * config.actions_per_object, desc="repeat slides",
                   disable=not progress, leave=False)
        for i, name in enumerate(names):
            robot.set_object(robot.object_named(name))
            robot.place_exactly(start)
            _, bounds = _box(robot)
            k = config.actions_per_object
            angles = np.linspace(cat.ANGLE_MIN, cat.ANGLE_MAX, k + 2)[1:-1]
            fractions = np.linspace(0.15, 0.95, k)
            for j, (angle, frac) in enumerate(zip(angles, fractions, strict=True)):
                v_hi = robot.limits.v_max(float(angle))
                action = SlideAction(float(angle), float(robot.limits.v_min
                                                         + frac * (v_hi - robot.limits.v_min)))
                ends, starts = [], []
                for r in range(config.repeats):
                    robot.reseed(i, j, r)
                    robot.reset_object(start)
                    res = robot.slide(action)
                    if res.status == "ok":
                        ends.append(res.end_xy)
                        starts.append(res.start_xy)
                ends_a = np.asarray(ends)
                if len(ends_a) >= 2:
                    spread = float(np.sqrt(np.mean(np.sum((ends_a - ends_a.mean(0)) ** 2, 1))))
                    length = float(np.mean(np.linalg.norm(ends_a - np.asarray(starts), axis=1)))
                else:
                    spread = length = float("nan")
                out.append({"object": name, "action": [action.angle, action.velocity],
                            "n_ok": len(ends), "length_m": length, "spread_m": spread,
                            "v_max": bounds["v_max"]})
                bar.update(1)
        bar.close()
    return out


def spread_line(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Least-squares line of RMS spread against slide length over the rows:
    ``{"slope", "intercept", "at_25cm_m", "spearman"}`` (m per m, m, m, -)."""
    ok = [r for r in rows if math.isfinite(r["spread_m"])]
    length = np.array([r["length_m"] for r in ok])
    spread = np.array([r["spread_m"] for r in ok])
    slope, intercept = np.polyfit(length, spread, 1)
    rho = float(stats.spearmanr(length, spread).statistic)
    return {"slope": float(slope), "intercept": float(intercept),
            "at_25cm_m": float(intercept + slope * SPREAD_AT_M), "spearman": rho,
            "length_range_m": [float(length.min()), float(length.max())]}


def oracle_study(config: NoiseFactsConfig, progress: bool = True) -> dict[str, Any]:
    """The oracle on ``config.oracle_object``: goals are the detected ends of noisy random
    feasible slides from random starts; each trial puts the object at a fresh start, plans
    with CEM through ``probe`` from the detected start and slides. Returns ``{"trials": [...],
    "success", "success_true", "mean_miss_cm", "mean_miss_true_cm"}`` (detected end: judged as
    Table II judges)."""
    robot = _arm(config)
    trials = []
    with robot:
        robot.set_object(robot.object_named(config.oracle_object))
        box, _ = _box(robot)
        goals, goal_starts = [], []
        for g in range(config.oracle_goals):  # the "collected" slides whose ends are goals
            robot.reseed(99, g)
            robot.reset_object(None)
            rng = np.random.default_rng([config.seed, 99, g])
            while True:
                res = robot.slide(SlideAction(*robot.limits.sample(1, rng)[0]))
                if res.status == "ok":
                    goals.append(res.end_xy)
                    goal_starts.append(np.asarray(res.meta["true_start_xy"]))
                    break
                robot.reset_object(None)
        for g, goal in enumerate(progress_bar(goals, desc="oracle", disable=not progress,
                                      leave=False)):
            robot.reseed(98, g)
            at, fresh = trial_start(robot, goal, goal_starts[g],
                                    np.random.default_rng([config.seed, 98, g]))
            robot.reset_object(at)
            start = robot.observe_object()
            plan = plan_with_simulator(robot.probe, start[None], goal[None], box,
                                       config.oracle_planner, seed=g)
            res = robot.slide(robot.limits.clip(plan.actions[0]))
            out = slide_record(res, goal, paper.SUCCESS_RADIUS_M, "detected")
            trials.append({"goal": goal.tolist(), "start": start.tolist(),
                           "fresh_start": fresh, "action": plan.actions[0].tolist(),
                           "predicted_miss_m": float(plan.predicted_miss[0]),
                           **{k: out[k] for k in ("status", "miss_m", "miss_true_m", "success",
                                                  "success_true")}})
    return {"trials": trials,
            "success": 100 * float(np.mean([t["success"] for t in trials])),
            "success_true": 100 * float(np.mean([t["success_true"] for t in trials])),
            "mean_miss_cm": 100 * float(np.mean([t["miss_m"] for t in trials])),
            "mean_miss_true_cm": 100 * float(np.mean([t["miss_true_m"] for t in trials]))}


def verdicts(line: dict[str, float], oracle: dict[str, Any]) -> dict[str, bool]:
    """The issue's calibration facts, each True or False."""
    lo, hi = SPREAD_TARGET_M
    return {"spread_at_25cm_in_2_3cm": bool(lo <= line["at_25cm_m"] <= hi),
            "spread_grows_with_length": bool(line["slope"] > 0 and line["spearman"] > 0),
            "oracle_success_ge_90": bool(oracle["success"] >= ORACLE_SUCCESS_MIN),
            "oracle_mean_miss_le_2p7cm": bool(oracle["mean_miss_cm"] <= ORACLE_MISS_MAX_CM)}


def run_noise_facts(config: NoiseFactsConfig, path: str | Path | None = None,
                    progress: bool = True, command: str | None = None) -> dict[str, Any]:
    """Measure ``config`` and write it to ``path`` (if given). Returns ``{"format", "version",
    "config", "command", ..., "repeats": [...], "spread_line": {...}, "oracle": {...},
    "verdicts": {...}, "wall_time_s"}``."""
    if path is not None:
        path = Path(path)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder; the results file needs a file name")
        check_writable(path.parent, "results")
    t0 = time.perf_counter()
    rows = repeat_spread(config, progress)
    line = spread_line(rows)
    oracle = oracle_study(config, progress)
    res = {**NOISE_FACTS_FILE.new(command, config.to_json()),
           "noise": cat.NOISE_PRESETS[config.preset].describe(), "repeats": rows,
           "spread_line": line, "oracle": oracle, "verdicts": verdicts(line, oracle),
           "wall_time_s": round(time.perf_counter() - t0, 1)}
    if path is not None:
        NOISE_FACTS_FILE.save(path, res)
    return res


def render_noise_facts(res: dict[str, Any]) -> str:
    """The measured facts beside the targets, with a verdict per fact."""
    cfg, line, o, v = res["config"], res["spread_line"], res["oracle"], res["verdicts"]
    mark = {True: "yes", False: "NO"}
    lo, hi = SPREAD_TARGET_M
    lines = [f"Noise facts: preset {cfg['preset']!r}, task v{cfg['task_version']}, arm seed "
             f"{cfg['seed']} ({len(res['repeats'])} slides x {cfg['repeats']} repeats; oracle "
             f"on {cfg['oracle_object']}, {len(o['trials'])} goals)",
             f"  repeat spread (RMS radius) at {100 * SPREAD_AT_M:.0f} cm: "
             f"{100 * line['at_25cm_m']:.2f} cm (target {100 * lo:.0f}-{100 * hi:.0f} cm): "
             f"{mark[v['spread_at_25cm_in_2_3cm']]}",
             f"  spread grows with length: slope {100 * line['slope']:.2f} cm per m, Spearman "
             f"{line['spearman']:.2f} over {100 * line['length_range_m'][0]:.0f}-"
             f"{100 * line['length_range_m'][1]:.0f} cm slides: "
             f"{mark[v['spread_grows_with_length']]}",
             f"  oracle success within 5 cm (detected end): {o['success']:.1f}% (true end "
             f"{o['success_true']:.1f}%; target >= {ORACLE_SUCCESS_MIN:.0f}%): "
             f"{mark[v['oracle_success_ge_90']]}",
             f"  oracle mean miss: {o['mean_miss_cm']:.2f} cm (true end "
             f"{o['mean_miss_true_cm']:.2f} cm; target <= {ORACLE_MISS_MAX_CM} cm): "
             f"{mark[v['oracle_mean_miss_le_2p7cm']]}"]
    return "\n".join(lines)


__all__ = ["NoiseFactsConfig", "load_noise_facts", "oracle_study", "render_noise_facts",
           "repeat_spread", "run_noise_facts", "spread_line", "verdicts"]
