"""Command line: reproduce the paper's tables and figures at paper scale.

    python -m iida_lite datasets --task slide_puck --scale paper --seed 0
    python -m iida_lite table1 --task slide_puck --scale paper --seeds 0 1 2
    python -m iida_lite show results/table1-slide_puck-paper.json
    python -m iida_lite latent --task slide_puck --scale paper --steps 10000 --seeds 0 1 2
    python -m iida_lite openloop --task hopper --scale cpu --seeds 0 1 2
    python -m iida_lite reproduce --scale smoke      # every table and figure, with a manifest

``table1`` writes a JSON results file after every finished run and resumes an interrupted one.
Input errors print one line (``error: ...``) and exit with status 2; set ``IIDA_DEBUG=1`` for
the full traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys
import time
from collections.abc import Callable, Collection
from pathlib import Path

# Each command imports the MuJoCo- and model-heavy rooms it needs inside its function, and the
# parser builds only the arguments of the command being run (``build_parser``), so that `--help`
# and argument errors do not wait for torch or MuJoCo.
from iida_lite.modes import default_to_full


class _Choices:
    """The parser's choice lists (``names.tasks`` ...), each imported on first use from the room
    that defines it, so that building one command's arguments loads only what that needs."""

    WHERE = {"tasks": ("iida_lite.envs.registry", "ALL_TASKS"),
             "single_step": ("iida_lite.envs.registry", "SINGLE_STEP_TASKS"),
             "bodies": ("iida_lite.envs.registry", "BODIES"),
             "methods": ("iida_lite.experiments.paper", "METHODS"),
             "iida": ("iida_lite.experiments.paper", "IIDA"),
             "scales": ("iida_lite.experiments.scales", "SCALES")}

    def __getattr__(self, name: str) -> list[str]:
        if name not in self.WHERE:
            raise AttributeError(name)
        module, attr = self.WHERE[name]
        return list(getattr(importlib.import_module(module), attr))


def _datasets(args: argparse.Namespace) -> int:
    from iida_lite.data.single_step import DatasetConfig, build_datasets

    cfg = DatasetConfig.for_mode(args.task, args.scale == "smoke", args.seed)
    start = time.perf_counter()
    data = build_datasets(cfg, progress=True, cache=not args.no_cache)
    for split, d in data.items():
        print(f"{split}: {d} (simulated in {d.meta['sim_seconds']} s)")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


def table1_config(args: argparse.Namespace):
    """The ``ExperimentConfig`` of parsed ``table1`` arguments: its flags, then every
    ``--set KEY=VALUE`` (``parse_settings``)."""
    from iida_lite.experiments.scales import ExperimentConfig

    fields, train, models = parse_settings(getattr(args, "set", []) or [])
    overrides = {m: dict(f) for m, f in _parse_overrides(args.override)}
    for m, f in models:
        overrides.setdefault(m, {}).update(dict(f))
    flags = dict(task=args.task, methods=tuple(args.methods), seeds=tuple(args.seeds),
                 scale=args.scale, n_context=args.n_context, steps=args.steps,
                 device=args.device, edits=args.edits, select_on=args.select,
                 variant=args.variant, policy=args.policy)
    return ExperimentConfig(**{**flags, **fields}, train=train,
                            overrides=tuple((m, tuple(sorted(f.items())))
                                            for m, f in sorted(overrides.items())))


def table1_file_name(cfg) -> str:
    """The default results file of a Table I config, named after the config itself (its
    ``--set`` changes included: ``--set task=push_box`` writes a push_box file)."""
    from iida_lite.data.policies import policy_suffix

    stem = (f"table1-{cfg.task}-{cfg.scale}" if cfg.edits == "mjspec"
            else f"edits-{cfg.edits}-{cfg.task}-{cfg.scale}")
    return f"{stem}{policy_suffix(cfg.policy)}.json"


