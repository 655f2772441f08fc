"""Train a method on a task's datasets, evaluate it on test, and cache the trained model.

Notebooks compare methods with ``compare(...)``; each (method, overrides, training config, seed,
dataset) combination is trained once and saved in the cache (``cache_dir()/models``), so a
notebook run twice, or a later notebook that needs the same model, loads it instead of training.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from iida_lite import __version__
from iida_lite.checks import UnknownNameError, short_repr
from iida_lite.data.context import PER_TRANSITION_META, ContextDataset
from iida_lite.io import file_header, library_versions, locked, read_json, sha256_file, update_json
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.registry import make_model
from iida_lite.modes import (
    RunSettings,
    checkpoint_dir,
    checkpoints_command,
    current_run_settings,
    current_run_tag,
)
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


#: A caller (``reproduce``) that wants to count the models trained on its behalf sets a run tag
#: (``modes.run_tag``): every model trained while it is set adds a line ``{"model", "tag",
#: "pid"}`` to ``LEDGER`` in the cache folder. Worker processes and job arrays inherit it.
LEDGER = "trained.jsonl"


def log_trained(path: Path) -> None:
    """Append ``path``'s file name to the cache's ledger under ``$IIDA_RUN_TAG`` (nothing
    when it is unset), under the ledger's file lock (``io.locked``: appends from processes on
    several nodes of a shared filesystem are not atomic by themselves)."""
    tag = current_run_tag()
    if not tag:
        return
    line = json.dumps({"model": path.name, "tag": tag, "pid": os.getpid()}) + "\n"
    ledger = cache_dir() / LEDGER
    try:
        with locked(ledger), open(ledger, "a", encoding="utf-8") as fh:
            fh.write(line)
    except OSError as err:  # bookkeeping only: the model itself is kept
        warnings.warn(f"could not add {path.name} to the training ledger: {err}", stacklevel=2)


def trained_under(tag: str) -> list[str]:
    """The model files trained under ``tag`` (``modes.run_tag``), in the order they finished."""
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
    return _plain(fields)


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


def cache_record(method: str, overrides: Mapping[str, Any], config: TrainConfig, seed: int,
                 train: ContextDataset, val: ContextDataset) -> dict[str, Any]:
    """What a model in the cache is, as plain values: the fields of its key (``_key``: method,
    overrides, training settings ``key_fields``, seed, the content hashes of its training and
    validation data, the package version). ``train_method`` stores it in the checkpoint
    (``extra["cache"]``) and compares it on every cache hit, so a file of another model saved
    under this model's name is never taken for it."""
    return _plain({"method": method, "overrides": dict(overrides),
                   "config": key_fields(config), "seed": seed,
                   "data": [train.content_hash(), val.content_hash()], "version": __version__})


class CachedModelMismatch(ValueError):
    """A readable cached checkpoint that is not the model asked for (another method, config,
    seed, overrides or data saved under its cache name)."""


def check_cached(model: DynamicsModel, want: Mapping[str, Any], path: Path) -> None:
    """``CachedModelMismatch`` naming the fields that differ unless the checkpoint ``model``
    (read from ``path``) is the model of ``want`` (``cache_record``). A checkpoint written
    before checkpoints stored their record is compared on what it does store: the method and
    overrides (``model.spec``), the seed, the training settings (``model.train_config``) and
    the data's widths."""
    stored = (model.checkpoint_extra or {}).get("cache") if isinstance(
        model.checkpoint_extra, dict) else None
    spec = model.spec or {}
    if stored is None:  # older file: what its spec and training config say
        config = getattr(model, "train_config", None)
        fields = None
        if isinstance(config, TrainConfig):  # "auto" resolved here, as the asked config's
            fields = key_fields(config, None if config.device == "auto" else str(config.device))
        stored = {"method": spec.get("name"), "overrides": _plain(spec.get("overrides", {})),
                  "config": fields, "seed": spec.get("seed")}
    diff = [k for k in want if k in stored and stored[k] != want[k]]
    diff += [k for k in ("method", "config", "seed") if stored.get(k) is None]
    if diff:
        detail = "; ".join(_difference(k, stored.get(k), want.get(k))
                           for k in dict.fromkeys(diff))
        raise CachedModelMismatch(f"cached model {path.name} is not the model asked for "
                                  f"({detail})")


