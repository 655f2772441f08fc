"""Sweeps that scale out: the jobs of a Table I grid, a latent study or an open-loop study, run
in parallel on this machine or as a Slurm job array through ``submitit``.

    python -m iida_lite table1 --task hopper --scale cpu --launcher local --jobs 2
    python -m iida_lite table1 --task humanoid --scale paper --launcher slurm \\
        --partition gpu --gpus 1 --time-limit 600 --array-parallelism 18 --log-dir /shared/logs

One *job* is one unit of training: a Table I job is one (task, method, seed) and records its run
in the shared results file (``results.record_run``: locked, re-read, merged), exactly as the
serial runner does; a *model job* (latent and open-loop studies) trains one model into the model
cache (``train.cached.train_method``), and the study itself then runs once, after the array,
on cache hits only. A job's datasets are built under a file lock (``io.locked``) so two jobs of
one (task, seed) never simulate them twice.

Launchers:

* ``local``: ``jobs`` worker processes (spawned, ``worker_threads``: the usable cores // jobs
  torch threads each; with several GPUs each worker sees one, round robin) run the jobs, the
  longest expected first (``expected_cost``: the greedy pool then ends with short jobs instead
  of one long one); a job that raises is reported with its traceback, the others go on. Never
  more threads than cores: two processes of two OpenMP threads each, running a grid at once on
  this 2-core machine, took 3.6x as long as running them one after the other (a one-off
  measurement, not a shipped benchmark). On a CPU torch's
  thread count can change the last bits of large matrix products (MKL splits their sums), so a
  job at one thread reproduces a serial run at one thread bit for bit, and a serial run at two
  threads to training noise only; every run records its ``torch_threads``.
* ``slurm``: a job array through ``submitit`` (the optional extra ``iida_lite[slurm]``);
  partition, GPUs per job, time limit, array parallelism and CPUs per job are flags; its logs
  and pickled jobs live in ``log_dir``, which must be on a filesystem the nodes share (so must
  ``IIDA_CACHE`` and the results file). Jobs are submitted longest first too. Relaunching the
  same command resumes a half-finished array: runs already in the results file are skipped, and
  jobs of an earlier submission that are still pending or running (recorded in
  ``log_dir/launch-state.json``) are waited for instead of submitted again (the models those
  train are logged under the earlier submission's ``IIDA_RUN_TAG``). ``cluster="local"`` runs
  the same array with submitit's local executor (the tests do).

When every job has ended, a Table I file is put in the order a serial run writes (methods and
seeds as configured, runs seed by seed), so a launched grid leaves the same file as
``run_experiment`` up to times and dates.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import shlex
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from iida_lite.checks import is_int
from iida_lite.experiments.latent_study import run_study
from iida_lite.experiments.open_loop_study import run_open_loop_study
from iida_lite.experiments.results import load_results
from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import run_experiment
from iida_lite.io import locked, update_json, write_json
from iida_lite.modes import RunSettings, current_run_settings, current_run_tag, run_tag
from iida_lite.paths import cache_dir
from iida_lite.robot.dataset import task_datasets
from iida_lite.train.cached import train_method
from iida_lite.train.loop import resolve_device

LAUNCHERS = ("local", "slurm")
STATE_FILE = "launch-state.json"


@dataclass(frozen=True)
class Job:
    """One unit of a sweep.

    Attributes:
        key: a readable unique name, e.g. ``"table1/hopper/dr/0"``.
        config: the ``ExperimentConfig`` of this one (method, seed): a single method and seed.
        results: Table I jobs: the results file the run is recorded in; "" for a model job.
        train: model jobs: ``TrainConfig`` fields changed from the experiment's (variable N,
            context size of a grid row), as ``((field, value), ...)``.
        command: the command recorded in the results file.
        tag: the ``IIDA_RUN_TAG`` of the process that made the job (``reproduce`` counts the
            models trained under it); the job sets it wherever it runs, so a node whose
            environment is not exported (``SBATCH_EXPORT=NONE``) still logs under it.
        run: the run settings (mode, checkpoint options) decided by the process that made the
            job, carried to wherever it runs (never re-read from a worker's environment).
    """

    key: str
    config: ExperimentConfig
    results: str = ""
    train: tuple[tuple[str, Any], ...] = ()
    command: str = ""
    tag: str = field(default_factory=current_run_tag)
    run: RunSettings = field(default_factory=current_run_settings)

    @property
    def method(self) -> str:
        return self.config.methods[0]

    @property
    def seed(self) -> int:
        return self.config.seeds[0]


@dataclass(frozen=True)
class LaunchSettings:
    """How jobs run.

    Attributes:
        launcher: ``"local"`` or ``"slurm"``.
        jobs: local: worker processes at once.
        log_dir: slurm: submitit's folder (shared filesystem), also the resume state.
        partition, gpus, time_limit_min, array_parallelism, cpus_per_job, mem_gb: slurm
            resources per job (None: the cluster's default).
        cluster: ``"slurm"``, or ``"local"`` for submitit's local executor (tests, dry runs).
        poll_s: seconds between checks of running slurm jobs.
    """

    launcher: str = "local"
    jobs: int = 2
    log_dir: str = ""
    partition: str | None = None
    gpus: int = 0
    time_limit_min: int = 240
    array_parallelism: int = 64
    cpus_per_job: int | None = None
    mem_gb: int | None = None
    cluster: str = "slurm"
    poll_s: float = 10.0

    def __post_init__(self) -> None:
        if self.launcher not in LAUNCHERS:
            raise ValueError(f"unknown launcher {self.launcher!r}; allowed: {list(LAUNCHERS)}")
        for name in ("jobs", "time_limit_min", "array_parallelism"):
            v = getattr(self, name)
            if not is_int(v) or v < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be a positive int; got {v!r}")
        if not is_int(self.gpus) or self.gpus < 0:
            raise ValueError(f"--gpus must be an int >= 0; got {self.gpus!r}")
        if self.cluster not in ("slurm", "local"):
            raise ValueError(f"cluster must be 'slurm' or 'local'; got {self.cluster!r}")
        if self.launcher == "slurm" and not self.log_dir:
            raise ValueError("--launcher slurm needs --log-dir, a folder on a filesystem that "
                             "every node sees (logs, pickled jobs, resume state)")


@dataclass
class LaunchReport:
    """What a launch did: per job key ``"done"``, ``"skipped"`` (already in the results file)
    or ``"failed"``; the traceback of every failed job; wall seconds of the launch and of every
    job that ran."""

    status: dict[str, str] = field(default_factory=dict)
    tracebacks: dict[str, str] = field(default_factory=dict)
    job_seconds: dict[str, float] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def failed(self) -> list[str]:
        return [k for k, v in self.status.items() if v == "failed"]

    def summary(self) -> str:
        counts = {s: sum(v == s for v in self.status.values())
                  for s in ("done", "skipped", "failed")}
        lines = [f"launch: {counts['done']} done, {counts['skipped']} already there, "
                 f"{counts['failed']} failed, {self.wall_s:.0f} s"]
        for key in self.failed:
            lines.append(f"--- {key} failed:\n{self.tracebacks.get(key, '').rstrip()}")
        return "\n".join(lines)


# ---------------------------------------------------------------------- building job lists
def _single(config: ExperimentConfig, method: str, seed: int) -> ExperimentConfig:
    return config.single(method, seed)  # keeps the other methods' overrides (see single)


def _run(run: RunSettings | None) -> RunSettings:
    """The jobs' run settings: ``run``, or this process's (``modes.current_run_settings``)."""
    return current_run_settings() if run is None else run


def table1_jobs(config: ExperimentConfig, results: str | Path, command: str = "",
                run: RunSettings | None = None) -> list[Job]:
    """One job per (seed, method) of ``config`` (seed-major, as the serial runner), each with
    the run settings ``run``."""
    run = _run(run)
    return [Job(f"table1/{config.task}/{m}/{s}", _single(config, m, s), str(results),
                command=command, run=run)
            for s in config.seeds for m in config.methods]


def model_jobs(config: ExperimentConfig, changes: Sequence[tuple[str, dict[str, Any]]] = (
        ("", {}),), run: RunSettings | None = None) -> list[Job]:
    """One model job per (seed, method, change) of ``config``; ``changes`` are
    ``(label, TrainConfig fields)`` pairs ("" / {} the experiment's own training); ``run``:
    the jobs' run settings."""
    run = _run(run)
    return [Job(f"model/{config.task}/{m}/{s}" + (f"/{label}" if label else ""),
                _single(config, m, s), train=tuple(sorted(ch.items())), run=run)
            for s in config.seeds for m in config.methods for label, ch in changes]


def latent_jobs(study: Any, run: RunSettings | None = None) -> list[Job]:
    """The models a latent study (``LatentStudyConfig``) trains: every encoder at the fixed N
    and, for ``variable_n``, with a variable N, on every seed; and the train-N grid's models on
    the first seed. Exactly ``latent_study._models`` and ``grid``'s ``train_method`` calls."""
    exp = study.experiment()
    n = exp.context_size
    run = _run(run)
    out = model_jobs(exp, run=run)
    if study.variable_n:
        var = dataclasses.replace(exp, methods=tuple(study.variable_n))
        out += model_jobs(var, (("variable-n", {"variable_n": True,
                                                "n_context_range": (0, n + 1)}),), run)
    if study.grid_method:
        grid_exp = dataclasses.replace(exp, methods=(study.grid_method,),
                                       seeds=(study.seeds[0],))
        rows = []
        for size in study.grid_train_sizes:
            if isinstance(size, tuple):
                rows.append((f"grid-{size[0]}-{size[1]}", {"variable_n": True,
                                                           "n_context_range": tuple(size)}))
            else:
                rows.append((f"grid-{size}", {"n_context": int(size), "variable_n": False,
                                              "n_context_range": None}))
        out += model_jobs(grid_exp, rows, run)
    seen, unique = set(), []
    for job in out:  # a grid row equal to the fixed-N model is one job
        ident = (job.method, job.seed, job.train)
        if ident not in seen:
            seen.add(ident)
            unique.append(job)
    return unique


#: Relative cost of one training step: a base of 8 units plus, per context point, the
#: method's weight (DR and explicit ID never read the context). Read off the per-step times of
#: ``benchmarks/bench_step.py`` on this CPU (Humanoid, N = 128: DR 2.0, average 39,
#: transformer 527, LSTM 1344 ms; Slide Puck, N = 8: DR 2.0, average 3.5 ms) and iMAML's meta-step
#: (about 40 average-pooling steps, Table I's Humanoid runs). Used only to order jobs; a
#: wrong weight costs wall time, never a result.
POINT_COST = {"dr": 0.0, "explicit": 0.0, "iida-mean": 1.0, "iida-transformer": 14.0,
              "iida-lstm": 36.0, "imaml": 42.0}
BASE_COST = 8.0


def expected_cost(job: Job) -> float:
    """A job's expected training cost in arbitrary units: steps x (``BASE_COST`` + N x
    ``POINT_COST[method]``), N the largest context size it trains with (unknown methods weigh
    as average pooling)."""
    cfg = job.config.train_config(job.method, job.seed)
    if job.train:
        cfg = cfg.replace(**dict(job.train))
    return float(cfg.steps) * (BASE_COST + cfg.context_range[1] * POINT_COST.get(job.method, 1.0))


def longest_first(jobs: Sequence[Job]) -> list[Job]:
    """``jobs`` by ``expected_cost``, largest first; ties keep their order."""
    return sorted(jobs, key=lambda j: -expected_cost(j))


# ---------------------------------------------------------------------- one job
def _datasets(config: ExperimentConfig, seed: int) -> dict[str, Any]:
    """The job's datasets, built under a lock shared by every job of the (task, scale, seed):
    the first builds and caches them, the others wait and load."""
    name = f"data-{config.task}-{config.scale}-{config.edits}-{seed}"
    if config.policy != "linear":
        name += f"-{config.policy}"
    lock = cache_dir() / "locks" / name
    lock.parent.mkdir(parents=True, exist_ok=True)
    with locked(lock):
        return task_datasets(config.task, config.scale, seed, False, config.edits,
                             policy=config.policy)


def run_job(job: Job) -> dict[str, Any]:
    """Run one job (in whichever process or node); raises what the job raises. Returns
    ``{"key", "wall_s", "device"}``."""
    t0 = time.perf_counter()
    with run_tag(job.tag or None):
        data = _datasets(job.config, job.seed)
        if job.results:
            run_experiment(job.config, job.results, progress=False, command=job.command,
                           run=job.run)
        else:
            cfg = job.config.train_config(job.method, job.seed, data["val"])
            if job.train:
                cfg = cfg.replace(**dict(job.train))
            train_method(job.method, data["train"], data["val"], cfg, job.seed,
                         job.config.method_overrides(job.method), run=job.run)
    return {"key": job.key, "wall_s": round(time.perf_counter() - t0, 2),
            "device": str(resolve_device(job.config.device))}


def _guarded(job: Job) -> dict[str, Any]:
    """``run_job`` that reports a failure (with its traceback) instead of raising."""
    try:
        return {"ok": True, **run_job(job)}
    except BaseException:  # noqa: BLE001 - every failure of a job is reported, none kills the pool
        return {"ok": False, "key": job.key, "traceback": traceback.format_exc()}


def _worker_init(threads: int, gpu_counter: Any, n_gpus: int) -> None:
    torch.set_num_threads(threads)
    if n_gpus > 1:  # one GPU per worker, round robin (before CUDA is first used)
        with gpu_counter.get_lock():
            index = gpu_counter.value
            gpu_counter.value += 1
        os.environ["CUDA_VISIBLE_DEVICES"] = str(index % n_gpus)


# ---------------------------------------------------------------------- launchers
def pending(jobs: Sequence[Job]) -> tuple[list[Job], list[Job]]:
    """``(to run, already recorded)``: Table I jobs whose (method, seed) is in their results
    file are done; model jobs always run (a cached model makes one a quick load)."""
    todo, done = [], []
    recorded: dict[str, set[tuple[str, int]]] = {}
    for job in jobs:
        if job.results and Path(job.results).exists():
            if job.results not in recorded:
                recorded[job.results] = {(r["method"], int(r["seed"]))
                                         for r in load_results(job.results)["runs"]}
            if (job.method, job.seed) in recorded[job.results]:
                done.append(job)
                continue
        todo.append(job)
    return todo, done


def launch(jobs: Sequence[Job], settings: LaunchSettings,
           progress: Callable[[str], None] | None = print) -> LaunchReport:
    """Run ``jobs`` with ``settings``; returns the report once every job has ended (failed jobs
    included: a failure never stops the others). Table I files are put in serial order."""
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    report = LaunchReport()
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise ValueError("two jobs share a key; every job needs its own")
    todo, done = pending(jobs)
    for job in done:
        report.status[job.key] = "skipped"
    if todo:
        run = _launch_local if settings.launcher == "local" else _launch_slurm
        run(todo, settings, report, say)
    for results in dict.fromkeys(j.results for j in jobs if j.results):
        if Path(results).exists():
            order_results(results, [j for j in jobs if j.results == results])
    report.wall_s = time.perf_counter() - t0
    return report


def _record(report: LaunchReport, out: dict[str, Any], say: Callable[[str], None]) -> None:
    key = out["key"]
    if out["ok"]:
        report.status[key] = "done"
        report.job_seconds[key] = out["wall_s"]
        say(f"{key}: done in {out['wall_s']:.0f} s on {out['device']}")
    else:
        report.status[key] = "failed"
        report.tracebacks[key] = out["traceback"]
        say(f"{key}: FAILED ({out['traceback'].strip().splitlines()[-1]})")


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, which a container or a
    scheduler may narrow; ``os.cpu_count()`` where the platform has no mask)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def worker_threads(n_jobs: int, n_todo: int | None = None) -> int:
    """Torch threads per local worker: the usable cores shared by ``min(n_jobs, n_todo)``
    workers, at least one (never more threads than cores in all)."""
    workers = n_jobs if n_todo is None else max(1, min(n_jobs, n_todo))
    return max(1, usable_cores() // workers)


def _launch_local(todo: list[Job], settings: LaunchSettings, report: LaunchReport,
                  say: Callable[[str], None]) -> None:
    n_gpus = torch.cuda.device_count() if torch.cuda.is_available() else 0
    workers = min(settings.jobs, len(todo))
    threads = worker_threads(settings.jobs, len(todo))
    ctx = mp.get_context("spawn")  # never fork a process that holds torch's thread pools
    counter = ctx.Value("i", 0)
    say(f"launching {len(todo)} job(s) on {workers} local worker(s), {threads} thread(s) "
        f"each{f', {n_gpus} GPU(s)' if n_gpus else ''}")
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(threads, counter, n_gpus)) as pool:
        futures = [pool.submit(_guarded, job) for job in longest_first(todo)]
        for fut in as_completed(futures):
            _record(report, fut.result(), say)


def _executor(settings: LaunchSettings) -> Any:
    try:
        import submitit  # the optional extra iida_lite[slurm]
    except ImportError as err:
        raise ImportError("--launcher slurm needs submitit: pip install 'iida_lite[slurm]' "
                          "(or pip install submitit)") from err
    folder = Path(settings.log_dir)
    folder.mkdir(parents=True, exist_ok=True)
    ex = submitit.AutoExecutor(folder=folder / "%j", cluster=settings.cluster)
    params: dict[str, Any] = {"timeout_min": settings.time_limit_min, "name": "iida-lite",
                              "slurm_array_parallelism": settings.array_parallelism,
                              "cpus_per_task": settings.cpus_per_job, "mem_gb": settings.mem_gb,
                              "slurm_partition": settings.partition}
    if settings.gpus:
        params["gpus_per_node"] = settings.gpus
    ex.update_parameters(**{k: v for k, v in params.items() if v is not None})
    return ex


def _still_running(settings: LaunchSettings, job_id: str) -> Any:
    """The submitit job of an earlier submission when it is still pending or running."""
    if settings.cluster != "slurm":
        return None  # a local executor's jobs end with the process that started them
    import submitit

    job = submitit.SlurmJob(folder=Path(settings.log_dir) / "%j", job_id=job_id)
    try:
        state = job.state
    except Exception:  # noqa: BLE001 - sacct unavailable or the job forgotten: resubmit
        return None
    return job if state in ("PENDING", "RUNNING", "REQUEUED", "CONFIGURING") else None


def _launch_slurm(todo: list[Job], settings: LaunchSettings, report: LaunchReport,
                  say: Callable[[str], None]) -> None:
    state_path = Path(settings.log_dir) / STATE_FILE
    old = json.loads(state_path.read_text()) if state_path.exists() else {}
    running = {}
    for job in todo:
        if job.key in old:
            found = _still_running(settings, old[job.key])
            if found is not None:
                running[job.key] = found
    fresh = longest_first([j for j in todo if j.key not in running])
    ex = _executor(settings)
    submitted = ex.map_array(run_job, fresh) if fresh else []
    ids = {j.key: s.job_id for j, s in zip(fresh, submitted, strict=True)}
    update_json(state_path, lambda prev: {**(prev or {}), **ids})
    say(f"submitted {len(fresh)} job(s) to {settings.cluster} (logs: {settings.log_dir}); "
        f"waiting for {len(running)} of an earlier submission")
    handles = {**running, **{j.key: s for j, s in zip(fresh, submitted, strict=True)}}
    while handles:
        for key, h in list(handles.items()):
            if not h.done():
                continue
            del handles[key]
            try:
                out = {"ok": True, **h.result()}
            except Exception as err:  # noqa: BLE001 - submitit's error carries the traceback
                out = {"ok": False, "key": key, "traceback": f"{err}\n(log: {h.paths.stderr})"}
            _record(report, out, say)
        if handles:
            time.sleep(settings.poll_s)


def order_results(path: str | Path, jobs: Sequence[Job]) -> None:
    """Put a Table I file in the order a serial run writes: ``config`` methods and seeds as the
    jobs list them (others after), runs seed by seed in method order."""
    methods = list(dict.fromkeys(j.method for j in jobs))
    seeds = list(dict.fromkeys(j.seed for j in jobs))

    def rank(values: list[Any], v: Any) -> tuple[int, int]:
        return (0, values.index(v)) if v in values else (1, 0)

    def change(res: Any) -> Any:
        cfg = res["config"]
        cfg["methods"] = sorted(cfg["methods"], key=lambda m: rank(methods, m))
        cfg["seeds"] = sorted(cfg["seeds"], key=lambda s: rank(seeds, s))
        res["runs"] = sorted(res["runs"], key=lambda r: (cfg["seeds"].index(r["seed"]),
                                                         cfg["methods"].index(r["method"])))
        return res

    update_json(path, change)


def finish_remotely(fn: Callable[..., Any], settings: LaunchSettings, *args: Any) -> Any:
    """Run ``fn(*args)`` (a study's last step, on cache hits) where the jobs ran: in this
    process for ``local``; as one more submitit job for ``slurm`` (its device, hence its model
    cache keys, are the nodes'), waiting for its result."""
    if settings.launcher == "local":
        return fn(*args)
    job = _executor(settings).submit(fn, *args)
    return job.result()


def latent_study_step(study: Any, path: str | Path, resume: bool, command: str,
                      run: RunSettings | None = None) -> dict:
    """The latent study once its models are trained (``latent_jobs``): cache hits only."""
    return run_study(study, path, resume=resume, progress=False, command=command, run=run)


def open_loop_step(kwargs: dict[str, Any]) -> dict:
    """The open-loop study once its models are trained (``model_jobs``): cache hits only."""
    return run_open_loop_study(**kwargs, progress=False)


def save_report(report: LaunchReport, path: str | Path) -> Path:
    """Write the report as JSON (the reproduce manifest embeds the same fields)."""
    return write_json(path, dataclasses.asdict(report) | {"failed": report.failed})


def command_line() -> str:
    """This process's command as a reader would type it: ``python -m iida_lite`` and its
    arguments, shell-quoted (an empty ``--grid ''`` stays visible)."""
    return "python -m iida_lite " + shlex.join(sys.argv[1:])