def _literal(text: str):
    """A ``--set``/``--override`` value: a Python literal (``8``, ``2e-3``, ``(128, 128)``,
    ``True``, ``None``), else the text itself."""
    import ast

    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_settings(items: list[str]) -> tuple[dict, tuple, tuple]:
    """``--set KEY=VALUE`` items as ``(ExperimentConfig fields, train pairs, model
    overrides)``, one dotted syntax for every setting of a Table I config:

    * ``FIELD=VALUE``: an ``ExperimentConfig`` field (``n_context=8``, ``seeds=0,1``,
      ``methods=dr,iida-mean``: comma lists for tuple fields);
    * ``train.FIELD=VALUE``: a ``TrainConfig`` field of every run (``train.lr=2e-3``,
      ``train.batch_size=128``; ``ExperimentConfig.train``);
    * ``model.METHOD.FIELD=VALUE``: a model field of one method (``model.imaml.hidden=128,128``,
      as ``--override imaml.hidden=128,128``).

    The allowed keys are read from the dataclasses themselves, so a new field is settable as
    soon as it exists; the values are checked where the config is built. A malformed item or an
    unknown key raises ``ValueError`` naming the allowed ones."""
    import dataclasses

    from iida_lite.experiments.scales import ExperimentConfig

    own = {f.name: f.default for f in dataclasses.fields(ExperimentConfig)}
    fields: dict = {}
    train: dict = {}
    models: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes KEY=VALUE (e.g. train.lr=2e-3); got {item!r}")
        head, _, rest = key.partition(".")
        # a string field keeps its text (--set variant=123 is the label "123")
        value = text if isinstance(own.get(head), str) and not rest else _literal(text)
        if head == "train" and rest and "." not in rest:
            train[rest] = value
        elif head == "model" and rest.count(".") == 1:
            method, fld = rest.split(".")
            models.setdefault(method, {})[fld] = value
        elif not rest and head in own and head not in ("train", "overrides"):
            if isinstance(own[head], tuple) and isinstance(value, str | int):
                value = tuple(_literal(v) for v in str(value).split(","))
            fields[head] = value
        else:
            allowed = sorted(k for k in own if k not in ("train", "overrides"))
            raise ValueError(f"--set key {key!r} is not a setting; allowed: an ExperimentConfig "
                             f"field ({', '.join(allowed)}), train.FIELD (a TrainConfig "
                             "field) or model.METHOD.FIELD (a model field)")
    return (fields, tuple(sorted(train.items())),
            tuple((m, tuple(sorted(f.items()))) for m, f in sorted(models.items())))


def _table1(args: argparse.Namespace) -> int:
    from iida_lite.experiments.results import render_table
    from iida_lite.experiments.table1 import run_experiment
    from iida_lite.paths import results_dir

    cfg = table1_config(args)
    out = Path(args.out) if args.out else results_dir() / table1_file_name(cfg)
    command = args.command_line
    settings = launch_settings(args)  # bad launcher flags fail here, before any work
    if args.reuse:
        from iida_lite.experiments.table1 import reuse_identical_runs

        reuse_identical_runs(cfg, out, args.reuse, command)
    if settings is None:
        res = run_experiment(cfg, out, resume=not args.restart, command=command, run=args.run)
    else:
        from iida_lite.experiments.launch import launch, table1_jobs
        from iida_lite.experiments.results import load_results

        if args.restart and out.exists():
            raise FileExistsError(f"{out} exists; --restart with a launcher would mix two "
                                  "runs in one file: choose another --out")
        report = launch(table1_jobs(cfg, out, command, args.run), settings)
        print(report.summary())
        if not out.exists():
            return 1
        res = load_results(out)
        print(render_table(res))
        print(f"results: {out}")
        return 1 if report.failed else 0
    print(render_table(res))
    print(f"results: {out}")
    return 0


def add_policy_flag(p: argparse.ArgumentParser) -> None:
    """``--policy``: the behaviour policy of a body's data (``table1``, ``openloop``,
    ``floors``)."""
    p.add_argument("--policy", choices=["linear", "sac"], default="linear",
                   help="bodies: the behaviour policy of the data: 'linear' (the standing "
                        "policy of the shipped rows) or 'sac' (data/policies/<body>-sac.npz; "
                        "results of their own, named ...-sac-policy)")


def _policy_suffix(args: argparse.Namespace) -> str:
    """The default results name's suffix for ``--policy`` (``data.policies.policy_suffix``)."""
    from iida_lite.data.policies import policy_suffix

    return policy_suffix(args.policy)


def add_launch_flags(p: argparse.ArgumentParser) -> None:
    """``--launcher local|slurm`` and its settings (``experiments.launch``)."""
    g = p.add_argument_group("launching (experiments.launch): run the grid's jobs in parallel")
    g.add_argument("--launcher", choices=["local", "slurm"], default=None,
                   help="local: --jobs worker processes here; slurm: a submitit job array "
                        "(pip install 'iida_lite[slurm]'); default: one job after another "
                        "in this process")
    g.add_argument("--jobs", type=int, default=2, help="local: jobs at once")
    g.add_argument("--partition", default=None, help="slurm partition")
    g.add_argument("--gpus", type=int, default=0, help="slurm: GPUs per job")
    g.add_argument("--time-limit", type=int, default=240, metavar="MINUTES",
                   help="slurm: time limit per job")
    g.add_argument("--array-parallelism", type=int, default=64,
                   help="slurm: array tasks running at once")
    g.add_argument("--cpus-per-job", type=int, default=None, help="slurm: CPUs per job")
    g.add_argument("--mem-gb", type=int, default=None, help="slurm: memory per job")
    g.add_argument("--log-dir", default=None,
                   help="slurm: submitit's folder on the shared filesystem (logs, resume "
                        "state); relaunch with the same folder to resume a half-finished array")
    g.add_argument("--submitit-cluster", choices=["slurm", "local"], default="slurm",
                   help="slurm: 'local' runs the array with submitit's local executor (a dry "
                        "run on this machine)")


