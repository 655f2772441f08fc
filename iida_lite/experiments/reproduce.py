"""One command for every table and figure of the paper that the course has.

    python -m iida_lite reproduce --scale smoke                     # all of it, small
    python -m iida_lite reproduce --scale paper --launcher slurm --partition gpu --gpus 1 \\
        --log-dir /shared/iida-logs
    python -m iida_lite reproduce --scale smoke --only table1-robot_slide --seeds 0

Products, in the order they run (later ones reuse the models of earlier ones through the model
cache): Table I, one results file per task (``table1-<task>``); the latent studies of the
single-step tasks (``latent-<task>``: context-size sweep, self-consistency, probe, N grid; JSON
and figure); the open-loop curves of the bodies (``openloop-<body>``: JSON and figure); Table II
on the simulated arm (``table2``) and the robot latents (``robot-latent``: JSON and figure).
Each runs through its own command (``python -m iida_lite table1 ...``), so each resumes: a
rerun computes only what its files lack.

``<out>/manifest.json`` (rewritten after every product) lists every product, selected or not,
with its command, output files, status (``"ran"``, ``"cache hit"``: its results were already
complete and no model was trained, ``"failed"`` with its traceback or message,
``"not selected"``; ``"pending"`` until its turn), wall time, how many models it trained
(new files in the model cache) and, for Table I, how many runs its file held before and after.
At the end the results table of ``docs/results.md`` is printed from the Table I files in
``<out>``, with Table II when it ran.
"""

from __future__ import annotations

import contextlib
import io
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from iida_lite.envs.registry import BODIES, SINGLE_STEP_TASKS
from iida_lite.experiments import paper
from iida_lite.experiments.report import table_rows
from iida_lite.experiments.results import load_results
from iida_lite.experiments.table2 import TABLE2, load_table2
from iida_lite.experiments.table2_render import render_table2
from iida_lite.io import file_header, read_json, write_json
from iida_lite.modes import run_tag
from iida_lite.train.cached import trained_under

MANIFEST_FORMAT = "iida-lite-reproduce-manifest"
MANIFEST_VERSION = 1
TABLE1_TASKS: tuple[str, ...] = (*SINGLE_STEP_TASKS, *BODIES, "robot_slide")
#: Table II's settings per scale beyond the models' (smoke: 2 goals per object, no context
#: sweep, simulator positions instead of the camera; otherwise the paper's protocol).
TABLE2_ARGS: dict[str, list[str]] = {"smoke": ["--goals-per-object", "2", "--sweep",
                                               "--no-camera"]}


@dataclass(frozen=True)
class Product:
    """One table or figure: ``name``, its ``kind`` (the CLI command), its arguments beyond the
    shared ones, and the stem of its output file (``<out>/<stem>.json``, figures ``.png``)."""

    name: str
    kind: str
    args: tuple[str, ...]
    stem: str
    figure: bool = False
    takes_methods: bool = True
    launches: bool = False


def products(scale: str) -> list[Product]:
    """Every product at ``scale``, in run order."""
    out = [Product(f"table1-{t}", "table1", ("--task", t), f"table1-{t}-{scale}", launches=True)
           for t in TABLE1_TASKS]
    out += [Product(f"latent-{t}", "latent", ("--task", t), f"latent-{t}-{scale}", figure=True,
                    takes_methods=False, launches=True) for t in SINGLE_STEP_TASKS]
    out += [Product(f"openloop-{b}", "openloop", ("--task", b), f"openloop-{b}-{scale}",
                    figure=True, launches=True) for b in BODIES]
    out.append(Product("table2", "table2", tuple(TABLE2_ARGS.get(scale, [])),
                       f"table2-robot_slide-{scale}"))
    out.append(Product("robot-latent", "robot-latent", (), f"robot-latent-{scale}", figure=True,
                       takes_methods=False))
    return out


def select(all_products: Sequence[Product], only: Sequence[str] | None) -> list[str]:
    """Names of the products ``only`` picks (a name, or a prefix such as ``table1``); every
    product when None. Unknown names raise ``ValueError`` listing the known ones."""
    names = [p.name for p in all_products]
    if not only:
        return names
    picked = []
    for item in only:
        hits = [n for n in names if n == item or n.startswith(item + "-")]
        if not hits:
            raise ValueError(f"--only {item!r} names no product; products: {names}")
        picked += [h for h in hits if h not in picked]
    return [n for n in names if n in picked]


def _runs(path: Path) -> int | None:
    try:
        return len(load_results(path)["runs"])
    except (OSError, ValueError):
        return None


def product_argv(product: Product, scale: str, out: Path, seeds: Sequence[int],
                 methods: Sequence[str] | None, steps: int | None, device: str,
                 launch_args: Sequence[str]) -> list[str]:
    """The command line (after ``python -m iida_lite``) of one product."""
    argv = [product.kind, *product.args, "--scale", scale, "--seeds", *map(str, seeds),
            "--device", device, "--out", str(out / f"{product.stem}.json")]
    if methods and product.takes_methods:
        argv += ["--methods", *methods]
    if methods and product.kind == "latent":  # the study of the selected encoders only
        encoders = [m for m in methods if m in paper.IIDA]
        argv += ["--variable-n", *encoders, "--grid",
                 "iida-mean" if "iida-mean" in encoders else ""]
    if steps is not None:
        argv += ["--steps", str(steps)]
    if product.launches:
        argv += list(launch_args)
    return argv


