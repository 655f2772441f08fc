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

import dataclasses
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import ArgumentError, file, is_int
from iida_lite.checks import seeds as check_seeds
from iida_lite.data.context import ContextDataset
from iida_lite.experiments import paper
from iida_lite.experiments.launch import LaunchSettings, launch, model_jobs
from iida_lite.experiments.results import shipped_files
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.io import check_writable
from iida_lite.modes import RunSettings
from iida_lite.planning import CEMConfig, PlannerConfig, VelocityBox, action_prior
from iida_lite.planning.trial import (
    Chooser,
    model_chooser,
    outcome,
    random_chooser,
    run_trial,
    simulator_chooser,
)
from iida_lite.progress import progress_bar
from iida_lite.robot.catalogue import NOISE_PRESETS, default_limits, task_spec
from iida_lite.robot.collect import limits_from_bounds
from iida_lite.robot.dataset import ROBOT_LOG, task_datasets
from iida_lite.robot.factory import make_robot
from iida_lite.robot.log import read_log
from iida_lite.robot.sim import SimSliderRobot
from iida_lite.train.cached import train_method

TABLE2_FORMAT = "iida-lite-table2"
TABLE2_VERSION = 2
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


def block_name(row: str, seed: int, n: int) -> str:
    """A block's key in a Table II file: ``"row/seed/N"``."""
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


def _choosers(config: TableIIConfig, task: TestObjects, row: str, seed: int, model: Any,
              robot: Any, e: int, ctx: np.ndarray, rng: np.random.Generator,
              cem_seed: int) -> Chooser:
    """The chooser of one trial of ``row``: random feasible actions, the oracle (CEM through
    the simulator) or CEM through the row's model given the context ``ctx``."""
    name = task.test.meta["object_names"][e]
    box = task.boxes[name]
    if row == "random":
        return random_chooser(robot.limits, np.random.default_rng(int(rng.integers(2**31))))
    if row == "oracle":
        return simulator_chooser(robot.probe, box, config.oracle_planner, task.prior, cem_seed)
    params = None if task.test.params is None else task.test.params[[e]]
    return model_chooser(model, ctx, box, config.planner, task.prior, params, cem_seed)


def _trials(config: TableIIConfig, task: TestObjects, row: str, seed: int, n: int,
            model: Any, progress: bool) -> list[dict[str, Any]]:
    """Run one (row, seed, N) block of trials (``planning.trial.run_trial``) on a fresh
    simulated arm."""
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
            robot.set_object(robot.catalogue.get(name))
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
                cem_seed = int(np.random.SeedSequence([seed, e, j]).generate_state(1)[0])
                choose = _choosers(config, task, row, seed, model, robot, e, ctx, rng, cem_seed)
                robot.reseed(e, j)  # every row meets this trial's noise, whatever came before
                trial = run_trial(robot, goal, choose, paper.SUCCESS_RADIUS_M, start=start_at,
                                  judge=config.judge)
                out.append({"object": name, "goal_index": int(j), "fresh_start": bool(fresh),
                            "goal": goal.tolist(), **trial})
                bar.update(1)
    bar.close()
    return out