def launch_settings(args: argparse.Namespace):
    """The ``LaunchSettings`` of parsed launch flags, or None without ``--launcher``."""
    if getattr(args, "launcher", None) is None:
        return None
    from iida_lite.experiments.launch import LaunchSettings

    return LaunchSettings(launcher=args.launcher, jobs=args.jobs, log_dir=args.log_dir or "",
                          partition=args.partition, gpus=args.gpus,
                          time_limit_min=args.time_limit,
                          array_parallelism=args.array_parallelism,
                          cpus_per_job=args.cpus_per_job, mem_gb=args.mem_gb,
                          cluster=args.submitit_cluster)


def _parse_overrides(items: list[str]) -> tuple:
    """``["imaml.hidden=128,128", "iida-lstm.num_layers=1"]`` -> ExperimentConfig.overrides."""
    per: dict[str, dict[str, object]] = {}
    for item in items:
        try:
            key, value = item.split("=", 1)
            method, fld = key.split(".", 1)
        except ValueError:
            raise ValueError(f"--override takes METHOD.FIELD=VALUE, got {item!r}") from None
        per.setdefault(method, {})[fld] = _literal(value)
    return tuple((m, tuple(sorted(f.items()))) for m, f in sorted(per.items()))


def _latent(args: argparse.Namespace) -> int:
    from iida_lite.experiments.latent_study import (
        LatentStudyConfig,
        plot_study,
        render_study,
        run_study,
    )
    from iida_lite.io import save_figure
    from iida_lite.paths import results_dir

    cfg = LatentStudyConfig(task=args.task, scale=args.scale, seeds=tuple(args.seeds),
                            steps=args.steps, variable_n=tuple(args.variable_n),
                            grid_method=args.grid, device=args.device)
    out = Path(args.out) if args.out else results_dir() / f"latent-{args.task}-{args.scale}.json"
    command = args.command_line
    settings = launch_settings(args)
    if settings is None:
        res = run_study(cfg, out, resume=not args.restart, command=command, run=args.run)
    else:  # train every model as a job, then the study on cache hits
        from iida_lite.experiments.launch import finish_remotely, latent_jobs, launch
        from iida_lite.experiments.launch import latent_study_step as step

        report = launch(latent_jobs(cfg, args.run), settings)
        print(report.summary())
        if report.failed:
            return 1
        res = finish_remotely(step, settings, cfg, out, not args.restart, command, args.run)
    print(render_study(res))
    fig = plot_study(res)
    save_figure(fig, out.with_suffix(".png"))
    print(f"results: {out}\nfigure: {out.with_suffix('.png')}")
    return 0