def reproduce(scale: str, out: str | Path, only: Sequence[str] | None = None,
              seeds: Sequence[int] = (0, 1, 2), methods: Sequence[str] | None = None,
              steps: int | None = None, device: str = "auto",
              launch_args: Sequence[str] = (), *, run: Callable[[list[str]], int],
              quiet: bool = False,
              command: str = "python -m iida_lite reproduce") -> dict[str, Any]:
    """Run the selected products at ``scale`` into the folder ``out``; returns the manifest
    (also written to ``out/manifest.json`` after every product). ``run(argv) -> exit code``
    runs one command line (the CLI passes its own ``main``: this room sits below it), so each
    product's file records its own command, the one that remakes it alone; the manifest keeps
    that command per product and ``command`` (this reproduce call's) in its header."""
    all_products = products(scale)
    chosen = select(all_products, only)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "manifest.json"
    old = read_json(path, "manifest") if path.exists() else None
    settings = {"scale": scale, "seeds": list(seeds), "methods": list(methods or []),
                "steps": steps, "device": device}
    manifest = {**file_header(MANIFEST_FORMAT, MANIFEST_VERSION, command, settings),
                "products": {}, "wall_time_s": 0.0}
    earlier = (old or {}).get("products", {})
    # every product is listed from the start (a run cut short still shows what it lacks)
    manifest["products"] = {p.name: {"kind": p.kind, "status": "pending" if p.name in chosen
                                     else "not selected"} for p in all_products}
    t_all = time.perf_counter()
    for product in all_products:
        argv = product_argv(product, scale, out, seeds, methods, steps, device, launch_args)
        outputs = [str(out / f"{product.stem}.json")]
        if product.kind == "table2":  # its trials, without which the JSON does not read
            outputs.append(str(TABLE2.table_path(out / f"{product.stem}.json")))
        if product.figure:
            outputs.append(str(out / f"{product.stem}.png"))
        entry: dict[str, Any] = {"kind": product.kind,
                                 "command": "python -m iida_lite " + " ".join(argv),
                                 "outputs": outputs}
        if product.name not in chosen:
            prev = earlier.get(product.name)
            entry["status"] = prev["status"] if prev and prev.get("status") in (
                "ran", "cache hit") and Path(outputs[0]).exists() else "not selected"
            if prev and entry["status"] != "not selected":
                entry.update({k: prev[k] for k in ("wall_s", "models_trained") if k in prev})
            manifest["products"][product.name] = entry
            continue
        existed = Path(outputs[0]).exists()
        runs_before = _runs(Path(outputs[0])) if product.kind == "table1" else None
        # the models this product trains (in this process, its workers or its job array), by
        # its own tag in the cache's ledger: never another writer's models in the same cache
        tag = f"reproduce-{product.name}-{uuid.uuid4().hex}"
        t0 = time.perf_counter()
        sink = io.StringIO()
        try:
            with run_tag(tag):
                if not quiet:
                    print(f"== {product.name}: {entry['command']}", flush=True)
                with contextlib.redirect_stdout(sink) if quiet else contextlib.nullcontext():
                    code = run(argv)
            error = None if code == 0 else f"exit code {code}"
        except Exception:  # noqa: BLE001 - one failed product never stops the others
            error = traceback.format_exc()
        entry["wall_s"] = round(time.perf_counter() - t0, 1)
        entry["models_trained"] = len(trained_under(tag))
        if product.kind == "table1":
            entry["runs_before"], entry["runs_after"] = runs_before, _runs(Path(outputs[0]))
        if error is not None:
            entry["status"], entry["error"] = "failed", error
        elif existed and entry["models_trained"] == 0 and (
                runs_before is None or runs_before == entry["runs_after"]):
            entry["status"] = "cache hit"
        else:
            entry["status"] = "ran"
        manifest["products"][product.name] = entry
        manifest["wall_time_s"] = round(time.perf_counter() - t_all, 1)
        write_json(path, manifest)
        if not quiet:
            print(f"== {product.name}: {entry['status']} in {entry['wall_s']:.0f} s "
                  f"({entry['models_trained']} model(s) trained)", flush=True)
    manifest["wall_time_s"] = round(time.perf_counter() - t_all, 1)
    write_json(path, manifest)
    return manifest


def render_manifest(manifest: dict[str, Any]) -> str:
    """One line per product: status, wall time, models trained."""
    lines = [f"reproduce ({manifest['config']['scale']} scale): "
             f"{manifest['wall_time_s']:.0f} s"]
    for name, e in manifest["products"].items():
        extra = (f"{e.get('wall_s', 0):>7.0f} s, {e.get('models_trained', 0)} model(s) trained"
                 if "wall_s" in e else "")
        lines.append(f"  {name:<22}{e['status']:<14}{extra}")
    return "\n".join(lines)


def results_tables(out: str | Path) -> str:
    """The results table (``docs/results.md``) from the Table I files in ``out``, and Table
    II's when it ran."""
    out = Path(out)
    parts = []
    if any(out.glob("table1-*.json")):
        parts.append("\n".join(table_rows(out)))
    for path in sorted(out.glob("table2-*.json")):
        with contextlib.suppress(ValueError, KeyError):
            parts.append(render_table2(load_table2(path)))
    return "\n\n".join(parts)
