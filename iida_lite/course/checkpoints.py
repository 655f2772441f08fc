"""The shipped checkpoints behind load mode: build them by running notebooks, list and verify them.

    python -m iida_lite checkpoints build notebooks/03_average_pooling.ipynb
    python -m iida_lite checkpoints build --table1 slide_puck --methods dr iida-mean
    python -m iida_lite checkpoints list
    python -m iida_lite checkpoints verify

``build`` executes each notebook in load mode with ``IIDA_CHECKPOINTS_BUILD=1``: every model the
notebook trains (because no checkpoint was shipped for it) is written into the checkpoint folder
(``data/checkpoints/``, or ``IIDA_CHECKPOINTS``) with its manifest entry, which records this
command. Executed notebooks are thrown away (the repository keeps notebooks without outputs).
``build --table1 TASK`` trains the seed-0 models of Table I's ``cpu`` scale on ``TASK`` -- the
models that load mode shows wherever a chapter uses a Table I method -- and prints their test
MSE beside the shipped cpu-scale results file's seed-0 row.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from iida_lite.modes import RunSettings, checkpoint_dir
from iida_lite.train.cached import (
    DATA_RTOL,
    EVAL_FOLDER,
    MANIFEST,
    ShippedCheckpointError,
    eval_mse,
    load_verified,
    manifest,
)

#: The most the shipped checkpoints may weigh together (the teaching issue's budget).
MAX_TOTAL_BYTES = 25 * 2**20


def run_notebook(path: str | Path, timeout_s: int, env: dict[str, str] | None = None) -> float:
    """Execute a notebook as a reader's Jupyter would (``nbclient``, kernel ``python3``, its
    own folder as working directory), in ``env`` (default: this process's environment);
    returns its wall seconds. A cell that raises raises nbclient's ``CellExecutionError``
    with its traceback. The executed copy is thrown away."""
    import nbformat  # only running notebooks needs the notebook stack
    from nbclient import NotebookClient

    path = Path(path).resolve()
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=timeout_s, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    start = time.perf_counter()
    if env is None:
        client.execute()
    else:
        client.execute(env=env)
    return time.perf_counter() - start


#: Variables of the caller's environment a reader's first run must not inherit.
_NOT_A_READERS = ("IIDA_SMOKE", "IIDA_MODE", "IIDA_CHECKPOINTS", "IIDA_CHECKPOINTS_BUILD")


def first_run_env(root: str | Path) -> dict[str, str]:
    """The environment of a reader's first run: load mode, ``IIDA_CHECKPOINTS_STRICT=1`` (a
    model that is not shipped is an error), the shipped checkpoints, and a fresh cache and
    results folder under ``root`` (the CI test and ``benchmarks/bench_load_mode.py``)."""
    root = Path(root)
    env = {k: v for k, v in os.environ.items() if k not in _NOT_A_READERS}
    env.setdefault("MUJOCO_GL", "egl")
    env.update({"IIDA_MODE": "load", "IIDA_CHECKPOINTS_STRICT": "1",
                "IIDA_CACHE": str(root / "cache"), "IIDA_RESULTS": str(root / "results")})
    return env


def build_checkpoints(notebooks: list[str | Path], timeout_s: int = 7200) -> dict[str, float]:
    """Execute ``notebooks`` in load mode, shipping every model they train; returns wall
    seconds per notebook. Raises ``FileNotFoundError`` for a missing notebook before running
    any."""
    paths = [Path(nb).resolve() for nb in notebooks]
    missing = [str(p) for p in paths if not p.is_file() or p.suffix != ".ipynb"]
    if missing:
        raise FileNotFoundError(f"not notebooks: {missing}")
    checkpoint_dir().mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    for path in paths:
        with _BuildEnv(f"python -m iida_lite checkpoints build notebooks/{path.name}"):
            times[path.name] = run_notebook(path, timeout_s)
        print(f"{path.name}: {times[path.name]:.0f} s")
    return times


class _BuildEnv:
    """Load mode with ``IIDA_CHECKPOINTS_BUILD=1`` and ``command`` recorded, restored on exit."""

    KEYS = ("IIDA_MODE", "IIDA_SMOKE", "IIDA_CHECKPOINTS_BUILD", "IIDA_CHECKPOINTS_COMMAND")

    def __init__(self, command: str) -> None:
        self.command = command

    def __enter__(self) -> _BuildEnv:
        self.saved = {k: os.environ.get(k) for k in self.KEYS}
        os.environ.pop("IIDA_SMOKE", None)
        os.environ.update({"IIDA_MODE": "load", "IIDA_CHECKPOINTS_BUILD": "1",
                           "IIDA_CHECKPOINTS_COMMAND": self.command})
        return self

    def __exit__(self, *exc: object) -> None:
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def build_table1(task: str, methods: list[str] | None = None) -> list[dict[str, Any]]:
    """Train (and ship) the seed-0 ``cpu``-scale Table I models of ``task``; returns the runs,
    each with the shipped results file's test MSE of the same method and seed beside it
    (``shipped_test_mse``, None where that file has no such run)."""
    import tempfile

    # lazy: the experiment runner pulls in MuJoCo and the models; listing needs neither
    from iida_lite.experiments import paper
    from iida_lite.experiments.results import load_results
    from iida_lite.experiments.scales import ExperimentConfig
    from iida_lite.experiments.table1 import run_experiment
    from iida_lite.paths import DATA_DIR

    methods = list(methods or paper.METHODS)
    exp = ExperimentConfig(task=task, methods=tuple(methods), seeds=(0,), scale="cpu")
    command = (f"python -m iida_lite checkpoints build --table1 {task} --methods "
               + " ".join(methods))
    checkpoint_dir().mkdir(parents=True, exist_ok=True)
    shipped_file = DATA_DIR / "results" / f"table1-{task}-cpu.json"
    shipped = ({(r["method"], r["seed"]): r["test_mse"]
                for r in load_results(shipped_file)["runs"]} if shipped_file.exists() else {})
    # load mode that ships what it trains, passed down explicitly: a run mode decided earlier
    # by the command line (full) must not apply here
    run = RunSettings(mode="load", checkpoints=checkpoint_dir(), build=True, command=command)
    with _BuildEnv(command), tempfile.TemporaryDirectory() as tmp:
        res = run_experiment(exp, Path(tmp) / "runs.json", command=command, run=run)
    runs = []
    for r in res["runs"]:
        runs.append({**r, "shipped_test_mse": shipped.get((r["method"], r["seed"]))})
        ref = runs[-1]["shipped_test_mse"]
        print(f"{task} {r['method']}: test MSE {r['test_mse']:.4e}" +
              (f" (shipped cpu-scale file, seed 0: {ref:.4e})" if ref is not None else ""))
    return runs


def verify_checkpoints(folder: Path | None = None) -> list[str]:
    """Problems with the shipped checkpoints (empty list: all good): no folder or no manifest;
    a listed file missing, or one that fails load mode's own check (``load_verified``: sha256,
    size, loading, its MSE on its shipped evaluation set against the recorded one); a file the
    manifest does not list (a checkpoint or an evaluation set); or a total over
    ``MAX_TOTAL_BYTES``."""
    folder = folder or checkpoint_dir()
    if not folder.is_dir():
        return [f"{folder}: no such folder (IIDA_CHECKPOINTS, or data/checkpoints)"]
    if not (folder / MANIFEST).is_file():
        return [f"{folder}: no {MANIFEST} (nothing is shipped, or the manifest was lost)"]
    doc = manifest(folder)
    problems: list[str] = []
    listed = doc["models"]
    for name, entry in listed.items():
        try:
            load_verified(name, entry, folder)
        except ShippedCheckpointError as err:
            problems.append(f"{name}: {err}")
    for path in sorted(folder.glob("*.pt")):
        if path.name not in listed:
            problems.append(f"{path.name}: not in the manifest")
    used = {e.get("eval", {}).get("file") for e in listed.values()}
    for path in sorted((folder / EVAL_FOLDER).glob("*")):
        if path.relative_to(folder).as_posix() not in used:
            problems.append(f"{path.relative_to(folder).as_posix()}: an evaluation set no "
                            "checkpoint uses")
    total = shipped_bytes(folder)
    if total > MAX_TOTAL_BYTES:
        problems.append(f"total {total / 2**20:.1f} MiB is over the {MAX_TOTAL_BYTES / 2**20:.0f} "
                        "MiB budget")
    return problems


def shipped_bytes(folder: Path | None = None) -> int:
    """Bytes of the shipped checkpoints and their evaluation sets (what the budget counts)."""
    folder = folder or checkpoint_dir()
    doc = manifest(folder)
    evals = {e["eval"]["file"] for e in doc["models"].values() if "eval" in e}
    return (sum(e["bytes"] for e in doc["models"].values())
            + sum((folder / f).stat().st_size for f in evals if (folder / f).is_file()))


def replay_evaluation_sets(folder: Path | None = None) -> list[dict[str, Any]]:
    """Simulate every shipped evaluation set again with the installed MuJoCo
    (``data.resimulate``) and evaluate its checkpoints on the replayed data.

    Returns one row per evaluation set: ``file``, ``rows``, ``max_abs_diff`` and
    ``median_abs_diff`` (``Replay``; state units), ``ratios`` ``{checkpoint: MSE on the
    replay / recorded MSE}``, ``ok`` (every ratio within ``DATA_RTOL``; ``None`` for a set
    that cannot be replayed, a robot log), and the MuJoCo that made the checkpoints and the
    one installed. How a simulator build that differs in substance is detected and named, not
    trusted."""
    import mujoco

    # lazy: replaying needs MuJoCo and the data room; list and verify need neither
    from iida_lite.data.context import ContextDataset
    from iida_lite.data.resimulate import can_resimulate, resimulate

    folder = folder or checkpoint_dir()
    models = manifest(folder)["models"]
    by_file: dict[str, list[str]] = {}
    for name, entry in sorted(models.items()):
        by_file.setdefault(entry["eval"]["file"], []).append(name)
    rows = []
    for file, names in sorted(by_file.items()):
        data = ContextDataset.load(folder / file)
        made = sorted({models[n].get("versions", {}).get("mujoco", "?") for n in names})
        row: dict[str, Any] = {"file": file, "rows": data.n_transitions, "made_with": made,
                               "installed": mujoco.__version__}
        if not can_resimulate(data):
            rows.append({**row, "ok": None, "ratios": {}, "max_abs_diff": None,
                         "median_abs_diff": None})
            continue
        replay = resimulate(data)
        again = replay.replaced(data)
        ratios = {}
        for name in names:
            ev = models[name]["eval"]
            model = load_verified(name, models[name], folder).model
            ratios[name] = eval_mse(model, again, int(ev["n_context"])) / float(ev["mse"])
        rows.append({**row, "max_abs_diff": replay.max_abs_diff,
                     "median_abs_diff": replay.median_abs_diff, "ratios": ratios,
                     "ok": all(abs(r - 1) <= DATA_RTOL for r in ratios.values())})
    return rows


def format_replay(rows: list[dict[str, Any]]) -> str:
    """``replay_evaluation_sets``'s rows as lines, a problem line for each set that moved."""
    out = []
    for r in rows:
        if r["ok"] is None:
            out.append(f"{r['file']}: not simulated again (a log of the arm, not a simulation)")
            continue
        worst = max(r["ratios"].values(), key=lambda x: abs(x - 1))
        out.append(f"{r['file']}: {r['rows']} transitions simulated again with MuJoCo "
                   f"{r['installed']} (checkpoints made with {', '.join(r['made_with'])}): "
                   f"next states moved by {r['median_abs_diff']:.1e} (median), at most "
                   f"{r['max_abs_diff']:.1e}; the checkpoints' MSE x{worst:.5f} of the recorded"
                   + ("" if r["ok"] else f" -- problem: beyond {DATA_RTOL:g}, the simulation "
                      "differs in substance"))
    return "\n".join(out)


def format_manifest(folder: Path | None = None) -> str:
    """One line per shipped checkpoint and the total size."""
    doc = manifest(folder)
    rows = [f"{'file':<40} {'method':<17} {'seed':>4} {'steps':>6} {'prec':<7} {'KiB':>7}  "
            "command"]
    total = 0
    for name, e in sorted(doc["models"].items()):
        total += e["bytes"]
        rows.append(f"{name:<40} {e['method']:<17} {e['seed']:>4} {e['steps']:>6} "
                    f"{e['precision']:<7} {e['bytes'] / 1024:7.0f}  {e['command']}")
    evals = shipped_bytes(folder) - total
    rows.append(f"{len(doc['models'])} checkpoints, {total / 2**20:.2f} MiB in all, and "
                f"{evals / 2**20:.2f} MiB of evaluation sets")
    return "\n".join(rows)
