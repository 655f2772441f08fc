"""Table II on the simulated arm: slide every unseen test object to goals with CEM.

The paper's protocol, on the shipped simulated collection of the course's task version
(``robot.dataset.ROBOT_LOG``; ``data/robot/README.md``):

* **Goals.** For every test object, the end positions of its collected slides (20; 14 of
  tupperware_8oz in task version 2, as the paper's rates imply), fixed for every method.
* **Trial** ``j`` of an object: the arm puts the object at a fresh start (``start="fresh"``,
  the default: drawn per (object, goal) from the start region so that the goal is reachable
  from it in the nominal simulator, ``SimSliderRobot.fresh_start``; the goal slide's own start
  where no start is, or with ``start="goal_slide"``, the first protocol), with the preset's
  placement noise, and the camera locates it; the model gets ``N = 4`` of the object's
  *other* collected slides as context (drawn from a generator seeded by the training seed, the
  object and ``j``: the same draws for every method); CEM picks the action
  (``iida_lite.planning``), searching inside the object's measured feasible velocities and
  starting from the mean and std of the training actions; the arm executes it (the preset's
  noise, camera on).
* **Success**: the object stops within 5 cm of the goal, judged on the *detected* end as a
  real camera would (``judge="detected"``; ``"true"`` judges the simulator's end); both misses
  are recorded.
* **Rows.** Every Table I method (models of ``table1 --task robot_slide``: the same settings give
  the same cache entries), 3 training seeds; two reference rows: the **oracle**, CEM through
  the simulator with the object's true parameters from the detected start (the best a model
  could do under the execution and table noise: the identification ceiling), and **random**
  feasible actions.
* **Context size.** The IIDA encoders (trained with 4 points) also run with ``N`` = 0, 2, 8 on
  the first seed.

The arm is the collection's cell (its calibration error, tilt and friction field, from the
log's robot seed) with noise of its own. Before every trial the arm's noise streams restart
from (training seed, object, trial), so
every row meets the same placement, execution and detection noise trial by trial (paired
comparisons), whatever happened in earlier trials; CEM's own draws are seeded the same way. The
planner works from the camera's first look at the object; ``slide`` looks again and places the
push from that second reading, as a real arm would.

The results file is written after every (row, seed, N) block and resumes from it.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import ArgumentError, file, is_int, number
from iida_lite.checks import seeds as check_seeds
from iida_lite.data.context import ContextDataset
from iida_lite.experiments import paper
from iida_lite.experiments.results import shipped_files
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import task_datasets
from iida_lite.io import check_writable, file_header, read_json_file, update_json
from iida_lite.planning import (
    CEMConfig,
    PlannerConfig,
    VelocityBox,
    action_prior,
    plan_with_model,
    plan_with_simulator,
)
from iida_lite.progress import progress_bar
from iida_lite.robot.catalogue import NOISE_PRESETS, default_limits, task_spec
from iida_lite.robot.collect import limits_from_bounds
from iida_lite.robot.dataset import ROBOT_LOG
from iida_lite.robot.factory import make_robot
from iida_lite.robot.log import read_log
from iida_lite.robot.sim import SimSliderRobot
from iida_lite.train.cached import cached_model_path, train_method

TABLE2_FORMAT = "iida-lite-table2"
TABLE2_VERSION = 1
REFERENCE_ROWS: tuple[str, ...] = ("oracle", "random")
"""Rows that are not models: CEM through the true simulator, and random feasible actions."""
EASY_ARM = "v1"
"""The folder (inside ``data/results/``) of the robot results of task version 1 under the
``realistic`` preset (the "easy arm", where every IIDA encoder and the oracle saturate), kept
beside the course's task so that a reader sees what the ``paper`` preset's noise and the wider
task do to every method (``data/results/v1/README.md``)."""


def shipped_table2() -> list[tuple[Path, str]]:
    """The shipped Table II files, each with what it is: the course's task (``data/results/``)
    first, then the easy arm (``data/results/<EASY_ARM>/``)."""
    return ([(p, "the course's task") for p in shipped_files("table2-*.json")]
            + [(p, "the easy arm") for p in shipped_files(f"{EASY_ARM}/table2-*.json")])


@dataclass(frozen=True)
class TableIIConfig:
    """One Table II experiment.

    Attributes:
        methods: Table I methods (their models are trained or loaded as ``table1`` does).
        seeds: training seeds (each also seeds its context draws and the arm's noise).
        scale: the models' ``ExperimentConfig`` scale (``"cpu"``: the paper's 10 000 steps).
        n_context: context points of the table (the paper's robot models: 4).
        sweep_methods, sweep_sizes: methods run again with other context sizes (first seed).
        goals_per_object: goals per test object (None: every collected slide: 20, 14 of
            tupperware_8oz in task version 2).
        objects: test objects (None: all ten).
        preset, use_camera: the simulated arm's noise preset (None: the task's
            ``default_preset``) and camera.
        start: ``"fresh"``: every trial starts from a fresh start, drawn per (object, goal)
            from the start region such that the goal is reachable from it in the nominal
            simulator (``SimSliderRobot.fresh_start``; the same for every row and seed; the
            goal slide's own start where none is); ``"goal_slide"``: from the goal slide's own
            start (the first protocol).
        judge: success judged on the ``"detected"`` end (as a real camera would) or the
            ``"true"`` one; both misses are recorded.
        planner: CEM and retries of the model rows.
        oracle_planner: CEM and retries of the oracle (each candidate is one simulation).
        steps: training steps override (None: the scale's), as ``table1 --steps``.
        device: as ``ExperimentConfig``.
    """

    methods: tuple[str, ...] = paper.METHODS
    seeds: tuple[int, ...] = (0, 1, 2)
    scale: str = "cpu"
    n_context: int = 4
    sweep_methods: tuple[str, ...] = paper.IIDA
    sweep_sizes: tuple[int, ...] = (0, 2, 8)
    goals_per_object: int | None = None
    objects: tuple[str, ...] | None = None
    preset: str | None = None
    use_camera: bool = True
    start: str = "fresh"
    judge: str = "detected"
    planner: PlannerConfig = field(default_factory=lambda: PlannerConfig(
        CEMConfig(population=200, elites=20, iterations=5, alpha=0.1), retries=2))
    oracle_planner: PlannerConfig = field(default_factory=lambda: PlannerConfig(
        CEMConfig(population=64, elites=8, iterations=4, alpha=0.1), retries=1))
    steps: int | None = None
    device: str = "auto"

    def __post_init__(self) -> None:
        for name in ("methods", "seeds", "sweep_methods", "sweep_sizes"):
            object.__setattr__(self, name, tuple(dict.fromkeys(getattr(self, name))))
        if self.objects is not None:
            object.__setattr__(self, "objects", tuple(self.objects))
        self.experiment()  # validates methods, seeds, scale, steps and device
        bad = [m for m in self.sweep_methods if m not in self.methods]
        if bad:
            raise ValueError(f"sweep_methods {bad} are not among methods {list(self.methods)}")
        for n in (self.n_context, *self.sweep_sizes):
            if not is_int(n) or not 0 <= n <= 19:
                raise ValueError(f"context sizes must be ints in [0, 19] (an object has 20 "
                                 f"slides, one is the goal); got {n!r}")
        if self.goals_per_object is not None and (not is_int(self.goals_per_object) or not
                                                  1 <= self.goals_per_object <= 20):
            raise ValueError(f"goals_per_object must be None or an int in [1, 20]; got "
                             f"{self.goals_per_object!r}")
        if self.preset is None:
            object.__setattr__(self, "preset", task_spec().default_preset)
        if self.preset not in NOISE_PRESETS:
            raise ValueError(f"preset must be one of {sorted(NOISE_PRESETS)}; got "
                             f"{self.preset!r}")
        if self.start not in ("fresh", "goal_slide"):
            raise ValueError(f"start must be 'fresh' or 'goal_slide'; got {self.start!r}")
        if self.judge not in ("detected", "true"):
            raise ValueError(f"judge must be 'detected' or 'true'; got {self.judge!r}")

    def experiment(self) -> ExperimentConfig:
        """The Table I configuration whose models this table uses."""
        return ExperimentConfig(task="robot_slide", methods=self.methods, seeds=self.seeds,
                                scale=self.scale, n_context=self.n_context, steps=self.steps,
                                device=self.device)

    def blocks(self) -> list[tuple[str, int, int]]:
        """Every ``(row, seed, N)`` block, in the order they run."""
        out = [(m, s, self.n_context) for s in self.seeds for m in (*self.methods,
                                                                     *REFERENCE_ROWS)]
        out += [(m, self.seeds[0], n) for m in self.sweep_methods for n in self.sweep_sizes
                if n != self.n_context]
        return out

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    def extends(self, recorded: dict[str, Any]) -> bool:
        """Whether a file of the ``recorded`` configuration (``to_json``) may hold this one's
        blocks: equal, or equal but for a context sweep that adds methods or sizes (its old
        blocks stay valid: the same rows, seeds, goals and noise)."""
        mine = self.to_json()
        if recorded == mine:
            return True
        rest = {k for k in mine if k not in ("sweep_methods", "sweep_sizes")}
        if set(recorded) != set(mine) or any(recorded[k] != mine[k] for k in rest):
            return False
        old_methods = set(recorded["sweep_methods"])
        return old_methods <= set(self.sweep_methods) and (  # no old sweep: any sizes
            not old_methods or set(recorded["sweep_sizes"]) <= set(self.sweep_sizes))


def _key(row: str, seed: int, n: int) -> str:
    return f"{row}/{seed}/{n}"


@dataclass
class TestObjects:
    """The test objects of a Table II run: their slides (``test``), names, each object's
    feasible-action box, the CEM prior ``(mean, std)`` of the training actions in search
    coordinates, the catalogue seed, the measured velocity bounds, the log's task version, the
    collection arm's seed (its cell: calibration, tilt and friction field) and the trials'
    fresh starts ``{(object index, goal index): (start, fresh)}`` (filled as they
    are drawn)."""

    test: ContextDataset
    objects: list[str]
    boxes: dict[str, VelocityBox]
    prior: tuple[np.ndarray, np.ndarray]
    catalogue_seed: int
    bounds: dict[str, dict[str, Any]]
    task_version: int = 1
    cell_seed: int = 0
    starts: dict[tuple[int, int], tuple[np.ndarray, bool]] = field(default_factory=dict)


def prepare_objects(config: TableIIConfig, data: dict[str, ContextDataset]) -> TestObjects:
    log = read_log(ROBOT_LOG)
    bounds = log.bounds()
    base = default_limits()
    test, train = data["test"], data["train"]
    names = list(test.meta["object_names"])
    if config.objects is not None:
        unknown = [o for o in config.objects if o not in names]
        if unknown:
            raise ValueError(f"unknown test objects {unknown}; the test objects are {names}")
        names = [o for o in names if o in config.objects]
    every = set(test.meta["object_names"]) | set(train.meta["object_names"])
    boxes = {o: VelocityBox.from_limits(limits_from_bounds(base, bounds[o])) for o in every}
    train_names = train.meta["object_names"]
    prior = action_prior([train.actions[train.env_ids == e] for e in range(train.n_envs)],
                         [boxes[train_names[e]] for e in range(train.n_envs)])
    seed = log.header.get("robot", {}).get("catalogue_seed", 0)
    return TestObjects(test, names, boxes, prior, int(seed), bounds,
                       task_version=int(log.header.get("task_version", 1)),
                       cell_seed=int(log.header.get("robot", {}).get("seed", 0)))


def trial_start(robot: SimSliderRobot, goal: np.ndarray, own: np.ndarray,
                rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """Where a trial toward ``goal`` starts: a fresh start from which the goal is reachable
    (``SimSliderRobot.fresh_start``, drawn from ``rng``) and True, or the goal slide's own start
    ``own`` and False where no start reaches it."""
    try:
        return robot.fresh_start(goal, rng), True
    except ValueError:
        return np.asarray(own, dtype=np.float64), False


def slide_outcome(res: Any, goal: np.ndarray, judge: str = "detected") -> dict[str, Any]:
    """How a slide ``res`` (a ``SlideResult``) ended against ``goal`` (m): its status, true and
    detected ends, both misses (m), the judged miss ``miss_m`` (``judge``: ``"detected"`` or
    ``"true"``) and success within ``paper.SUCCESS_RADIUS_M`` on the judged and the true end."""
    true_end = np.asarray(res.meta.get("true_end_xy", res.end_xy), float)
    miss_true = float(np.linalg.norm(true_end - goal))
    miss_seen = float(np.linalg.norm(np.asarray(res.end_xy, float) - goal))
    miss = miss_seen if judge == "detected" else miss_true
    ok = res.status == "ok"
    return {"end_true": true_end.tolist(), "end_observed": [float(v) for v in res.end_xy],
            "status": res.status, "miss_m": miss, "miss_true_m": miss_true,
            "miss_detected_m": miss_seen,
            "success": bool(ok and miss <= paper.SUCCESS_RADIUS_M),
            "success_true": bool(ok and miss_true <= paper.SUCCESS_RADIUS_M)}


def _trials(config: TableIIConfig, task: TestObjects, row: str, seed: int, n: int,
            model: Any, progress: bool) -> list[dict[str, Any]]:
    """Run one (row, seed, N) block of trials on a fresh simulated arm."""
    test = task.test
    points = test.points()
    names = list(test.meta["object_names"])
    out = []
    robot = make_robot("sim", seed=1000 + seed, preset=config.preset,
                       use_camera=config.use_camera, catalogue_seed=task.catalogue_seed,
                       nthread=1, task_version=task.task_version, cell_seed=task.cell_seed)
    total = sum(len(np.flatnonzero(test.env_ids == names.index(o))[:config.goals_per_object])
                for o in task.objects)
    bar = progress_bar(total=total, desc=f"Table II {row} seed {seed} N={n}", disable=not progress,
               leave=False)
    with robot:
        for name in task.objects:
            e = names.index(name)
            obj = robot.catalogue.get(name)
            robot.set_object(obj)
            box = task.boxes[name]
            robot.set_limits(limits_from_bounds(robot.base_limits, task.bounds[name]))
            idx = np.flatnonzero(test.env_ids == e)[:config.goals_per_object]
            for j, q in enumerate(idx):
                rng = np.random.default_rng([seed, e, j])
                others = np.flatnonzero(test.env_ids == e)
                others = others[others != q]
                ctx = points[rng.choice(others, size=n, replace=False)]
                goal = test.next_states[q].astype(np.float64)
                own = test.states[q].astype(np.float64)
                if config.start == "fresh" and (e, j) not in task.starts:
                    # one start per goal, for every row and seed
                    task.starts[(e, j)] = trial_start(robot, goal, own,
                                                      np.random.default_rng([e, j, 3]))
                start_at, fresh = task.starts.get((e, j), (own, False))
                robot.reseed(e, j)  # every row meets this trial's noise, whatever came before
                robot.reset_object(start_at)
                start = robot.observe_object()
                cem_seed = int(np.random.SeedSequence([seed, e, j]).generate_state(1)[0])
                predicted = np.full(2, np.nan)
                if row == "random":
                    action = robot.limits.sample(1, np.random.default_rng(
                        int(rng.integers(2**31))))[0]
                elif row == "oracle":
                    plan = plan_with_simulator(robot.probe, start[None], goal[None], box,
                                               config.oracle_planner, *task.prior,
                                               seed=cem_seed)
                    action, predicted = plan.actions[0], plan.predicted_end[0]
                else:
                    params = None if test.params is None else test.params[[e]]
                    plan = plan_with_model(model, start[None], goal[None], ctx[None], box,
                                           config.planner, *task.prior, params=params,
                                           seed=cem_seed)
                    action, predicted = plan.actions[0], plan.predicted_end[0]
                with warnings.catch_warnings():  # CEM stays inside the box: at most rounding
                    warnings.simplefilter("ignore")
                    act = robot.limits.clip(action)
                res = robot.slide(act)
                out.append({"object": name, "goal_index": int(j), "start": start.tolist(),
                            "fresh_start": bool(fresh), "goal": goal.tolist(),
                            "action": [float(v) for v in action],
                            "predicted_end": [float(v) for v in predicted],
                            **slide_outcome(res, goal, config.judge)})
                bar.update(1)
    bar.close()
    return out


def load_table2(path: str | Path) -> dict[str, Any]:
    """A Table II results file (format and version checked)."""
    return read_json_file(path, TABLE2_FORMAT, TABLE2_VERSION, "Table II")


def run_table2(config: TableIIConfig, path: str | Path, progress: bool = True,
               command: str | None = None, cache: bool = True,
               only_seeds: tuple[int, ...] | None = None,
               wait_for_models: float = 0.0) -> dict[str, Any]:
    """Run (or resume) Table II, writing ``path`` after every (row, seed, N) block.

    ``only_seeds`` runs only the blocks of those seeds (several processes may fill one file:
    every block is added under the file's lock, and a block another process finished is
    skipped). ``wait_for_models`` (s, a finite number >= 0): run first the blocks whose models
    are already in the cache, and wait up to that long for the others (trained by another
    process, e.g. a ``table1`` run) before training them here.

    Returns ``{"format", "version", "config", "command", "versions", "created", "blocks":
    {"row/seed/N": {"trials": [...], "wall_time_s"}}, "wall_time_s"}``; every trial records the
    object, goal, observed start, action, predicted and true end, status, miss (m) and success.
    Bad arguments (``path`` a folder, a negative ``wait_for_models``, ``only_seeds`` not among
    the seeds) raise ``ArgumentError`` (a ``ValueError``) before anything is built or written.
    """
    path = file("path", path)  # a folder is refused: the results file needs a file name
    number("wait_for_models", wait_for_models, low=0.0)
    if only_seeds is not None:
        only_seeds = check_seeds("only_seeds", only_seeds)
        if not set(only_seeds) <= set(config.seeds):
            raise ArgumentError(f"only_seeds {list(only_seeds)} must be among the seeds "
                                f"{list(config.seeds)}")
    check_writable(path.parent, "results")
    header = {**file_header(TABLE2_FORMAT, TABLE2_VERSION, command, config.to_json()),
              "blocks": {}, "wall_time_s": 0.0}
    res = load_table2(path) if path.exists() else header
    if not config.extends(res["config"]):
        raise ValueError(f"{path} holds a Table II of another configuration (only a context "
                         "sweep may be added to a file); use another path")
    exp = config.experiment()
    data = task_datasets("robot_slide", config.scale, 0, progress)
    task = prepare_objects(config, data)
    header["task_version"] = task.task_version
    models: dict[tuple[str, int], Any] = {}
    val_mse: dict[tuple[str, int], float] = {}
    queue = [b for b in config.blocks() if only_seeds is None or b[1] in only_seeds]
    waited = 0.0
    while queue:
        row, seed, n = queue.pop(0)
        key = _key(row, seed, n)
        if path.exists():
            res = load_table2(path)
        if key in res["blocks"]:
            continue
        if wait_for_models and row not in REFERENCE_ROWS and (row, seed) not in models:
            cfg = exp.train_config(row, seed)
            ready = cached_model_path(row, data["train"], data["val"], cfg, seed,
                                      exp.method_overrides(row)).exists()
            if not ready and waited < wait_for_models:
                queue.append((row, seed, n))  # another process is training it: later
                if all(r not in REFERENCE_ROWS and (r, s) not in models for r, s, _ in queue):
                    time.sleep(30.0)
                    waited += 30.0
                continue
        t0 = time.perf_counter()
        model = None
        if row not in REFERENCE_ROWS:
            if (row, seed) not in models:
                cfg = exp.train_config(row, seed).replace(progress=progress)
                trained = train_method(row, data["train"], data["val"], cfg, seed,
                                       exp.method_overrides(row), cache=cache)
                models[(row, seed)] = trained.model
                val_mse[(row, seed)] = float(trained.best_val_mse)
            model = models[(row, seed)]
        trials = _trials(config, task, row, seed, n, model, progress)
        block = {"trials": trials, "wall_time_s": round(time.perf_counter() - t0, 1)}
        if (row, seed) in val_mse:
            block["val_mse"] = val_mse[(row, seed)]

        def add(old: Any, key: str = key, block: dict = block) -> dict[str, Any]:
            cur = header if old is None else old
            if not config.extends(cur["config"]):
                raise ValueError(f"{path} holds a Table II of another configuration")
            if cur["config"] != config.to_json():  # a sweep added: the file says so
                cur.setdefault("extended", []).append(
                    {"time": time.strftime("%Y-%m-%d %H:%M:%S"), "command": command,
                     "sweep_methods": list(config.sweep_methods),
                     "sweep_sizes": list(config.sweep_sizes)})
                cur["config"] = config.to_json()
            if key not in cur["blocks"]:
                cur["blocks"][key] = block
                cur["wall_time_s"] = round(cur.get("wall_time_s", 0.0) + block["wall_time_s"],
                                           1)
            cur["updated"] = time.strftime("%Y-%m-%d %H:%M:%S")
            return cur

        res = update_json(path, add)
        if progress:
            rate = np.mean([t["success"] for t in trials])
            print(f"Table II {row} seed {seed} N={n}: success {100 * rate:.1f}% "
                  f"({block['wall_time_s']:.0f} s)")
    return res


# ---------------------------------------------------------------------- reading the table
def _trial_matrix(res: dict[str, Any], row: str, n: int, seeds: list[int] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]], list[int]]:
    """``(success (S, T), miss (S, T), goals, seeds)`` of one row at context size ``n`` over
    the seeds present (of ``seeds``, default all), trials aligned by (object, goal index)."""
    seeds = [s for s in (res["config"]["seeds"] if seeds is None else seeds)
             if _key(row, s, n) in res["blocks"]]
    if not seeds:
        return np.zeros((0, 0)), np.zeros((0, 0)), [], []
    goals = [(t["object"], t["goal_index"]) for t in
             res["blocks"][_key(row, seeds[0], n)]["trials"]]
    succ, miss = [], []
    for s in seeds:
        by = {(t["object"], t["goal_index"]): t for t in res["blocks"][_key(row, s, n)]["trials"]}
        succ.append([by[g]["success"] for g in goals])
        miss.append([by[g]["miss_m"] for g in goals])
    return np.asarray(succ, float), np.asarray(miss, float), goals, seeds


def summarize_table2(res: dict[str, Any], n: int | None = None, n_boot: int = 2000,
                     seed: int = 0) -> dict[str, dict[str, Any]]:
    """Per row at context size ``n`` (default: the table's): success rate (%) and mean miss
    (cm), the success judged on the true end (``success_true``, where the trials recorded it),
    the success of the seed with the best validation MSE (``best_val_success``, the
    paper's protocol; where the blocks recorded it), both as the mean over seeds with a 95%
    bootstrap interval over goals (each goal's
    mean over seeds, resampled; the goals of one object are correlated, so read it as a lower
    bound on the uncertainty over objects), the per-seed values, and per-seed paired
    differences against DR on the seeds both rows have (``vs_dr_seeds``), with the number of
    seeds whose difference has the sign of the mean."""
    n = res["config"]["n_context"] if n is None else n
    rows = [*res["config"]["methods"], *REFERENCE_ROWS]
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, Any]] = {}
    for row in rows:
        succ, miss, goals, seeds = _trial_matrix(res, row, n)
        if not goals:
            continue
        per_goal_s, per_goal_m = succ.mean(axis=0), miss.mean(axis=0)
        boot = rng.integers(0, len(goals), size=(n_boot, len(goals)))
        within_2cm = (miss <= 0.02) & (succ > 0)  # a finer radius from the same trials
        entry = {"success": 100 * float(succ.mean()),
                 "success_2cm": 100 * float(within_2cm.mean()),
                 "success_ci": (100 * np.percentile(per_goal_s[boot].mean(1), [2.5, 97.5])
                                ).tolist(),
                 "success_per_seed": (100 * succ.mean(axis=1)).tolist(),
                 "miss_cm": 100 * float(miss.mean()),
                 "miss_ci": (100 * np.percentile(per_goal_m[boot].mean(1), [2.5, 97.5])).tolist(),
                 "miss_per_seed": (100 * miss.mean(axis=1)).tolist(),
                 "n_seeds": int(succ.shape[0]), "n_goals": len(goals)}
        trials = [t for s in seeds for t in res["blocks"][_key(row, s, n)]["trials"]]
        if all("success_true" in t for t in trials):  # judged on the camera, the truth beside
            entry["success_true"] = 100 * float(np.mean([t["success_true"] for t in trials]))
        vals = {s: res["blocks"][_key(row, s, n)].get("val_mse") for s in seeds}
        if seeds and all(v is not None for v in vals.values()):  # the paper's pick
            best = min(seeds, key=lambda s: vals[s])
            entry["best_val_seed"] = best
            entry["best_val_success"] = entry["success_per_seed"][seeds.index(best)]
        for base in ("dr", "imaml"):  # paired: the same seeds, the same goals
            entry.update(_paired(res, row, base, n, goals, seeds))
        out[row] = entry
    return out


def _paired(res: dict[str, Any], row: str, base: str, n: int, goals: list, seeds: list[int]
            ) -> dict[str, Any]:
    """``row``'s success minus ``base``'s, seed by seed on the seeds both have and the same
    goals: ``{"vs_<base>_seeds", "vs_<base>_per_seed" (points), "vs_<base>_agree" (seeds whose
    difference has the sign of the mean)}``; empty when ``row`` is ``base`` or nothing pairs."""
    _, _, _, base_seeds = _trial_matrix(res, base, n)
    both = [s for s in seeds if s in base_seeds]
    if row == base or not both:
        return {}
    base_succ, _, base_goals, _ = _trial_matrix(res, base, n, both)
    if base_goals != goals:
        return {}
    mine, _, _, _ = _trial_matrix(res, row, n, both)
    diff = 100 * (mine.mean(axis=1) - base_succ.mean(axis=1))
    sign = np.sign(diff.mean())
    return {f"vs_{base}_seeds": both, f"vs_{base}_per_seed": diff.tolist(),
            f"vs_{base}_agree": int(np.sum(np.sign(diff) == sign)) if sign else 0}


def per_object_table(res: dict[str, Any], n: int | None = None) -> dict[str, dict[str, Any]]:
    """``{object: {row: {"success": %, "miss_cm": cm}}}`` over every seed of each row."""
    n = res["config"]["n_context"] if n is None else n
    table: dict[str, dict[str, Any]] = {}
    for row in (*res["config"]["methods"], *REFERENCE_ROWS):
        trials = [t for s in res["config"]["seeds"] if _key(row, s, n) in res["blocks"]
                  for t in res["blocks"][_key(row, s, n)]["trials"]]
        for obj in dict.fromkeys(t["object"] for t in trials):
            mine = [t for t in trials if t["object"] == obj]
            table.setdefault(obj, {})[row] = {
                "success": 100 * float(np.mean([t["success"] for t in mine])),
                "miss_cm": 100 * float(np.mean([t["miss_m"] for t in mine]))}
    return table


def context_sweep(res: dict[str, Any]) -> dict[str, dict[int, float]]:
    """``{method: {N: success %}}`` on the first seed, for the swept methods and DR."""
    seed = res["config"]["seeds"][0]
    sizes = sorted({res["config"]["n_context"], *res["config"]["sweep_sizes"]})
    out: dict[str, dict[int, float]] = {}
    for row in ("dr", *res["config"]["sweep_methods"]):
        for n in sizes:
            block = res["blocks"].get(_key(row, seed, n))
            if block is None and row == "dr":
                block = res["blocks"].get(_key(row, seed, res["config"]["n_context"]))
            if block is not None:
                out.setdefault(row, {})[n] = 100 * float(np.mean([t["success"]
                                                                  for t in block["trials"]]))
    return out


def best_iida(summary: dict[str, dict[str, Any]]) -> str | None:
    """The IIDA row of a ``summarize_table2`` with the highest success (None: no IIDA row)."""
    iida = [m for m in paper.IIDA if m in summary]
    return max(iida, key=lambda m: summary[m]["success"]) if iida else None


def best_val(entry: dict[str, Any]) -> str:
    """The best-validation seed's success (%) of a ``summarize_table2`` row, or a dash."""
    v = entry.get("best_val_success")
    return "—" if v is None else f"{v:.1f} (s{entry['best_val_seed']})"


def render_table2(res: dict[str, Any]) -> str:
    """Table II beside the paper's: success rate and mean miss per row, intervals, paired
    differences against DR, and the finding the paper reports."""
    s = summarize_table2(res)
    cfg = res["config"]
    start = {"fresh": "fresh starts", "goal_slide": "goal slides' starts"}[cfg.get("start",
                                                                                "goal_slide")]
    lines = [f"Table II (simulated arm, task v{res.get('task_version', 1)}, {cfg['preset']} "
             f"noise, camera {'on' if cfg['use_camera'] else 'off'}, {start}; N = "
             f"{cfg['n_context']}; success = {cfg.get('judge', 'true')} end within "
             f"{100 * paper.SUCCESS_RADIUS_M:.0f} cm)",
             f"  {'row':<18}{'success %':>10}{'95% CI*':>16}{'miss cm':>9}{'95% CI*':>14}"
             f"{'<2 cm %':>8}{'true %':>7}{'seeds':>6}{'best-val %':>12}{'paper %':>9}   vs DR "
             "per seed "
             "(points)"]
    for row, e in s.items():
        ref = paper.TABLE_II_OVERALL.get(row)
        true_end = f"{e['success_true']:.1f}" if "success_true" in e else "—"
        vs = ("" if "vs_dr_per_seed" not in e else
              " ".join(f"{d:+.1f}" for d in e["vs_dr_per_seed"]) +
              f"  ({e['vs_dr_agree']}/{len(e['vs_dr_seeds'])} agree)")
        lines.append(f"  {row:<18}{e['success']:>10.1f}  [{e['success_ci'][0]:5.1f}, "
                     f"{e['success_ci'][1]:5.1f}]{e['miss_cm']:>9.1f}  [{e['miss_ci'][0]:4.1f}, "
                     f"{e['miss_ci'][1]:4.1f}]{e['success_2cm']:>8.1f}"
                     f"{true_end:>7}{e['n_seeds']:>6}"
                     f"{best_val(e):>12}{(f'{ref:.1f}' if ref is not None else '—'):>9}   {vs}")
    best = best_iida(s)
    if best is not None and "dr" in s:
        for base, label in (("dr", "DR"), ("imaml", "iMAML")):
            if base not in s:
                continue
            gap = float(np.mean(s[best].get(f"vs_{base}_per_seed", [np.nan])))  # paired seeds
            lines.append(f"  best IIDA ({best}) vs {label}: {gap:+.1f} points "
                         f"({s[best].get(f'vs_{base}_agree', 0)}/"
                         f"{len(s[best].get(f'vs_{base}_seeds', []))} seeds agree; paper: "
                         f"{paper.TABLE_II_OVERALL[best] - paper.TABLE_II_OVERALL[base]:+.1f} "
                         f"for {best})")
    if "oracle" in s:
        lo = s["oracle"]["success_ci"][0]
        above = [r for r, e in s.items() if r != "oracle" and e["success"] > s["oracle"][
            "success_ci"][1]]
        lines.append(f"  oracle interval lower bound {lo:.1f}%; rows above the oracle's "
                     f"interval: {above or 'none'}")
    lines.append("  * 95% bootstrap interval over goals (goals of one object are correlated); "
                 "<2 cm: the same trials at a 2 cm radius; true %: success judged on the "
                 "simulator's true end")
    return "\n".join(lines)
