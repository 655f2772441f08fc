"""Train a method on a task's datasets, evaluate it on test, and cache the trained model.

Notebooks compare methods with ``compare(...)``; each (method, overrides, training config, seed,
dataset) combination is trained once and saved in the cache (``cache_dir()/models``), so a
notebook run twice, or a later notebook that needs the same model, loads it instead of training.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from iida_lite import __version__
from iida_lite.data.context import ContextDataset
from iida_lite.io import file_header, locked, read_json, sha256_file, update_json
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.registry import make_model
from iida_lite.modes import building_checkpoints, checkpoint_dir, run_mode, strict_checkpoints
from iida_lite.paths import cache_dir
from iida_lite.train.checkpoints import load_model, save_model
from iida_lite.train.loop import TrainConfig, evaluate, evaluation_seed, fit, resolve_device


@dataclass(frozen=True)
class Trained:
    """A trained model and what we know about its training.

    Attributes:
        method: registry name (``"dr"``, ``"iida-mean"``...).
        seed: training seed (weights and batches).
        model: the model at its best-validation checkpoint, eval mode.
        history: ``step``, ``train_loss``, ``val_mse``, ``time_s`` lists from ``fit``.
        best_val_mse: validation MSE of the kept checkpoint (original units).
        wall_time_s: training wall time (of the run that produced the cached file).
        torch_threads: torch's intra-op threads in the process that trained it on a CPU (None:
            trained on a GPU, or a file from before this was recorded). On a CPU the thread
            count can change the last bits of large matrix products (MKL splits their sums),
            hence the trained weights; so can another CPU or library version.
    """

    method: str
    seed: int
    model: DynamicsModel
    history: dict[str, list[float]]
    best_val_mse: float
    wall_time_s: float
    torch_threads: int | None = None

    def extra(self) -> dict[str, Any]:
        """What a checkpoint of it stores beside the weights (``_load_trained`` reads it)."""
        return {"history": self.history, "best_val_mse": self.best_val_mse,
                "wall_time_s": self.wall_time_s, "torch_threads": self.torch_threads}


#: Set by a caller (``reproduce``) that wants to count the models trained on its behalf: every
#: model trained while it is set adds a line ``{"model", "tag", "pid"}`` to ``LEDGER`` in the
#: cache folder. Worker processes and job arrays inherit it through the environment.
RUN_TAG_ENV = "IIDA_RUN_TAG"
LEDGER = "trained.jsonl"


def log_trained(path: Path) -> None:
    """Append ``path``'s file name to the cache's ledger under ``$IIDA_RUN_TAG`` (nothing
    when it is unset), under the ledger's file lock (``io.locked``: appends from processes on
    several nodes of a shared filesystem are not atomic by themselves)."""
    tag = os.environ.get(RUN_TAG_ENV)
    if not tag:
        return
    line = json.dumps({"model": path.name, "tag": tag, "pid": os.getpid()}) + "\n"
    ledger = cache_dir() / LEDGER
    try:
        with locked(ledger), open(ledger, "a", encoding="utf-8") as fh:
            fh.write(line)
    except OSError as err:  # bookkeeping only: the model itself is kept
        warnings.warn(f"could not add {path.name} to the training ledger: {err}", stacklevel=2)


@contextlib.contextmanager
def run_tag(tag: str | None) -> Iterator[None]:
    """``$IIDA_RUN_TAG`` set to ``tag`` for the block (left as it is for None), then put back
    as it was, also when the block raises."""
    if tag is None:
        yield
        return
    before = os.environ.get(RUN_TAG_ENV)
    os.environ[RUN_TAG_ENV] = tag
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(RUN_TAG_ENV, None)
        else:
            os.environ[RUN_TAG_ENV] = before


def trained_under(tag: str) -> list[str]:
    """The model files trained under ``tag`` (``RUN_TAG_ENV``), in the order they finished."""
    ledger = cache_dir() / LEDGER
    if not ledger.exists():
        return []
    out = []
    for line in ledger.read_text(encoding="utf-8").splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut short by a kill: skip it, never fail the count
        if isinstance(entry, dict) and entry.get("tag") == tag:
            out.append(str(entry.get("model")))
    return out


#: Training-config fields that do not change the trained model, left out of its key.
_NOT_IN_KEY = ("progress",)
#: The shipped checkpoints' index (``python -m iida_lite checkpoints list`` prints it).
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "iida-lite-checkpoints"
#: A checkpoint ships in float16 when that moves its validation MSE by at most this fraction.
HALF_TOLERANCE = 1e-3


def key_fields(config: TrainConfig, device: str | None = None) -> dict[str, Any]:
    """The training settings that identify a model: every ``TrainConfig`` field but those in
    ``_NOT_IN_KEY``, the device resolved (or ``device``), as JSON-ready values."""
    fields = dataclasses.asdict(config)
    for name in _NOT_IN_KEY:
        fields.pop(name)
    fields["device"] = device or str(resolve_device(config.device))
    return json.loads(json.dumps(fields, default=str))


def _key(method: str, overrides: Mapping[str, Any], config: TrainConfig, seed: int,
         train: ContextDataset, val: ContextDataset, device: str | None = None) -> str:
    """Cache key of one trained model: method, overrides, training settings, seed, and the
    training and validation data by content (``ContextDataset.content_hash``), so no two
    different datasets ever share a model, whatever their metadata say. ``device`` replaces
    the resolved device (shipped checkpoints are keyed as trained on ``"cpu"``)."""
    fields = key_fields(config, device)
    blob = json.dumps({"m": method, "o": dict(overrides), "c": fields, "s": seed,
                       "d": [train.content_hash(), val.content_hash()], "v": __version__},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cached_model_path(method: str, train: ContextDataset, val: ContextDataset,
                      config: TrainConfig, seed: int = 0,
                      overrides: Mapping[str, Any] | None = None) -> Path:
    """Where ``train_method`` keeps (or will keep) this model in the cache."""
    config = config.replace(seed=seed)
    key = _key(method, dict(overrides or {}), config, seed, train, val)
    return cache_dir() / "models" / f"{method}-{key}.pt"


def shipped_model_path(method: str, train: ContextDataset, val: ContextDataset,
                       config: TrainConfig, seed: int = 0,
                       overrides: Mapping[str, Any] | None = None) -> Path:
    """Where load mode looks for this model among the shipped checkpoints
    (``iida_lite.modes.checkpoint_dir()``); keyed as trained on the CPU, so a GPU reader
    loads the same files."""
    config = config.replace(seed=seed)
    key = _key(method, dict(overrides or {}), config, seed, train, val, device="cpu")
    return checkpoint_dir() / f"{method}-{key}.pt"


def _load_trained(path: Path, method: str, seed: int, device: str) -> Trained:
    loaded = load_model(path, device=device)
    extra = loaded.checkpoint_extra
    return Trained(method, seed, loaded, extra["history"], extra["best_val_mse"],
                   extra["wall_time_s"], extra.get("torch_threads"))


def train_method(method: str, train: ContextDataset, val: ContextDataset, config: TrainConfig,
                 seed: int = 0, overrides: Mapping[str, Any] | None = None,
                 cache: bool = True) -> Trained:
    """Train ``method`` (weights and batches seeded by ``seed``), or load it.

    In load mode (``iida_lite.modes.run_mode()``) a shipped checkpoint comes first; then the
    model cache; then training (load mode warns that it is training a model nobody shipped, and
    with ``IIDA_CHECKPOINTS_BUILD=1`` ships what it trained). A cache entry that cannot be read
    (damaged, or from another version) is trained again. A cache that cannot be written warns
    and returns the trained model anyway: training is never lost to a full disk or a read-only
    folder.
    """
    overrides = dict(overrides or {})
    config = config.replace(seed=seed)
    model = make_model(method, train.state_dim, train.action_dim,
                       None if train.params is None else train.params.shape[1], seed=seed,
                       **overrides)  # bad names or fields fail here, before any work
    path = cached_model_path(method, train, val, config, seed, overrides)
    load_mode = cache and run_mode() == "load"
    shipped = shipped_model_path(method, train, val, config, seed, overrides)
    if load_mode and shipped.exists():
        try:
            return _load_trained(shipped, method, seed, config.device)
        except (ValueError, KeyError, TypeError) as err:
            warnings.warn(f"shipped checkpoint {shipped.name} is unreadable ({err}); using the "
                          "cache or training instead", stacklevel=2)
    if load_mode and not building_checkpoints() and strict_checkpoints():
        raise FileNotFoundError(f"load mode (IIDA_CHECKPOINTS_STRICT=1): no shipped checkpoint "
                                f"{shipped.name} for {method} (seed {seed}, {config.steps} "
                                f"steps) in {shipped.parent}; ship it with `python -m "
                                "iida_lite checkpoints build <notebook>`")
    if cache and path.exists():
        try:
            trained = _load_trained(path, method, seed, config.device)
        except (ValueError, KeyError, TypeError) as err:
            warnings.warn(f"cached model {path.name} is unreadable ({err}); training again",
                          stacklevel=2)
        else:
            if load_mode and building_checkpoints():
                ship_model(trained, shipped, train, val, config, overrides)
            return trained
    if load_mode and not building_checkpoints():
        warnings.warn(f"load mode: no shipped checkpoint for {method} (seed {seed}, "
                      f"{config.steps} steps) in {shipped.parent}; training it now. "
                      "`python -m iida_lite checkpoints build <notebook>` ships it.", stacklevel=2)
    # CPU only: the thread count changes the bits of large CPU products, not a GPU's
    threads = torch.get_num_threads() if resolve_device(config.device).type == "cpu" else None
    result = fit(model, train, val, config)
    log_trained(path)
    trained = Trained(method, seed, result.model, result.history, result.best_val_mse,
                      result.wall_time_s, threads)
    if cache:
        try:
            save_model(result.model, path, extra=trained.extra())
        except OSError as err:
            warnings.warn(f"could not write the model cache ({path}: {err}); the trained model "
                          "is returned but will be trained again next time", stacklevel=2)
    if load_mode and building_checkpoints():
        ship_model(trained, shipped, train, val, config, overrides)
    return trained


def ship_model(trained: Trained, path: Path, train: ContextDataset, val: ContextDataset,
               config: TrainConfig, overrides: Mapping[str, Any]) -> Path:
    """Write ``trained`` as a shipped checkpoint and record it in the folder's manifest.

    float16 parameters when that moves the validation MSE (N = ``config.n_context``, the
    evaluation seed of training) by at most ``HALF_TOLERANCE`` of itself, float32 otherwise;
    both MSEs go into the manifest with the file's sha256, size, training settings, the
    command that made it (``IIDA_CHECKPOINTS_COMMAND``, set by ``checkpoints build``) and the
    library versions.
    """
    extra = trained.extra()
    path.parent.mkdir(parents=True, exist_ok=True)
    n = config.n_context
    full_mse = evaluate(trained.model, val, n, seed=config.seed)
    save_model(trained.model, path, extra=extra, half=True)
    half_mse = evaluate(load_model(path, device=config.device), val, n, seed=config.seed)
    half = abs(half_mse - full_mse) <= HALF_TOLERANCE * abs(full_mse)
    if not half:
        save_model(trained.model, path, extra=extra)
    entry = {"method": trained.method, "seed": trained.seed, "overrides": dict(overrides),
             "steps": config.steps, "n_context": config.n_context,
             "precision": "float16" if half else "float32",
             "val_mse_float32": full_mse, "val_mse_float16": half_mse,
             "best_val_mse": trained.best_val_mse, "wall_time_s": trained.wall_time_s,
             "torch_threads": trained.torch_threads,
             "bytes": path.stat().st_size, "sha256": sha256_file(path),
             "family": val.meta.get("family"), "config": key_fields(config, "cpu"),
             "data": [train.content_hash(), val.content_hash()]}
    command = os.environ.get("IIDA_CHECKPOINTS_COMMAND", "IIDA_CHECKPOINTS_BUILD=1 (by hand)")

    def change(old: Any) -> dict[str, Any]:
        doc = old if isinstance(old, dict) else {"models": {}}
        doc.update({k: v for k, v in file_header(MANIFEST_FORMAT, 1, command, None).items()
                    if k not in ("config",)})
        doc["models"][path.name] = {**entry, "command": command}
        return doc

    update_json(path.parent / MANIFEST, change)
    return path


def manifest(folder: Path | None = None) -> dict[str, Any]:
    """The shipped-checkpoint folder's manifest (``checkpoint_dir()`` unless ``folder``;
    ``{"models": {}}`` when nothing is shipped); refuses a file of another format."""
    path = (folder or checkpoint_dir()) / MANIFEST
    if not path.exists():
        return {"format": MANIFEST_FORMAT, "models": {}}
    doc = read_json(path, "checkpoint manifest")
    if doc.get("format") != MANIFEST_FORMAT:
        raise ValueError(f"{path} is not a checkpoint manifest (format {doc.get('format')!r})")
    return doc


def load_shipped(method: str, family: str, config: TrainConfig, seed: int = 0,
                 overrides: Mapping[str, Any] | None = None) -> Trained:
    """The shipped checkpoint of ``method`` trained on task ``family`` with ``config`` and
    ``seed``, found by its recipe in the manifest, without the training data.

    ``train_method`` needs the training and validation data to compute a model's key; a chapter
    that only evaluates a shipped model (on a test split it simulates) loads it this way instead
    of simulating the paper-scale training set first. The file's digest is checked on load as
    always. Raises ``FileNotFoundError`` when no entry matches, naming what was looked for.
    """
    folder = checkpoint_dir()
    models = manifest(folder)["models"]
    want = {"method": method, "family": family, "seed": seed,
            "overrides": json.loads(json.dumps(dict(overrides or {}), default=str)),
            "config": key_fields(config.replace(seed=seed), "cpu")}
    for name, entry in sorted(models.items()):
        if all(entry.get(k) == v for k, v in want.items()):
            return _load_trained(folder / name, method, seed, config.device)
    raise FileNotFoundError(f"no shipped checkpoint of {method} on {family} (seed {seed}, "
                            f"{config.steps} steps, overrides {dict(overrides or {})}) in "
                            f"{folder}; `python -m iida_lite checkpoints list` shows what ships")


def compare(methods: Sequence[str] | Mapping[str, Mapping[str, Any]],
            datasets: Mapping[str, ContextDataset], config: TrainConfig,
            seeds: Sequence[int] = (0,), n_context: int | None = None,
            cache: bool = True) -> tuple[dict[str, np.ndarray], dict[str, list[Trained]]]:
    """Train every method on every seed and evaluate on ``datasets["test"]``.

    Args:
        methods: names, or ``{label: {"method": name, **overrides}}`` to compare variants.
        datasets: ``{"train", "val", "test"}`` ContextDatasets of one task.
        config: training configuration (its seed is replaced by each seed).
        seeds: training seeds (the paper reports 3).
        n_context: context size at test time (default: ``config.n_context``).

    Returns:
        ``(test_mse, trained)``: ``{label: array (len(seeds),)}`` test MSE in original units,
        and ``{label: [Trained per seed]}``.
    """
    for split in ("train", "val", "test"):
        if split not in datasets:
            raise KeyError(f"datasets needs a {split!r} split; got {sorted(datasets)}")
    if not isinstance(methods, Mapping):
        methods = {m: {"method": m} for m in methods}
    n_test = config.n_context if n_context is None else n_context
    mse: dict[str, np.ndarray] = {}
    trained: dict[str, list[Trained]] = {}
    for label, spec in methods.items():
        spec = dict(spec)
        method = spec.pop("method", label)
        runs = [train_method(method, datasets["train"], datasets["val"], config, s, spec, cache)
                for s in seeds]
        trained[label] = runs
        mse[label] = np.array([evaluate(r.model, datasets["test"], n_test,
                                        seed=evaluation_seed(r.seed)) for r in runs])
    return mse, trained


_AREA_UNITS = {"m^2": 100.0, "m²": 100.0}  # MSE unit -> centimetres per unit of its root


def format_table(mse: Mapping[str, np.ndarray], scale: float = 1.0, unit: str = "",
                 rmse_cm: bool | None = None) -> str:
    """``label  mean ± std`` rows (MSE divided by ``scale``), the best mean marked with ``*``.

    Args:
        mse: ``{label: array (n_seeds,)}`` test MSE in original units (``compare``'s first
            return value).
        scale: the MSE column is printed divided by this (``1e-4`` prints ``x0.0001``).
        unit: unit of the MSE, e.g. ``"m^2"``.
        rmse_cm: add a column with the root-mean-square error per coordinate in centimetres,
            ``100 * sqrt(MSE)`` per seed, then averaged over seeds. ``None`` (the default) adds it
            exactly when ``unit`` is ``"m^2"`` (or ``"m²"``); ``True`` with any other unit raises
            ``ValueError``, since centimetres need an MSE in square metres.

    A row with one seed prints its mean only: a standard deviation over one number is no
    spread, so no "± 0.000" is printed.
    """
    if rmse_cm is None:
        rmse_cm = unit in _AREA_UNITS
    if rmse_cm and unit not in _AREA_UNITS:
        raise ValueError(f"rmse_cm needs an MSE in m^2 (unit='m^2'); got unit={unit!r}")
    if not mse:
        raise ValueError("format_table needs at least one method")
    best = min(mse, key=lambda k: float(np.mean(mse[k])))
    what = " ".join(x for x in (f"x{scale:g}" if scale != 1 else "", unit) if x)
    titles = ["test MSE" + (f" ({what})" if what else "")] + (["RMSE (cm)"] if rmse_cm else [])
    lines = []
    for label, v in mse.items():
        v = np.asarray(v, dtype=float).reshape(-1)
        cells = [_mean_spread(v / scale, 3)]
        if rmse_cm:
            cells.append(_mean_spread(np.sqrt(v) * _AREA_UNITS[unit], 2))
        lines.append((label, "*" if label == best else " ", cells, v.size))
    widths = [max(len(t), *(len(c[i]) for _, _, c, _ in lines)) for i, t in enumerate(titles)]
    rows = [f"{'method':<23} " + "  ".join(f"{t:<{w}}" for t, w in zip(titles, widths,
                                                                        strict=True))]
    for label, mark, cells, n in lines:
        rows.append(f"{label:<22}{mark} " + "  ".join(f"{c:<{w}}" for c, w in zip(cells, widths,
                                                                                 strict=True))
                    + f"   (n={n})")
    return "\n".join(r.rstrip() for r in rows)


def _mean_spread(v: np.ndarray, digits: int) -> str:
    """``mean ± std`` over seeds, or the mean alone for one seed."""
    if v.size == 1:
        return f"{v[0]:8.{digits}f}"
    return f"{np.mean(v):8.{digits}f} ± {np.std(v):.{digits}f}"