def _outcome_of(trial: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """A stored trial's misses and successes, from its ends, goal and status (never stored:
    ``results_file`` recomputes them on every read, bit for bit)."""
    return outcome(trial["end_true"], trial["end_observed"], trial["goal"], trial["status"],
                   paper.SUCCESS_RADIUS_M, config.get("judge", "true"))


TABLE2 = ResultsKind(TABLE2_FORMAT, TABLE2_VERSION, "Table II", accepts=(1,),
                     records="trials", derive=_outcome_of)
"""Table II files: ``{header, "task_version", "blocks": {"row/seed/N": {"trials": [...],
"val_mse", "wall_time_s"}}, "wall_time_s"}``; the trials live in ``<stem>.trials.npz`` beside
the JSON (version 1 files, the trials inline, still read)."""


def run_table2(config: TableIIConfig, path: str | Path, progress: bool = True,
               command: str | None = None, cache: bool = True,
               only_seeds: tuple[int, ...] | None = None,
               launch_settings: Any = None, run: RunSettings | None = None) -> dict[str, Any]:
    """Run (or resume) Table II, writing ``path`` after every (row, seed, N) block.

    ``only_seeds`` runs only the blocks of those seeds (several processes may fill one file:
    every block is added under the file's lock, and a block another process finished is
    skipped). ``launch_settings`` (``launch.LaunchSettings``): train the table's models first as
    one model job per (method, seed) through the launcher (local worker processes or a Slurm
    array), then run the trials here on cache hits. ``run``: the run settings of the models
    (``train_method``; the launcher's jobs get the same).

    Returns ``{"format", "version", "config", "command", "versions", "created", "blocks":
    {"row/seed/N": {"trials": [...], "val_mse", "wall_time_s"}}, "wall_time_s"}``; every trial
    records the object, goal, observed start, action, predicted and true end, status, miss (m)
    and success. Bad arguments (``path`` a folder, ``only_seeds`` not among the seeds) raise
    ``ArgumentError`` (a ``ValueError``) before anything is built or written.
    """
    path = file("path", path)  # a folder is refused: the results file needs a file name
    if only_seeds is not None:
        only_seeds = check_seeds("only_seeds", only_seeds)
        if not set(only_seeds) <= set(config.seeds):
            raise ArgumentError(f"only_seeds {list(only_seeds)} must be among the seeds "
                                f"{list(config.seeds)}")
    if launch_settings is not None and not isinstance(launch_settings, LaunchSettings):
        raise ArgumentError(f"launch_settings must be a LaunchSettings (experiments.launch) or "
                            f"None; got {launch_settings!r}")
    if launch_settings is not None and not cache:
        raise ArgumentError("launch_settings trains the models into the model cache for the "
                            "trials to load; with cache=False every model would be trained "
                            "twice: use one or the other")
    check_writable(path.parent, "results")
    header = TABLE2.resume(path, config.to_json(), command, compatible=_extends(config),
                           blocks={}, wall_time_s=0.0)
    exp = config.experiment()
    if launch_settings is not None:
        seeds = only_seeds or config.seeds
        jobs = model_jobs(dataclasses.replace(exp, seeds=tuple(seeds)), run=run)
        report = launch(jobs, launch_settings, print if progress else None)
        if report.failed:
            raise RuntimeError(f"Table II's models did not all train:\n{report.summary()}")
    data = task_datasets("robot_slide", config.scale, 0, progress)
    task = prepare_objects(config, data)
    models: dict[tuple[str, int], Any] = {}
    val_mse: dict[tuple[str, int], float] = {}
    res = header
    for row, seed, n in config.blocks():
        if only_seeds is not None and seed not in only_seeds:
            continue
        key = block_name(row, seed, n)
        if key in TABLE2.block_keys(path):  # done here or by another process: the JSON says
            continue
        t0 = time.perf_counter()
        model = None
        if row not in REFERENCE_ROWS:
            if (row, seed) not in models:
                cfg = exp.train_config(row, seed).replace(progress=progress)
                trained = train_method(row, data["train"], data["val"], cfg, seed,
                                       exp.method_overrides(row), cache=cache, run=run)
                models[(row, seed)] = trained.model
                val_mse[(row, seed)] = float(trained.best_val_mse)
            model = models[(row, seed)]
        trials = _trials(config, task, row, seed, n, model, progress)
        block = {"trials": trials, "wall_time_s": round(time.perf_counter() - t0, 1)}
        if (row, seed) in val_mse:
            block["val_mse"] = val_mse[(row, seed)]

        def add(old: Any, key: str = key, block: dict = block) -> dict[str, Any]:
            cur = {**header, "task_version": task.task_version} if old is None else old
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

        res = TABLE2.update(path, add)
        if progress:
            rate = np.mean([t["success"] for t in trials])
            print(f"Table II {row} seed {seed} N={n}: success {100 * rate:.1f}% "
                  f"({block['wall_time_s']:.0f} s)")
    return res


def _extends(config: TableIIConfig) -> Any:
    """``ResultsKind.resume``'s test: a recorded configuration this one may extend."""
    return lambda recorded, _mine: config.extends(recorded)


load_table2 = TABLE2.load
"""A Table II results file (format and version checked, trials restored and checked against
the JSON's digests)."""