def _difference(key: str, got: Any, want: Any) -> str:
    """``"key: file X, asked Y"``; for two long dicts (training settings) only their entries
    that differ."""
    if isinstance(got, dict) and isinstance(want, dict) and len(repr(want)) > 80:
        keys = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
        got, want = {k: got.get(k) for k in keys}, {k: want.get(k) for k in keys}
    return f"{key}: file {short_repr(got, 160)}, asked {short_repr(want, 160)}"


def cached_model_path(method: str, train: ContextDataset, val: ContextDataset,
                      config: TrainConfig, seed: int = 0,
                      overrides: Mapping[str, Any] | None = None) -> Path:
    """Where ``train_method`` keeps (or will keep) this model in the cache."""
    config = config.replace(seed=seed)
    key = _key(method, dict(overrides or {}), config, seed, train, val)
    return cache_dir() / "models" / f"{method}-{key}.pt"


class ShippedCheckpointError(ValueError):
    """A shipped checkpoint that is not what its manifest says: its file differs (sha256,
    size), it does not load, its error on its shipped evaluation set differs from the recorded
    one, or the data a reader simulated are not the data it was trained beside."""


#: A shipped checkpoint's MSE on its evaluation set must equal the recorded one to this
#: relative tolerance. The same weights, data and contexts give the same number up to float
#: rounding (the thread count, the CPU: about 1e-7 of it); an edited file or entry does not.
EVAL_RTOL = 1e-4
#: When a reader's simulated validation split differs in its bytes from the split a checkpoint
#: was trained beside (another MuJoCo build, say), the checkpoint's validation MSE on the
#: reader's split must stay within this relative tolerance of the recorded one; otherwise the
#: simulation differs in substance (a changed task, another simulator) and the model is not
#: shown as if it fitted it.
DATA_RTOL = 1e-2
#: Where the evaluation sets live, inside the shipped-checkpoint folder.
EVAL_FOLDER = "eval"
#: An evaluation set keeps at most this many transitions of the validation split: the first
#: ``EVAL_ROWS_PER_ENV`` rows of as many environments as fit (the whole split when it is small).
EVAL_MAX_TRANSITIONS = 1024
EVAL_ROWS_PER_ENV = 128
#: Seed of the evaluation set's context draws.
EVAL_SEED = 0
#: Version of the shipped-recipe layout (``shipped_recipe``).
RECIPE_VERSION = 1


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