def _openloop(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from iida_lite.analysis.open_loop import plot_open_loop
    from iida_lite.experiments.open_loop_study import run_open_loop_study
    from iida_lite.io import save_figure
    from iida_lite.paths import results_dir
    from iida_lite.style import apply_style

    stem = f"openloop-{args.task}-{args.scale}{_policy_suffix(args)}"
    out = Path(args.out) if args.out else results_dir() / f"{stem}.json"
    study = {"body": args.task, "scale": args.scale, "seeds": tuple(args.seeds),
             "methods": tuple(args.methods), "horizon": args.horizon,
             "n_starts": args.n_starts, "steps": args.steps, "device": args.device,
             "command": args.command_line, "path": out, "policy": args.policy,
             "run": args.run}
    settings = launch_settings(args)
    if settings is None:
        res = run_open_loop_study(**study)
    else:  # train every model as a job, then the curves on cache hits
        from iida_lite.experiments.launch import finish_remotely, launch, model_jobs
        from iida_lite.experiments.launch import open_loop_step as step
        from iida_lite.experiments.scales import ExperimentConfig

        exp = ExperimentConfig(task=args.task, methods=tuple(args.methods),
                               seeds=tuple(args.seeds), scale=args.scale, steps=args.steps,
                               device=args.device, policy=args.policy)
        report = launch(model_jobs(exp, run=args.run), settings)
        print(report.summary())
        if report.failed:
            return 1
        res = finish_remotely(step, settings, study)
    apply_style()
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_open_loop(ax, res)
    save_figure(fig, out.with_suffix(".png"))
    for method, per_seed in res["curves"].items():
        mean = np.mean(per_seed, axis=0)
        print(f"{method:<18} k=1 {mean[0]:.3e}  k={len(mean)} {mean[-1]:.3e}")
    print(f"results: {out}\nfigure: {out.with_suffix('.png')}")
    return 0


def _table2(args: argparse.Namespace) -> int:
    from iida_lite.experiments.table2 import TableIIConfig, run_table2
    from iida_lite.experiments.table2_render import render_table2
    from iida_lite.paths import results_dir

    settings = launch_settings(args)  # bad launcher flags fail here, before any work

    cfg = TableIIConfig(methods=tuple(args.methods), seeds=tuple(args.seeds), scale=args.scale,
                        steps=args.steps, goals_per_object=args.goals_per_object,
                        objects=tuple(args.objects) if args.objects else None,
                        sweep_methods=tuple(m for m in args.sweep if m in args.methods),
                        sweep_sizes=tuple(args.sweep_sizes),
                        use_camera=not args.no_camera, device=args.device)
    out = Path(args.out) if args.out else results_dir() / f"table2-robot_slide-{args.scale}.json"
    res = run_table2(cfg, out, command=args.command_line,
                     only_seeds=tuple(args.only_seeds) if args.only_seeds else None,
                     launch_settings=settings, run=args.run)
    print(render_table2(res))
    print(f"results: {out}")
    return 0


def _noise_facts(args: argparse.Namespace) -> int:
    from iida_lite.experiments.noise_facts import (
        NoiseFactsConfig,
        render_noise_facts,
        run_noise_facts,
    )
    from iida_lite.paths import results_dir

    cfg = NoiseFactsConfig(preset=args.preset, task_version=args.task_version, seed=args.seed,
                           repeats=args.repeats, oracle_goals=args.oracle_goals)
    out = (Path(args.out) if args.out else results_dir()
           / f"noise-facts-v{args.task_version}-{args.preset}.json")
    res = run_noise_facts(cfg, out, progress=not args.quiet,
                          command=args.command_line)
    print(render_noise_facts(res))
    print(f"results: {out}")
    return 0 if all(res["verdicts"].values()) else 1


def _stops(args: argparse.Namespace) -> int:
    from iida_lite.experiments.stops_study import run_stops_study
    from iida_lite.paths import results_dir

    out = Path(args.out) if args.out else results_dir() / "stops-slide_puck.json"
    res = run_stops_study(tuple(args.seeds), args.census_n,
                          command=args.command_line, path=out)
    print(f"census: {res['census']}\nresults: {out}")
    return 0


def _ceiling(args: argparse.Namespace) -> int:
    from iida_lite.experiments.ceiling_study import ceiling_sources, run_ceiling_study
    from iida_lite.paths import results_dir

    sources = ceiling_sources()
    if args.tasks:
        sources = [p for p in sources if p.name.split("-")[1] in args.tasks]
    out = Path(args.out) if args.out else results_dir() / "ceiling.json"
    run_ceiling_study(sources, command=args.command_line, path=out,
                      max_train_envs=args.max_train_envs, run=args.run)
    print(f"results: {out}")
    return 0


def _ksweep(args: argparse.Namespace) -> int:
    from iida_lite.experiments.k_sweep import run_k_sweep
    from iida_lite.paths import results_dir

    out = Path(args.out) if args.out else results_dir() / "ksweep-cpu.json"
    run_k_sweep(tuple(args.bodies), tuple(args.ks), tuple(args.seeds), tuple(args.methods),
                command=args.command_line, path=out, run=args.run)
    print(f"results: {out}")
    return 0


def _floors(args: argparse.Namespace) -> int:
    from iida_lite.experiments.floors_study import run_floors_study
    from iida_lite.paths import results_dir

    out = (Path(args.out) if args.out
           else results_dir() / f"floors-{args.scale}{_policy_suffix(args)}.json")
    run_floors_study(tuple(args.bodies), args.scale, tuple(args.seeds),
                     command=args.command_line, path=out, policy=args.policy)
    print(f"results: {out}")
    return 0


def _robot_latent(args: argparse.Namespace) -> int:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    from iida_lite.experiments.robot_latent import (
        RobotLatentConfig,
        plot_robot_latent,
        run_robot_latent,
    )
    from iida_lite.io import save_figure
    from iida_lite.paths import results_dir
    from iida_lite.style import apply_style

    cfg = RobotLatentConfig(seeds=tuple(args.seeds), scale=args.scale, steps=args.steps,
                            device=args.device)
    out = Path(args.out) if args.out else results_dir() / f"robot-latent-{args.scale}.json"
    res = run_robot_latent(cfg, out, command=args.command_line, run=args.run)
    apply_style()
    save_figure(plot_robot_latent(res)[0].figure, out.with_suffix(".png"))
    for enc, rows in res["sc"].items():
        print(f"{enc:<18} self-consistency at N = {res['sizes']}: "
              + " ".join(f"{v:.2f}" for v in np.mean(rows, axis=0)))
    print(f"results: {out}")
    return 0


def _course_export(args: argparse.Namespace) -> int:
    from iida_lite.course.export import export

    out = export(args.chapter, Path(args.out), secret=args.secret)
    print(f"instructor version (nbgrader course folder): {out['instructor']}\n"
          f"student version: {out['student']}")
    return 0


def _course_grade(args: argparse.Namespace) -> int:
    from iida_lite.course.export import CELL_LIMIT, grade

    args.cell_limit = CELL_LIMIT if args.cell_limit is None else args.cell_limit

    rows = grade(Path(args.submissions), Path(args.out), time_limit=args.time_limit,
                 smoke=not args.full, cell_limit=args.cell_limit,
                 students=tuple(args.student or ()), jobs=args.jobs, secret=args.secret)
    flagged = sorted({r["student"] for r in rows if r["notebook_status"].startswith("flagged")})
    if flagged:
        print(f"flagged (scored zero; read their notebooks): {', '.join(flagged)}")
    print(f"{len(rows)} rows: {args.out}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from iida_lite.experiments.reproduce import render_manifest, reproduce, results_tables
    from iida_lite.paths import results_dir

    launch_settings(args)  # bad launcher flags fail here, before any work
    launch_args: list[str] = []
    if args.launcher:
        for flag, value in (("--launcher", args.launcher), ("--jobs", args.jobs),
                            ("--partition", args.partition), ("--gpus", args.gpus),
                            ("--time-limit", args.time_limit),
                            ("--array-parallelism", args.array_parallelism),
                            ("--cpus-per-job", args.cpus_per_job), ("--mem-gb", args.mem_gb),
                            ("--log-dir", args.log_dir),
                            ("--submitit-cluster", args.submitit_cluster)):
            if value is not None:
                launch_args += [flag, str(value)]
    out = Path(args.out) if args.out else results_dir() / f"reproduce-{args.scale}"
    manifest = reproduce(args.scale, out, args.only, tuple(args.seeds), args.methods,
                         args.steps, args.device, launch_args, run=main,
                         command=args.command_line)
    print(render_manifest(manifest))
    tables = results_tables(out)
    if tables:
        print(tables)
    print(f"manifest: {out / 'manifest.json'}")
    return 1 if any(e["status"] == "failed" for e in manifest["products"].values()) else 0


def _show(args: argparse.Namespace) -> int:
    import json

    from iida_lite.experiments.results import load_results, merge_results, render_table
    from iida_lite.experiments.table2 import TABLE2_FORMAT, load_table2
    from iida_lite.experiments.table2_render import render_table2

    def fmt(path: str) -> object:
        try:
            return json.loads(Path(path).read_text()).get("format")
        except (OSError, ValueError, AttributeError):
            return None  # the loaders below say what is wrong with it

    table2 = [p for p in args.paths if fmt(p) == TABLE2_FORMAT]
    tables = [p for p in args.paths if p not in table2]
    for p in table2:
        print(render_table2(load_table2(p)))
    if tables:
        print(render_table(merge_results([load_results(p) for p in tables])))
    return 0


def _checkpoints(args: argparse.Namespace) -> int:
    # lazy: the notebook stack is needed by this command only
    from iida_lite.course.checkpoints import (
        build_checkpoints,
        build_table1,
        format_manifest,
        format_replay,
        replay_evaluation_sets,
        verify_checkpoints,
    )

    if args.action == "build":
        from iida_lite.modes import checkpoint_dir  # lazy, as above
        from iida_lite.paths import IN_CHECKOUT, require_checkout

        if not IN_CHECKOUT and checkpoint_dir().is_relative_to(Path(__file__).parent):
            # an installed wheel: never write into site-packages
            require_checkout("checkpoints build into the shipped folder (or set "
                             "IIDA_CHECKPOINTS to another folder)")
        if not args.notebooks and not args.table1:
            raise ValueError("checkpoints build needs the notebooks to run (e.g. "
                             "notebooks/03_average_pooling.ipynb) or --table1 TASK")
        if args.table1:
            build_table1(args.table1, args.methods)
        if args.notebooks:
            build_checkpoints(args.notebooks, timeout_s=args.timeout)
    if args.action in ("build", "list"):
        print(format_manifest())
    problems = verify_checkpoints()
    for line in problems:
        print(f"problem: {line}")
    if args.action == "verify" and not problems:
        print("every shipped checkpoint matches the manifest and its recorded evaluation MSE")
        if args.simulate:
            replay = replay_evaluation_sets()
            print(format_replay(replay))
            problems = [r for r in replay if r["ok"] is False]
    return 1 if problems else 0


def _args_datasets(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``datasets``'s arguments."""
    p.add_argument("--task", choices=names.single_step, default="slide_puck")
    p.add_argument("--scale", choices=names.scales, default="paper")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-cache", action="store_true", help="simulate even if cached")
    p.set_defaults(func=_datasets)


def _args_stops(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``stops``'s arguments."""
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--census-n", type=int, default=1000,
                   help="parameter draws of the rest-force census")
    p.add_argument("--out", default=None, help="JSON (default: results/stops-slide_puck.json)")
    p.set_defaults(func=_stops)


def _args_reproduce(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``reproduce``'s arguments."""
    p.add_argument("--scale", choices=names.scales, default="smoke")
    p.add_argument("--only", nargs="+", default=None, metavar="PRODUCT",
                   help="products (e.g. table1-hopper, or a prefix: table1, latent, openloop)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--methods", nargs="+", default=None,
                   help="Table I methods (default: all six)")
    p.add_argument("--steps", type=int, default=None, help="override gradient steps")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None,
                   help="folder of every output and manifest.json (default: "
                        "results/reproduce-SCALE)")
    add_launch_flags(p)
    p.set_defaults(func=_reproduce)


def _args_ceiling(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``ceiling``'s arguments."""
    p.add_argument("--tasks", nargs="+", choices=names.tasks, default=None,
                   help="only these tasks (default: every shipped Table I file with DR)")
    p.add_argument("--max-train-envs", type=int, default=100,
                   help="training environments averaged for the shift (default 100)")
    p.add_argument("--out", default=None, help="JSON (default: results/ceiling.json)")
    p.set_defaults(func=_ceiling)


def _args_ksweep(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``ksweep``'s arguments."""
    p.add_argument("--bodies", nargs="+", choices=names.bodies,
                   default=["swimmer", "humanoid"])
    p.add_argument("--ks", nargs="+", type=int, default=[10, 30, 100],
                   help="training-environment counts")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--methods", nargs="+", default=["dr", "explicit", "iida-mean"])
    p.add_argument("--out", default=None, help="JSON (default: results/ksweep-cpu.json)")
    p.set_defaults(func=_ksweep)


def _args_floors(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``floors``'s arguments."""
    p.add_argument("--bodies", nargs="+", choices=names.bodies, default=names.bodies)
    p.add_argument("--scale", choices=names.scales, default="cpu")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--out", default=None,
                   help="JSON (default: results/floors-SCALE.json, or "
                        "floors-SCALE-sac-policy.json with --policy sac)")
    add_policy_flag(p)
    p.set_defaults(func=_floors)


def _args_table1(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``table1``'s arguments."""
    p.add_argument("--task", choices=names.tasks, default="slide_puck")
    p.add_argument("--methods", nargs="+", default=names.methods)
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--scale", choices=names.scales, default="paper")
    p.add_argument("--n-context", type=int, default=None,
                   help="context points (default: 8 single-step, 128 multi-step)")
    p.add_argument("--steps", type=int, default=None, help="override gradient steps")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="results JSON (default: results/...)")
    p.add_argument("--restart", action="store_true", help="ignore an existing results file")
    p.add_argument("--edits", choices=["mjspec", "original"], default="mjspec",
                   help="bodies: 'original' compiles Hopper/Swimmer environments with the "
                        "original code's runtime edits (stale inertia), to measure their "
                        "effect")
    p.add_argument("--variant", default="",
                   help="label of a control experiment (its own table block), e.g. "
                        "dr-imaml-budget")
    add_policy_flag(p)
    p.add_argument("--reuse", default=None, metavar="OLD_RESULTS",
                   help="copy the runs of an older all-slides-selected file that the at-rest "
                        "rule cannot change (every val and test slide at rest) instead of "
                        "training them again")
    p.add_argument("--select", choices=["all", "at_rest"], default=None,
                   help="validation MSE that keeps a checkpoint (default: at_rest for "
                        "single-step tasks, all for the bodies; 'all' is the old rule)")
    p.add_argument("--override", action="append", default=[], metavar="METHOD.FIELD=VALUE",
                   help="model field override, e.g. imaml.hidden=128,128 (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any setting, one dotted syntax (repeatable): an experiment field "
                        "(n_context=8), train.FIELD (train.lr=2e-3) or model.METHOD.FIELD "
                        "(model.imaml.hidden=128,128); applied after the flags")
    add_launch_flags(p)
    p.set_defaults(func=_table1)


def _args_latent(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``latent``'s arguments."""
    p.add_argument("--task", choices=names.single_step, default="slide_puck")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--scale", choices=names.scales, default="paper")
    p.add_argument("--steps", type=int, default=None,
                   help="training steps, as given to table1 (its models are reused)")
    p.add_argument("--variable-n", nargs="*", default=names.iida, metavar="ENCODER",
                   help="encoders also trained with a variable context size")
    p.add_argument("--grid", default="iida-mean", help="encoder of the train x test N grid "
                   "('' to skip)")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="study JSON (default: results/...)")
    p.add_argument("--restart", action="store_true", help="ignore an existing study file")
    add_launch_flags(p)
    p.set_defaults(func=_latent)


def _args_openloop(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``openloop``'s arguments."""
    p.add_argument("--task", choices=names.bodies, default="hopper")
    p.add_argument("--methods", nargs="+", default=names.methods)
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--scale", choices=names.scales, default="cpu")
    p.add_argument("--horizon", type=int, default=20)
    p.add_argument("--n-starts", type=int, default=64, help="start states per test environment")
    p.add_argument("--steps", type=int, default=None, help="as table1's --steps")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="JSON (default: results/openloop-...)")
    add_policy_flag(p)
    add_launch_flags(p)
    p.set_defaults(func=_openloop)


def _args_table2(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``table2``'s arguments."""
    p.add_argument("--methods", nargs="+", default=names.methods)
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--scale", choices=names.scales, default="cpu")
    p.add_argument("--steps", type=int, default=None, help="as table1's --steps")
    p.add_argument("--goals-per-object", type=int, default=None, help="default: all 20")
    p.add_argument("--objects", nargs="*", default=None, help="default: the ten test objects")
    p.add_argument("--sweep", nargs="+", default=names.iida, metavar="METHOD",
                   help="methods also run with other context sizes on the first seed "
                        "(default: every IIDA encoder; --no-sweep for none); a file without "
                        "a sweep, or with a smaller one, gains it")
    p.add_argument("--no-sweep", dest="sweep", action="store_const", const=[],
                   help="no context sweep")
    p.add_argument("--sweep-sizes", nargs="*", type=int, default=[0, 2, 8],
                   help="the other context sizes of --sweep")
    p.add_argument("--no-camera", action="store_true", help="read positions from the simulator")
    p.add_argument("--only-seeds", nargs="*", type=int, default=None,
                   help="run only these seeds' blocks (several processes may share one file)")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="JSON (default: results/table2-...)")
    add_launch_flags(p)  # trains the models first as launcher jobs, then runs the trials
    p.set_defaults(func=_table2)


def _args_noise_facts(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``noise-facts``'s arguments."""
    p.add_argument("--preset", choices=["clean", "realistic", "paper"], default="paper")
    p.add_argument("--task-version", type=int, choices=[1, 2], default=2)
    p.add_argument("--seed", type=int, default=0, help="the arm's seed")
    p.add_argument("--repeats", type=int, default=30, help="repeats of each identical slide")
    p.add_argument("--oracle-goals", type=int, default=100)
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--out", default=None,
                   help="JSON (default: results/noise-facts-v<version>-<preset>.json)")
    p.set_defaults(func=_noise_facts)


def _args_robot_latent(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``robot-latent``'s arguments."""
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--scale", choices=names.scales, default="cpu")
    p.add_argument("--steps", type=int, default=None, help="as table1's --steps")
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default=None, help="JSON (default: results/robot-latent-...)")
    p.set_defaults(func=_robot_latent)


def _args_course(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``course``'s arguments."""
    course = p.add_subparsers(dest="course_command", required=True)
    q = course.add_parser("export", help="write DIR/instructor (nbgrader source) and "
                                         "DIR/student for one chapter or all")
    q.add_argument("--chapter", required=True, help="two digits (00..10) or 'all'")
    q.add_argument("--out", required=True, help="folder to write, outside the repository")
    q.add_argument("--secret", default=None,
                   help="any text you keep: draws this term's hidden-test seeds (default: "
                        "a fresh random one per export); give the same to course grade")
    q.set_defaults(func=_course_export)
    q = course.add_parser("grade", help="execute every submitted notebook in grading mode and "
                                        "write one CSV row per student and exercise")
    q.add_argument("submissions", help="folder of SUBMISSIONS/<student>/<notebook>.ipynb")
    q.add_argument("--out", default="grades.csv", help="CSV to write (default: grades.csv)")
    q.add_argument("--time-limit", type=float, default=600.0,
                   help="seconds per notebook (default: 600)")
    q.add_argument("--cell-limit", type=float, default=None,
                   help="seconds per cell before it is interrupted (default: "
                        "export.CELL_LIMIT)")
    q.add_argument("--student", action="append", metavar="NAME",
                   help="grade only this student folder (repeatable)")
    q.add_argument("--jobs", type=int, default=1,
                   help="submissions graded at once, each in its own kernel (default: 1)")
    q.add_argument("--secret", default=None,
                   help="the --secret given to course export (hidden seeds of that term)")
    q.add_argument("--full", action="store_true", help="full mode instead of smoke mode")
    q.set_defaults(func=_course_grade)


def _args_show(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``show``'s arguments."""
    p.add_argument("paths", nargs="+")
    p.set_defaults(func=_show)


def _args_checkpoints(p: argparse.ArgumentParser, names: _Choices) -> None:
    """``checkpoints``'s arguments."""
    p.add_argument("action", choices=["build", "list", "verify"])
    p.add_argument("notebooks", nargs="*", help="build: the notebooks to run")
    p.add_argument("--timeout", type=int, default=7200, help="build: seconds per notebook")
    p.add_argument("--simulate", action="store_true",
                   help="verify: also simulate every evaluation set again with the installed "
                        "MuJoCo and check the checkpoints' error on it")
    p.add_argument("--table1", choices=names.tasks, default=None,
                   help="build: the seed-0 cpu-scale Table I models of this task")
    p.add_argument("--methods", nargs="+", choices=names.methods, default=None,
                   help="build --table1: which methods (default: all six)")
    p.set_defaults(func=_checkpoints)


#: Every command but ``policy`` (its own parser) and ``robot`` (``robot.cli``): its help
#: line and the function that adds its arguments (called only for the command being run).
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser, _Choices], None]]] = {
    "datasets": ("simulate (and cache) a single-step task's datasets",
        _args_datasets),
    "stops": (("Slide Puck: how slides end per seed and split, and why some never stop"
               " (wind off / tilt off re-simulation)"),
        _args_stops),
    "reproduce": (("every table and figure we have (Table I, latent, open loop, Table II, "
                   "robot latents), with a manifest"),
        _args_reproduce),
    "ceiling": (("every Table I task: the oracle ceiling (DR plus the exact environment "
                 "shift) for every shipped seed"),
        _args_ceiling),
    "ksweep": (("bodies: DR, explicit ID and IIDA average against the number of "
                "training environments (CPU scale)"),
        _args_ksweep),
    "floors": (("bodies: the context-free floors of the test splits (test spread and "
                "train-mean bound)"),
        _args_floors),
    "table1": ("train and evaluate methods: one task of Table I",
        _args_table1),
    "latent": (("context-size sweep, self-consistency, probe, N grid (notebook 09 in "
                "full)"),
        _args_latent),
    "openloop": (("open-loop k-step error of every method on a body (reuses the table1 "
                  "models)"),
        _args_openloop),
    "table2": (("Table II on the simulated arm: CEM slides to the goals of the unseen "
                "test objects (reuses the table1 models)"),
        _args_table2),
    "noise-facts": (("what a noise preset does on the simulated arm: repeat spread and the "
                     "oracle, against the paper's facts (exit 1 if one fails)"),
        _args_noise_facts),
    "robot-latent": (("self-consistency and t-SNE of the robot models' latents (reuses the "
                      "table1 models)"),
        _args_robot_latent),
    "course": (("course assignments: export student and instructor versions, grade a "
                "class (see docs/teaching.md)"),
        _args_course),
    "show": (("print results files (Table I or Table II) beside the paper's (files of"
              " one task are joined)"),
        _args_show),
    "checkpoints": (("the shipped checkpoints of load mode: build (run notebooks in load "
                     "mode, ship what they train), list, verify"),
        _args_checkpoints),
}


def build_parser(commands: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The command line's parser. ``commands``: build the arguments of only these subcommands
    (None: all of them); every subcommand is listed either way. ``main`` passes the one it runs,
    so that ``--help`` imports neither torch nor MuJoCo and each command imports what it uses
    (the choice lists come from the rooms that define them, imported on first use)."""
    parser = argparse.ArgumentParser(prog="python -m iida_lite", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    names = _Choices()
    for name, (help_text, add_arguments) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        if commands is None or name in commands:
            add_arguments(p, names)
    sub.add_parser("policy", add_help=False,
                   help="train a behaviour policy: --algo ars (linear, default) or sac "
                        "(python -m iida_lite policy --help)")
    from iida_lite.robot.cli import add_parser as add_robot_parser
    add_robot_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["policy"]:  # the behaviour-policy trainer parses its own arguments
        from iida_lite.data.policy_training import main as policy_main

        return policy_main(argv[1:])
    try:
        # build the arguments of the command being run only (no command: none, for --help);
        # inside the try: a choice list may import a room that refuses a bad MUJOCO_GL
        args = build_parser(commands=argv[:1]).parse_args(argv)
        # what made a product: this command line, whoever called main (reproduce passes its
        # own)
        args.command_line = "python -m iida_lite " + shlex.join(argv)
        # the command line trains what it is asked at the scale it names; load mode (shipped
        # checkpoints instead of training) is the notebooks' default, not the experiments'
        default_to_full()
        # the run mode and checkpoint options, decided once here and passed to every study
        from iida_lite.modes import RunSettings, decide

        args.run = decide(RunSettings.from_environment())
        return args.func(args)
    # bad input: a message, not a traceback. The package's own errors are ValueErrors (an
    # unknown name is checks.UnknownNameError, a KeyError too); a bare KeyError is a bug and
    # keeps its traceback, as every other exception does
    except (ValueError, OSError) as err:
        if os.environ.get("IIDA_DEBUG"):  # IIDA_DEBUG=1 shows where an error came from
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
