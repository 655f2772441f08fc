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

from iida_lite.io import sha256_file
from iida_lite.modes import checkpoint_dir
from iida_lite.train.cached import manifest
from iida_lite.train.checkpoints import load_checkpoint

#: The most the shipped checkpoints may weigh together (the teaching issue's budget).
MAX_TOTAL_BYTES = 25 * 2**20


def build_checkpoints(notebooks: list[str | Path], timeout_s: int = 7200) -> dict[str, float]:
    """Execute ``notebooks`` in load mode, shipping every model they train; returns wall
    seconds per notebook. Raises ``FileNotFoundError`` for a missing notebook before running
    any."""
    import nbformat  # only the build needs the notebook stack
    from nbclient import NotebookClient

    paths = [Path(nb).resolve() for nb in notebooks]
    missing = [str(p) for p in paths if not p.is_file() or p.suffix != ".ipynb"]
    if missing:
        raise FileNotFoundError(f"not notebooks: {missing}")
    checkpoint_dir().mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        start = time.perf_counter()
        with _BuildEnv(f"python -m iida_lite checkpoints build notebooks/{path.name}"):
            NotebookClient(nb, timeout=timeout_s, kernel_name="python3",
                           resources={"metadata": {"path": str(path.parent)}}).execute()
        times[path.name] = time.perf_counter() - start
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
    with _BuildEnv(command), tempfile.TemporaryDirectory() as tmp:
        res = run_experiment(exp, Path(tmp) / "runs.json", command=command)
    runs = []
    for r in res["runs"]:
        runs.append({**r, "shipped_test_mse": shipped.get((r["method"], r["seed"]))})
        ref = runs[-1]["shipped_test_mse"]
        print(f"{task} {r['method']}: test MSE {r['test_mse']:.4e}" +
              (f" (shipped cpu-scale file, seed 0: {ref:.4e})" if ref is not None else ""))
    return runs


def verify_checkpoints(folder: Path | None = None) -> list[str]:
    """Problems with the shipped checkpoints (empty list: all good): a listed file missing, a
    digest or size that differs from the manifest, a file the manifest does not list, a file
    that does not load, or a total over ``MAX_TOTAL_BYTES``."""
    folder = folder or checkpoint_dir()
    doc = manifest(folder)
    problems: list[str] = []
    listed = doc["models"]
    for name, entry in listed.items():
        path = folder / name
        if not path.is_file():
            problems.append(f"{name}: listed in the manifest but missing")
            continue
        if sha256_file(path) != entry["sha256"] or path.stat().st_size != entry["bytes"]:
            problems.append(f"{name}: sha256 or size differs from the manifest")
            continue
        try:
            load_checkpoint(path)
        except ValueError as err:
            problems.append(f"{name}: {err}")
    if folder.is_dir():
        for path in sorted(folder.glob("*.pt")):
            if path.name not in listed:
                problems.append(f"{path.name}: not in the manifest")
    total = sum(e["bytes"] for e in listed.values())
    if total > MAX_TOTAL_BYTES:
        problems.append(f"total {total / 2**20:.1f} MiB is over the {MAX_TOTAL_BYTES / 2**20:.0f} "
                        "MiB budget")
    return problems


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
    rows.append(f"{len(doc['models'])} checkpoints, {total / 2**20:.2f} MiB in all")
    return "\n".join(rows)