def recipe_key(recipe: Mapping[str, Any]) -> str:
    """A short digest (16 hex digits) of a recipe, for file names."""
    blob = json.dumps(_plain(dict(recipe)), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def shipped_recipe(method: str, train: ContextDataset | Mapping[str, Any],
                   val: ContextDataset | Mapping[str, Any], config: TrainConfig, seed: int = 0,
                   overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What made a shipped model, by which load mode finds it: the method, its overrides, the
    training settings (``key_fields``, as trained on the CPU), the seed, and the recipes of the
    training and validation data (``ContextDataset.recipe``: task, task version, sizes, data
    seed...; a ``Mapping`` is taken as a recipe already). Not the data's bytes: another build of
    the simulator changes their last bits, and ``check_data`` measures whether that matters."""
    def of(data: ContextDataset | Mapping[str, Any]) -> dict[str, Any]:
        return dict(data) if isinstance(data, Mapping) else data.recipe

    return _plain({"recipe_version": RECIPE_VERSION, "method": method,
                   "overrides": dict(overrides or {}),
                   "config": key_fields(config.replace(seed=seed), "cpu"), "seed": seed,
                   "data": {"train": of(train), "val": of(val)}})


def shipped_model_path(method: str, train: ContextDataset, val: ContextDataset,
                       config: TrainConfig, seed: int = 0,
                       overrides: Mapping[str, Any] | None = None,
                       folder: Path | None = None) -> Path:
    """Where a model of this recipe (``shipped_recipe``) is shipped when it is built (in
    ``folder``, default ``iida_lite.modes.checkpoint_dir()``); load mode finds shipped files by
    the recipe recorded in the manifest (``find_shipped``), whatever their names."""
    recipe = shipped_recipe(method, train, val, config, seed, overrides)
    return (folder or checkpoint_dir()) / f"{method}-{recipe_key(recipe)}.pt"


def find_shipped(recipe: Mapping[str, Any], folder: Path | None = None
                 ) -> tuple[str, dict[str, Any]] | None:
    """``(file name, manifest entry)`` of the shipped checkpoint whose recorded recipe is
    ``recipe``, or None."""
    want = _plain(dict(recipe))
    try:
        models = manifest(folder)["models"]
    except (ValueError, KeyError, TypeError) as err:
        raise ShippedCheckpointError(f"the checkpoint manifest cannot be read: {err}") from err
    if not isinstance(models, dict):
        raise ShippedCheckpointError("the checkpoint manifest's 'models' is not a mapping")
    for name, entry in sorted(models.items()):
        if isinstance(entry, dict) and entry.get("recipe") == want:
            return name, entry
    return None


def evaluation_set(val: ContextDataset) -> ContextDataset:
    """The compact evaluation set shipped beside the checkpoints trained with ``val``: the whole
    split when it has at most ``EVAL_MAX_TRANSITIONS`` transitions, else the first
    ``EVAL_ROWS_PER_ENV`` rows of each of its first environments (as many as fit; an
    environment's rows are kept in order, so a body's environments share their states and
    actions). Its recipe names the split it came from and the rows kept."""
    counts = val.env_counts()
    if val.n_transitions <= EVAL_MAX_TRANSITIONS:
        rows_per_env, n_envs = int(counts.max()), val.n_envs
    else:
        rows_per_env = int(min(counts.max(), EVAL_ROWS_PER_ENV))
        n_envs = max(1, min(val.n_envs, EVAL_MAX_TRANSITIONS // rows_per_env))
    rank = np.zeros(val.n_transitions, dtype=np.int64)  # position of a row inside its env
    order = np.argsort(val.env_ids, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank[order] = np.arange(val.n_transitions) - np.repeat(starts, counts)
    keep = (val.env_ids < n_envs) & (rank < rows_per_env)
    meta = {k: val.meta[k] for k in ("family", "split", "seed", "state_names", "action_names")
            if k in val.meta}
    for key in PER_TRANSITION_META:  # per-transition lists follow their transitions
        if val.meta.get(key) is not None:
            meta[key] = np.asarray(val.meta[key])[keep].tolist()
    recipe = {"kind": "evaluation_set", "of": val.recipe, "n_envs": n_envs,
              "rows_per_env": rows_per_env}
    return ContextDataset.from_arrays(
        val.states[keep], val.actions[keep], val.next_states[keep], val.env_ids[keep],
        params=None if val.params is None else val.params[:n_envs],
        param_names=val.param_names, recipe=recipe, **meta)


def _eval_path(folder: Path, val: ContextDataset) -> Path:
    family = val.meta.get("family", "data")
    split = val.meta.get("split", "val")
    return folder / EVAL_FOLDER / f"{family}-{split}-{recipe_key(val.recipe)}.npz"


def eval_mse(model: DynamicsModel, eval_set: ContextDataset, n_context: int) -> float:
    """A model's MSE on an evaluation set (contexts of ``n_context`` points, seed
    ``EVAL_SEED``), computed on the CPU: the number a manifest records and load mode checks."""
    device = next(iter(model.state_dict().values())).device  # parameters or buffers
    model = model.to("cpu")
    try:
        return evaluate(model, eval_set, n_context, seed=EVAL_SEED)
    finally:
        model.to(device)


def load_verified(name: str, entry: Mapping[str, Any], folder: Path | None = None,
                  device: str = "cpu") -> Trained:
    """Load the shipped checkpoint ``name`` and check it against its manifest ``entry``: the
    file's sha256 and size, then its MSE on its shipped evaluation set (``entry["eval"]``)
    against the recorded one (``EVAL_RTOL``). Raises ``ShippedCheckpointError`` naming the file,
    what was recorded and what was measured."""
    folder = folder or checkpoint_dir()
    path = folder / name
    if not path.is_file():
        raise ShippedCheckpointError(f"shipped checkpoint {name} is listed in {folder / MANIFEST}"
                                     " but missing")
    if path.stat().st_size != entry.get("bytes") or sha256_file(path) != entry.get("sha256"):
        raise ShippedCheckpointError(f"shipped checkpoint {name}: its sha256 or size differs "
                                     "from the manifest (the file was changed or replaced)")
    ev = entry.get("eval")
    if not isinstance(ev, dict) or not {"file", "sha256", "n_context", "mse"} <= set(ev):
        raise ShippedCheckpointError(f"shipped checkpoint {name} has no evaluation record in the "
                                     "manifest (eval: file, sha256, n_context, mse); rebuild it "
                                     f"with `{entry.get('command', 'checkpoints build')}`")
    eval_file = folder / ev["file"]
    if not eval_file.is_file() or sha256_file(eval_file) != ev["sha256"]:
        raise ShippedCheckpointError(f"the evaluation set {ev['file']} of shipped checkpoint "
                                     f"{name} is missing or differs from its manifest sha256")
    want = _recorded(ev, "mse", name)
    method = str(entry.get("method"))
    try:
        seed = int(entry.get("seed", 0))
        trained = _load_trained(path, method, seed, "cpu")
        got = eval_mse(trained.model, ContextDataset.load(eval_file), int(ev["n_context"]))
    except (ValueError, KeyError, TypeError) as err:
        raise ShippedCheckpointError(f"shipped checkpoint {name} does not load: {err}") from err
    if not abs(got - want) <= EVAL_RTOL * abs(want):
        raise ShippedCheckpointError(
            f"shipped checkpoint {name}: its MSE on its evaluation set {ev['file']} is "
            f"{got:.6e}, its manifest records {want:.6e} (x{got / want:.5f}; allowed within "
            f"{EVAL_RTOL:g} of it): the checkpoint or its manifest entry was changed, or this "
            f"torch ({torch.__version__}) computes differently from the one that made it "
            f"({entry.get('versions', {}).get('torch', '?')})")
    trained.model.to(resolve_device(device))
    return trained


def _recorded(entry: Mapping[str, Any], key: str, name: str) -> float:
    """A recorded MSE of a manifest entry: a finite number > 0, else
    ``ShippedCheckpointError``."""
    value = entry.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise ShippedCheckpointError(f"shipped checkpoint {name}: its recorded {key} is "
                                     f"{value!r}, not a positive number")
    return float(value)


def check_data(trained: Trained, entry: Mapping[str, Any], train: ContextDataset,
               val: ContextDataset, n_context: int) -> float | None:
    """Whether a shipped model fits the data a reader simulated. When their bytes equal the
    data it was trained beside (``entry["data"]``: content hashes) nothing is computed (None).
    Otherwise its validation MSE on the reader's ``val`` (contexts of ``n_context`` points, the
    training seed's draws, as ``ship_model`` measured it) must lie within ``DATA_RTOL`` of the
    recorded one; returns their ratio, or raises ``ShippedCheckpointError`` naming the MuJoCo
    builds of both sides."""
    if list(entry.get("data", [])) == [train.content_hash(), val.content_hash()]:
        return None
    key = "val_mse_float16" if entry.get("precision") == "float16" else "val_mse_float32"
    want = _recorded(entry, key, str(entry.get("method")))
    got = evaluate(trained.model, val, n_context, seed=int(entry.get("seed", 0)))
    ratio = got / want
    if abs(ratio - 1) <= DATA_RTOL:
        return ratio
    import mujoco  # the simulator that made the reader's data: named in the message

    made = entry.get("versions", {}).get("mujoco", "?")
    raise ShippedCheckpointError(
        f"the {val.meta.get('family', '?')} data simulated here differ from the data shipped "
        f"checkpoint {entry.get('method')} (seed {entry.get('seed')}) was trained beside: its "
        f"validation MSE is {got:.4e} on your validation split against {want:.4e} recorded "
        f"(x{ratio:.4f}; allowed within {DATA_RTOL:g}). The checkpoint was made with MuJoCo "
        f"{made}; this is MuJoCo {mujoco.__version__}. Install the pinned versions "
        "(`pip install -r requirements.txt`); if they are installed, the task's simulation "
        "changed since the checkpoint was built: bump its version and rebuild it "
        f"(`{entry.get('command', 'python -m iida_lite checkpoints build')}`)")


def _load_trained(path: Path, method: str, seed: int, device: str) -> Trained:
    loaded = load_model(path, device=device)
    extra = loaded.checkpoint_extra
    return Trained(method, seed, loaded, extra["history"], extra["best_val_mse"],
                   extra["wall_time_s"], extra.get("torch_threads"))


def train_method(method: str, train: ContextDataset, val: ContextDataset, config: TrainConfig,
                 seed: int = 0, overrides: Mapping[str, Any] | None = None,
                 cache: bool = True, run: RunSettings | None = None) -> Trained:
    """Train ``method`` (weights and batches seeded by ``seed``), or load it.

    ``run`` (``modes.RunSettings``): the run mode and checkpoint options the caller decided
    (the command line and ``notebook_setup`` decide them once, ``modes.decide``; every study
    passes them down); None, for a notebook cell or a prompt: ``modes.current_run_settings()``
    (what was decided, else the environment's). In load mode a
    shipped checkpoint (in ``run.checkpoints``) comes first, found by
    the recipe of the model and its data (``shipped_recipe``) and checked on load
    (``load_verified``: its file and its recorded evaluation MSE; ``check_data``: the reader's
    data against the ones it was trained beside); then the model cache; then training (load
    mode warns that it is training a model nobody shipped, or one that failed a check, which
    ``run.strict`` (``IIDA_CHECKPOINTS_STRICT=1``) makes an error; with ``run.build``
    (``IIDA_CHECKPOINTS_BUILD=1``) it ships what it trained). A cache entry that cannot be read
    (damaged, or from another version) is trained again. A cache that cannot be written warns
    and returns the trained model anyway: training is never lost to a full disk or a read-only
    folder.
    """
    overrides = dict(overrides or {})
    config = config.replace(seed=seed)
    model = make_model(method, train.state_dim, train.action_dim,
                       None if train.params is None else train.params.shape[1], seed=seed,
                       **overrides)  # bad names or fields fail here, before any work
    run = current_run_settings() if run is None else run
    path = cached_model_path(method, train, val, config, seed, overrides)
    load_mode = cache and run.load
    building = load_mode and run.build
    strict = load_mode and not run.build and run.strict
    shipped = shipped_model_path(method, train, val, config, seed, overrides, run.checkpoints)
    found, rejected = None, False
    if load_mode:
        try:
            found = find_shipped(shipped_recipe(method, train, val, config, seed, overrides),
                                 run.checkpoints)
            if found is not None:
                trained = load_verified(*found, folder=run.checkpoints, device=config.device)
                check_data(trained, found[1], train, val, config.n_context)
                return trained
        except ShippedCheckpointError as err:
            if strict:
                raise
            rejected = True
            warnings.warn(f"{err}; using the cache or training instead", stacklevel=2)
        else:
            if strict:
                raise FileNotFoundError(
                    f"load mode (IIDA_CHECKPOINTS_STRICT=1): no shipped checkpoint of {method} "
                    f"(seed {seed}, {config.steps} steps, overrides {overrides}) for the data "
                    f"{_describe(train.recipe)} in {shipped.parent}; ship it with `python -m "
                    "iida_lite checkpoints build <notebook>`")
    record = cache_record(method, overrides, config, seed, train, val)
    if cache and path.exists():
        try:
            trained = _load_trained(path, method, seed, config.device)
            check_cached(trained.model, record, path)
        except CachedModelMismatch as err:
            warnings.warn(f"{err}; training again", stacklevel=2)
        except (ValueError, KeyError, TypeError) as err:
            warnings.warn(f"cached model {path.name} is unreadable ({err}); training again",
                          stacklevel=2)
        else:
            if building:
                ship_model(trained, shipped, train, val, config, overrides, run.command)
            return trained
    if load_mode and not run.build and found is None and not rejected:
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
            save_model(result.model, path, extra={**trained.extra(), "cache": record})
        except OSError as err:
            warnings.warn(f"could not write the model cache ({path}: {err}); the trained model "
                          "is returned but will be trained again next time", stacklevel=2)
    if building:
        ship_model(trained, shipped, train, val, config, overrides, run.command)
    return trained


def ship_model(trained: Trained, path: Path, train: ContextDataset, val: ContextDataset,
               config: TrainConfig, overrides: Mapping[str, Any],
               command: str | None = None) -> Path:
    """Write ``trained`` as a shipped checkpoint and record it in the folder's manifest.

    float16 parameters when that moves the validation MSE (N = ``config.n_context``, the
    evaluation seed of training) by at most ``HALF_TOLERANCE`` of itself, float32 otherwise;
    both MSEs go into the manifest with the file's sha256, size, its recipe
    (``shipped_recipe``: how load mode finds it), the content hashes of its data, its MSE on
    the compact evaluation set written beside it (``evaluation_set``, under ``EVAL_FOLDER``:
    how load mode checks it), the command that made it (``IIDA_CHECKPOINTS_COMMAND``, set by
    ``checkpoints build``) and the library versions. An older entry of the same recipe is
    replaced, its file removed.
    """
    extra = trained.extra()
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    n = config.n_context
    full_mse = evaluate(trained.model, val, n, seed=config.seed)
    save_model(trained.model, path, extra=extra, half=True)
    half_mse = evaluate(load_model(path, device=config.device), val, n, seed=config.seed)
    half = abs(half_mse - full_mse) <= HALF_TOLERANCE * abs(full_mse)
    if not half:
        save_model(trained.model, path, extra=extra)
    eval_set = evaluation_set(val)
    eval_file = _eval_path(folder, val)
    if not eval_file.exists():
        eval_set.save(eval_file)
    shipped_weights = load_model(path, device="cpu")
    entry = {"method": trained.method, "seed": trained.seed, "overrides": dict(overrides),
             "steps": config.steps, "n_context": config.n_context,
             "precision": "float16" if half else "float32",
             "val_mse_float32": full_mse, "val_mse_float16": half_mse,
             "best_val_mse": trained.best_val_mse, "wall_time_s": trained.wall_time_s,
             "torch_threads": trained.torch_threads,
             "bytes": path.stat().st_size, "sha256": sha256_file(path),
             "family": val.meta.get("family"), "config": key_fields(config, "cpu"),
             "recipe": shipped_recipe(trained.method, train, val, config, trained.seed,
                                      overrides),
             "data": [train.content_hash(), val.content_hash()],
             "eval": {"file": eval_file.relative_to(folder).as_posix(),
                      "sha256": sha256_file(eval_file), "n_context": n, "seed": EVAL_SEED,
                      "transitions": eval_set.n_transitions,
                      "mse": eval_mse(shipped_weights, ContextDataset.load(eval_file), n)},
             "versions": library_versions()}
    command = checkpoints_command() if command is None else command
    replaced: list[str] = []

    def change(old: Any) -> dict[str, Any]:
        doc = old if isinstance(old, dict) else {"models": {}}
        doc.update({k: v for k, v in file_header(MANIFEST_FORMAT, 1, command, None).items()
                    if k not in ("config",)})
        for other, e in list(doc["models"].items()):
            if other != path.name and e.get("recipe") == entry["recipe"]:
                replaced.append(other)
                del doc["models"][other]
        doc["models"][path.name] = {**entry, "command": command}
        return doc

    doc = update_json(folder / MANIFEST, change)
    for other in replaced:  # superseded: the manifest no longer lists them
        (folder / other).unlink(missing_ok=True)
    used = {e.get("eval", {}).get("file") for e in doc["models"].values()}
    for stale in (folder / EVAL_FOLDER).glob("*.npz"):  # evaluation sets no entry uses
        if stale.relative_to(folder).as_posix() not in used:
            stale.unlink(missing_ok=True)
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
                 overrides: Mapping[str, Any] | None = None,
                 data: Mapping[str, Mapping[str, Any]] | None = None) -> Trained:
    """The shipped checkpoint of ``method`` trained on task ``family`` with ``config`` and
    ``seed``, found in the manifest without the training data, and checked as load mode checks
    every shipped model (``load_verified``).

    ``train_method`` takes the training and validation data; a chapter that only evaluates a
    shipped model (on a test split it simulates) loads it this way instead of simulating the
    paper-scale training set first. ``data``: ``{"train": recipe, "val": recipe}``
    (``DatasetConfig.recipe``, ``MultiStepConfig.recipe``) to pick among models of several
    datasets; without it, the one entry of ``family`` that matches is taken. Raises
    ``FileNotFoundError`` when none matches and ``ValueError`` when several do, naming them.
    """
    folder = checkpoint_dir()
    models = manifest(folder)["models"]
    want = _plain({"method": method, "seed": seed, "overrides": dict(overrides or {}),
                   "config": key_fields(config.replace(seed=seed), "cpu")})
    hits = [(name, e) for name, e in sorted(models.items())
            if e.get("family") == family and isinstance(e.get("recipe"), dict)
            and all(e["recipe"].get(k) == v for k, v in want.items())
            and (data is None or e["recipe"].get("data") == _plain(
                {"train": dict(data["train"]), "val": dict(data["val"])}))]
    if not hits:
        raise FileNotFoundError(f"no shipped checkpoint of {method} on {family} (seed {seed}, "
                                f"{config.steps} steps, overrides {dict(overrides or {})}) in "
                                f"{folder}; `python -m iida_lite checkpoints list` shows what "
                                "ships")
    if len(hits) > 1:
        raise ValueError(f"{len(hits)} shipped checkpoints of {method} on {family} match "
                         f"({[h[0] for h in hits]}); pass data={{'train': ..., 'val': ...}} "
                         "recipes to choose")
    return load_verified(*hits[0], folder=folder, device=config.device)


def _describe(recipe: Mapping[str, Any]) -> str:
    """A data recipe in a few words, for messages."""
    kind = recipe.get("kind")
    if kind == "single_step":
        return (f"{recipe['task']} {recipe['split']} ({recipe['n_envs']} envs x "
                f"{recipe['n_actions']} actions, seed {recipe['seed']})")
    if kind == "multi_step":
        n = recipe["n_paths"]
        return (f"{recipe['body']} {recipe['split']} ({n} path{'s' * (n != 1)} x "
                f"{recipe['envs_per_split']} envs, seed {recipe['seed']})")
    if kind == "robot_log":
        return f"robot log {str(recipe['log_sha256'])[:12]} ({recipe['splits']})"
    return f"data {json.dumps(_plain(dict(recipe)), sort_keys=True)[:80]}"


def compare(methods: Sequence[str] | Mapping[str, Mapping[str, Any]],
            datasets: Mapping[str, ContextDataset], config: TrainConfig,
            seeds: Sequence[int] = (0,), n_context: int | None = None,
            cache: bool = True, run: RunSettings | None = None
            ) -> tuple[dict[str, np.ndarray], dict[str, list[Trained]]]:
    """Train every method on every seed and evaluate on ``datasets["test"]``.

    Args:
        methods: names, or ``{label: {"method": name, **overrides}}`` to compare variants.
        datasets: ``{"train", "val", "test"}`` ContextDatasets of one task.
        config: training configuration (its seed is replaced by each seed).
        seeds: training seeds (the paper reports 3).
        n_context: context size at test time (default: ``config.n_context``).
        run: the run settings (``train_method``).

    Returns:
        ``(test_mse, trained)``: ``{label: array (len(seeds),)}`` test MSE in original units,
        and ``{label: [Trained per seed]}``.
    """
    for split in ("train", "val", "test"):
        if split not in datasets:
            raise UnknownNameError(f"datasets needs a {split!r} split; got {sorted(datasets)}")
    if not isinstance(methods, Mapping):
        methods = {m: {"method": m} for m in methods}
    n_test = config.n_context if n_context is None else n_context
    mse: dict[str, np.ndarray] = {}
    trained: dict[str, list[Trained]] = {}
    for label, spec in methods.items():
        spec = dict(spec)
        method = spec.pop("method", label)
        runs = [train_method(method, datasets["train"], datasets["val"], config, s, spec, cache,
                             run) for s in seeds]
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
