"""Training and evaluation of every model.

* ``TrainConfig`` -- a frozen description of one training run (paper defaults: Adam 1e-3,
  batch 64, 8 context points).
* ``fit(model, train, val, config) -> TrainResult`` -- end-to-end gradient descent on the
  model's ``loss`` (normalised-target MSE), validation MSE every ``eval_every`` steps, and the
  best-validation weights loaded back at the end (paper: "we test on the model with the best
  validation loss").
* ``evaluate(model, dataset, n_context)`` -- MSE in the original units over every transition and
  state dimension (the quantity of the paper's tables), with reproducible contexts;
  ``subset="at_rest"`` averages only over the transitions whose object came to rest
  (``ContextDataset.at_rest``; contexts are still drawn from every transition), and
  ``evaluate_subsets`` returns both from one pass.
* Model selection (``TrainConfig.select_on``): the validation MSE over all transitions
  (``"all"``, the paper's rule and the default of ``fit``) or over those at rest
  (``"at_rest"``, the Table I runner's default for single-step tasks: a few slides that never
  stop carry errors 10-100x the rest and would otherwise decide which checkpoint is kept).

Saving and loading trained models (``save_model`` / ``load_model``, checkpoints that rebuild the
model through ``make_model``) live in ``iida_lite.train.checkpoints``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from iida_lite.checks import is_int as _is_int
from iida_lite.checks import is_num as _is_num
from iida_lite.data.context import DEFAULT_SAMPLING, ContextDataset, ContextSampling
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.progress import progress_bar

# ---------------------------------------------------------------------- configuration
#: Transitions an MSE averages over: every one, or only those whose object came to rest.
SUBSETS: tuple[str, ...] = ("all", "at_rest")



@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        steps: total gradient steps.
        lr: Adam learning rate (paper: 1e-3).
        batch_size: query transitions per step (paper: 64).
        eval_every: validate every this many steps (and always after the last step).
        n_context: context points per query (paper: 8 single-step, 128 multi-step, 4 robot).
        variable_n: draw ``N`` uniformly from ``n_context_range`` for every batch (CNP-style
            training across context sizes, including the no-context vector when low is 0).
        n_context_range: ``(low, high)`` inclusive; default ``(0, n_context)`` when
            ``variable_n``; only allowed with ``variable_n=True``.
        eval_n_context: ``N`` used for validation; default ``n_context``.
        sampling: how context points are drawn (``ContextSampling``: the query excluded, without
            replacement; ``ContextSampling.original()`` is the original code's sampler).
        seed: seeds the batch sampler and torch's RNG (dropout) -- same seed, same run.
        eval_seed: seed of the validation contexts (fixed so evaluations are comparable).
        device: ``"auto"`` (cuda if available, else cpu), ``"cpu"``, ``"cuda"``, ``"cuda:1"``.
        lr_decay_gamma, lr_decay_step: multiply the learning rate by gamma every ``step``
            gradient steps (StepLR); both or neither (default: no decay).
        grad_clip: clip the global gradient norm to this value (default: none).
        progress: show a tqdm progress bar.
        max_seconds: stop after this wall time (then validate once more); default: no limit.
        target_val_mse: stop as soon as a validation MSE is at or below this (time-to-quality).
        eval_batch_size: queries per evaluation batch.
        select_on: which validation MSE picks the kept checkpoint (and meets
            ``target_val_mse``): ``"all"`` transitions, or only those ``"at_rest"`` (needs a
            validation set with end statuses, i.e. single-step simulation data).
    """

    steps: int = 2000
    lr: float = 1e-3
    batch_size: int = 64
    eval_every: int = 100
    n_context: int = 8
    variable_n: bool = False
    n_context_range: tuple[int, int] | None = None
    eval_n_context: int | None = None
    sampling: ContextSampling = DEFAULT_SAMPLING
    seed: int = 0
    eval_seed: int = 0
    device: str = "auto"
    lr_decay_gamma: float | None = None
    lr_decay_step: int | None = None
    grad_clip: float | None = None
    progress: bool = False
    max_seconds: float | None = None
    target_val_mse: float | None = None
    eval_batch_size: int = 1024
    select_on: str = "all"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # numpy scalars -> Python (checkpoints store plain)
            v = getattr(self, f.name)
            if isinstance(v, np.generic) and not isinstance(v, np.bool_):
                object.__setattr__(self, f.name, v.item())
        for name in ("steps", "batch_size", "eval_every", "eval_batch_size"):
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise ValueError(f"TrainConfig.{name} must be a positive int; got {v!r}")
        for name in ("n_context", "seed", "eval_seed"):
            v = getattr(self, name)
            if not _is_int(v) or v < 0:
                raise ValueError(f"TrainConfig.{name} must be an int >= 0; got {v!r}")
        if self.eval_n_context is not None and (not _is_int(self.eval_n_context)
                                                or self.eval_n_context < 0):
            raise ValueError(f"TrainConfig.eval_n_context must be None or an int >= 0; got "
                             f"{self.eval_n_context!r}")
        if not _is_num(self.lr) or self.lr <= 0:
            raise ValueError(f"TrainConfig.lr must be a positive number; got {self.lr!r}")
        if not isinstance(self.sampling, ContextSampling):
            raise ValueError(f"TrainConfig.sampling must be a ContextSampling; got "
                             f"{self.sampling!r}")
        for name in ("variable_n", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"TrainConfig.{name} must be True or False; got "
                                 f"{getattr(self, name)!r}")
        self._check_range()
        if (self.lr_decay_gamma is None) != (self.lr_decay_step is None):
            raise ValueError("set both TrainConfig.lr_decay_gamma and lr_decay_step (StepLR), or "
                             "neither")
        if self.lr_decay_gamma is not None:
            if not _is_num(self.lr_decay_gamma) or not 0 < self.lr_decay_gamma <= 1:
                raise ValueError(f"TrainConfig.lr_decay_gamma must lie in (0, 1]; got "
                                 f"{self.lr_decay_gamma!r}")
            if not _is_int(self.lr_decay_step) or self.lr_decay_step < 1:
                raise ValueError(f"TrainConfig.lr_decay_step must be a positive int; got "
                                 f"{self.lr_decay_step!r}")
        for name in ("grad_clip", "max_seconds"):
            v = getattr(self, name)
            if v is not None and (not _is_num(v) or v <= 0):
                raise ValueError(f"TrainConfig.{name} must be None or a positive number; got "
                                 f"{v!r}")
        if self.target_val_mse is not None and (not _is_num(self.target_val_mse)
                                                or self.target_val_mse < 0):
            raise ValueError(f"TrainConfig.target_val_mse must be None or a number >= 0; got "
                             f"{self.target_val_mse!r}")
        if not isinstance(self.device, str):
            raise ValueError(f"TrainConfig.device must be a string like 'auto', 'cpu' or "
                             f"'cuda'; got {self.device!r}")
        device_kind(self.device)  # a malformed device string fails here; availability is
        # checked when training starts (``fit``), so a config (and a checkpoint) that says
        # "cuda" is still readable on a machine without one
        if self.select_on not in SUBSETS:
            raise ValueError(f"TrainConfig.select_on must be one of {list(SUBSETS)}; got "
                             f"{self.select_on!r}")

    def _check_range(self) -> None:
        rng = self.n_context_range
        if rng is None:
            return
        if not self.variable_n:
            raise ValueError("TrainConfig.n_context_range is only used with variable_n=True")
        if (not isinstance(rng, tuple | list) or len(rng) != 2
                or not all(_is_int(v) for v in rng) or not 0 <= rng[0] <= rng[1]):
            raise ValueError(f"TrainConfig.n_context_range must be (low, high) ints with "
                             f"0 <= low <= high; got {rng!r}")
        object.__setattr__(self, "n_context_range", (int(rng[0]), int(rng[1])))

    @property
    def context_range(self) -> tuple[int, int]:
        """Inclusive ``(low, high)`` of training ``N``: ``(n, n)`` unless ``variable_n``."""
        if not self.variable_n:
            return (self.n_context, self.n_context)
        return self.n_context_range or (0, self.n_context)

    @property
    def train_n_context(self) -> int | tuple[int, int]:
        """What the sampler gets: ``n_context``, or the range when ``variable_n``."""
        return self.context_range if self.variable_n else self.n_context

    @property
    def val_n_context(self) -> int:
        return self.n_context if self.eval_n_context is None else self.eval_n_context

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def device_kind(device: str | torch.device = "auto") -> torch.device | None:
    """The ``torch.device`` a device string names (None for ``"auto"``), without asking whether
    this machine has it; ``ValueError`` for anything but ``"auto"``, ``"cpu"``, ``"cuda"`` or
    ``"cuda:<index>"``."""
    if str(device) == "auto":
        return None
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"unknown device {device!r}; use 'auto', 'cpu', 'cuda' or "
                         "'cuda:<index>'") from err
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device {device!r} is not supported; use 'auto', 'cpu', 'cuda' or "
                         "'cuda:<index>'")
    return dev


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """``"auto"`` -> cuda when available, else cpu; anything else as ``torch.device``, refused
    (``ValueError``) when this machine lacks it."""
    dev = device_kind(device)
    if dev is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if dev.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0 or (dev.index is not None and dev.index >= count):
            raise ValueError(f"device {device!r} was asked for but this machine has "
                             f"{count} usable CUDA device(s); use 'auto' or 'cpu'")
    return dev


def _fork_devices(device: torch.device) -> list[int]:
    if device.type != "cuda":
        return []
    return [device.index if device.index is not None else torch.cuda.current_device()]


# ---------------------------------------------------------------------- checks
def check_data(model: DynamicsModel, dataset: ContextDataset, n_context: int,
               sampling: ContextSampling = DEFAULT_SAMPLING, what: str = "dataset") -> None:
    """Raise ``ValueError`` unless ``dataset`` fits the model and can give ``n_context`` points
    to every query."""
    if not isinstance(dataset, ContextDataset):
        raise TypeError(f"{what} must be a ContextDataset; got {type(dataset).__name__}")
    model.check_dataset(dataset, what)
    if n_context == 0:
        return
    exclude_query, replace = sampling.exclude_query, sampling.replace
    have = int(dataset.env_counts().min()) - (1 if exclude_query else 0)
    need = 1 if replace else n_context
    if have < need:
        besides = " besides the query" if exclude_query else ""
        how = "with replacement" if replace else "without replacement"
        fix = "" if replace else " or ContextSampling(replace=True)"
        raise ValueError(f"{what}: its smallest environment has {have} transition(s) available "
                         f"as context{besides}; drawing {n_context} context points {how} needs "
                         f"{need}. Use fewer context points{fix}")


# ---------------------------------------------------------------------- evaluation
#: Rows of ``point_features`` computed at once by the fast path (bounds its peak memory).
FEATURE_CHUNK = 65536


def per_transition_mse(model: DynamicsModel, dataset: ContextDataset, n_context: int,
                       seed: int = 0, batch_size: int = 1024,
                       sampling: ContextSampling = DEFAULT_SAMPLING,
                       fast: bool = True) -> np.ndarray:
    """Squared error of every transition, averaged over state dims, original units, ``(M,)``.

    Every transition is a query once (``dataset.iter_batches``), with contexts drawn from a
    generator seeded by ``seed``: the same call gives the same number. ``batch_size`` queries
    share one draw, so it is part of what fixes the contexts (keep it to compare numbers).

    ``fast=True`` (the default) does the same computation with less work (``_fast_errors``):
    a model that ignores the context gets none sampled or gathered; an IIDA model whose encoder
    has a per-point part (average pooling, transformer) runs it once per distinct transition
    and pools by index, on the very same contexts; all of it under ``torch.inference_mode``.
    Equal to the plain path to float rounding (``tests/test_scale_eval.py``). ``fast=False``,
    and every other model (LSTM, iMAML), take the plain path: ``model.predict`` on gathered
    points (eval mode, no gradients; models whose inference needs gradients override
    ``predict``).
    """
    check_data(model, dataset, n_context, sampling)
    if fast:
        err = _fast_errors(model, dataset, n_context, seed, batch_size, sampling)
        if err is not None:
            return err
    errs = []
    for batch in dataset.iter_batches(batch_size, n_context, seed, str(model.device), sampling):
        pred = model.predict(batch)
        errs.append(((pred.double() - batch.s_next.double()) ** 2).mean(dim=1))
    return torch.cat(errs).cpu().numpy()


def _fast_errors(model: DynamicsModel, dataset: ContextDataset, n_context: int, seed: int,
                 batch_size: int, sampling: ContextSampling) -> np.ndarray | None:
    """``per_transition_mse``'s fast path, or None when ``model`` has none."""
    context_free = not model.uses_context and type(model).predict is DynamicsModel.predict
    indexed = hasattr(model, "point_features") and hasattr(model, "predict_indexed")
    if not context_free and not indexed:
        return None
    device = model.device
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            if context_free:  # the context is never read: none is drawn or gathered
                errs = [((model.predict(b).double() - b.s_next.double()) ** 2).mean(dim=1)
                        for b in dataset.iter_batches(batch_size, 0, seed, str(device), sampling)]
                return torch.cat(errs).cpu().numpy()
            t = dataset._tensors(str(device))
            feats = [model.point_features(t["points"][i:i + FEATURE_CHUNK])
                     for i in range(0, dataset.n_transitions, FEATURE_CHUNK)]
            if feats[0] is None:
                return None
            feats = torch.cat(feats)
            errs = []
            for query, ctx in dataset.iter_index_batches(
                    batch_size, n_context, seed, sampling,
                    ordered=not getattr(model, "order_invariant", False)):
                q = torch.as_tensor(query, device=device)
                pred = model.predict_indexed(feats, t["s"][q], t["a"][q],
                                             torch.as_tensor(ctx, device=device))
                errs.append(((pred.double() - t["s_next"][q].double()) ** 2).mean(dim=1))
            return torch.cat(errs).cpu().numpy()
    finally:
        model.train(was_training)


def evaluation_seed(training_seed: int) -> int:
    """Seed of the test-set context draws for a model trained with ``training_seed``: the one
    rule every test MSE of the course uses (notebooks, Table I, studies)."""
    return 1000 + int(training_seed)


def _check_subset(subset: str, dataset: ContextDataset, what: str = "dataset") -> None:
    if subset not in SUBSETS:
        raise ValueError(f"subset must be one of {list(SUBSETS)}; got {subset!r}")
    if subset == "at_rest":
        if dataset.status is None:
            raise ValueError(f"{what} records no end statuses (multi-step data, or built "
                             "without them): an at-rest MSE needs single-step simulation data; "
                             "use subset='all'")
        if not dataset.at_rest().any():
            raise ValueError(f"{what} has no transition at rest: its at-rest MSE is undefined")


def subset_means(err: np.ndarray, dataset: ContextDataset) -> dict[str, Any]:
    """``{"mse", "n", "mse_at_rest", "n_at_rest"}`` of per-transition errors ``err`` ``(M,)``
    of ``dataset``; the at-rest entries are None when the data records no statuses (and the
    MSE is None when no transition is at rest)."""
    out: dict[str, Any] = {"mse": float(err.mean()), "n": int(err.size),
                           "mse_at_rest": None, "n_at_rest": None}
    if dataset.status is not None:
        rest = dataset.at_rest()
        out["n_at_rest"] = int(rest.sum())
        out["mse_at_rest"] = float(err[rest].mean()) if rest.any() else None
    return out


def evaluate_subsets(model: DynamicsModel, dataset: ContextDataset, n_context: int,
                     seed: int = 0, batch_size: int = 1024,
                     sampling: ContextSampling = DEFAULT_SAMPLING) -> dict[str, Any]:
    """MSE over all transitions and over those at rest, from one pass with the contexts of
    ``evaluate`` (``subset_means``)."""
    err = per_transition_mse(model, dataset, n_context, seed, batch_size, sampling)
    return subset_means(err, dataset)


def evaluate(model: DynamicsModel, dataset: ContextDataset, n_context: int, seed: int = 0,
             batch_size: int = 1024, sampling: ContextSampling = DEFAULT_SAMPLING,
             subset: str = "all") -> float:
    """Mean squared error in original units over all transitions and state dims (as the
    paper's tables); contexts of ``n_context`` points, reproducible under ``seed``.

    ``subset="at_rest"`` averages over the transitions whose object came to rest only
    (``ContextDataset.at_rest``); every query still gets the same contexts, drawn from all of its
    environment's transitions (a robot sees the slides that did not stop, too)."""
    _check_subset(subset, dataset)
    err = per_transition_mse(model, dataset, n_context, seed, batch_size, sampling)
    return float(err.mean() if subset == "all" else err[dataset.at_rest()].mean())


def per_env_mse(model: DynamicsModel, dataset: ContextDataset, n_context: int, seed: int = 0,
                batch_size: int = 1024,
                sampling: ContextSampling = DEFAULT_SAMPLING) -> np.ndarray:
    """MSE (original units) of every environment, ``(E,)``; same contexts as ``evaluate``."""
    err = per_transition_mse(model, dataset, n_context, seed, batch_size, sampling)
    return np.bincount(dataset.env_ids, weights=err, minlength=dataset.n_envs) / np.maximum(
        dataset.env_counts(), 1)


# ---------------------------------------------------------------------- training
@dataclass(frozen=True)
class TrainResult:
    """What ``fit`` returns.

    Attributes:
        model: the trained model, holding the best-validation weights, in eval mode.
        history: lists with one entry per evaluation: ``step``, ``train_loss`` (mean training
            loss since the previous evaluation, normalised space), ``val_mse`` (original
            units, all transitions), ``time_s`` (wall seconds since the start of ``fit``),
            ``lr``; and ``val_mse_at_rest`` when the validation data records end statuses.
        best_step: step of the best validation MSE (``config.select_on``'s).
        best_val_mse: that MSE, original units.
        wall_time_s: total wall time of ``fit``.
        config: the ``TrainConfig`` used.
        steps_done: gradient steps taken.
        stop_reason: ``"steps"``, ``"max_seconds"`` or ``"target_val_mse"``.
    """

    model: DynamicsModel = field(repr=False)
    history: dict[str, list[float]] = field(repr=False)
    best_step: int
    best_val_mse: float
    wall_time_s: float
    config: TrainConfig = field(repr=False)
    steps_done: int = 0
    stop_reason: str = "steps"

    def time_to(self, val_mse: float) -> float | None:
        """Wall seconds until validation MSE first reached ``val_mse`` (None if never)."""
        for t, v in zip(self.history["time_s"], self.history["val_mse"], strict=True):
            if v <= val_mse:
                return t
        return None


def _make_optimizer(params: list[torch.nn.Parameter], lr: float,
                    device: torch.device) -> torch.optim.Optimizer:
    """Adam; the fused kernel on cpu/cuda (same algorithm, ~1.5x faster for these small nets)."""
    fused = device.type in ("cpu", "cuda") and all(p.is_floating_point() for p in params)
    return torch.optim.Adam(params, lr=lr, fused=fused or None)


def _make_scheduler(opt: torch.optim.Optimizer, config: TrainConfig):
    if config.lr_decay_gamma is None:
        return None
    return torch.optim.lr_scheduler.StepLR(opt, step_size=config.lr_decay_step,
                                           gamma=config.lr_decay_gamma)


def fit(model: DynamicsModel, train: ContextDataset, val: ContextDataset,
        config: TrainConfig | None = None) -> TrainResult:
    """Train ``model`` end-to-end on ``train``, select on ``val``.

    Steps: check that both datasets fit the model and the context sizes; move the model to the
    device; fit the normaliser on ``train`` only; then ``config.steps`` Adam steps on
    ``model.loss`` of random batches (tensor ops only), validating with ``evaluate`` every
    ``eval_every`` steps and at the end. The best-validation ``state_dict`` is loaded back into
    ``model`` before returning. Deterministic under ``config.seed`` (the sampler's generator and
    torch's RNG, forked so the caller's global RNG is untouched) for a given initial model.

    Returns:
        ``TrainResult``; ``model`` is trained in place and returned in eval mode.
    """
    config = TrainConfig() if config is None else config
    if not isinstance(model, DynamicsModel):
        raise TypeError(f"model must be a DynamicsModel (see make_model); got "
                        f"{type(model).__name__}")
    n_max = config.context_range[1]
    check_data(model, train, n_max, config.sampling, "train")
    check_data(model, val, config.val_n_context, config.sampling,
               "val")
    if config.select_on != "all":
        _check_subset(config.select_on, val, "val")
    device = resolve_device(config.device)
    model.to(device)
    model.fit_normalizer(train)
    with torch.random.fork_rng(devices=_fork_devices(device)):
        torch.manual_seed(config.seed)
        result = _train_loop(model, train, val, config, device)
    model.train_config = config
    return result


def _train_loop(model: DynamicsModel, train: ContextDataset, val: ContextDataset,
                config: TrainConfig, device: torch.device) -> TrainResult:
    t0 = time.perf_counter()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = _make_optimizer(params, config.lr, device)
    sched = _make_scheduler(opt, config)
    rng = np.random.default_rng(config.seed)
    keys = ["step", "train_loss", "val_mse", "time_s", "lr"]
    if val.status is not None:
        keys.append("val_mse_at_rest")
    select_key = "val_mse" if config.select_on == "all" else "val_mse_at_rest"
    history: dict[str, list[float]] = {k: [] for k in keys}
    best = (math.inf, 0, None)  # (val_mse, step, state_dict)
    running, count, step, stop_reason = torch.zeros((), device=device), 0, 0, "steps"
    label = model.name
    if getattr(getattr(model, "encoder", None), "block_type", "standard") != "standard":
        label += f" ({model.encoder.block_type} block)"  # told apart from the default block
    if config.variable_n:  # not labelled like the fixed-N model of the same name
        label += " (variable N {}-{})".format(*config.context_range)
    # leave=False: the finished bar's widget is closed, so a saved notebook keeps no widget
    # ("model not found" on reopening); the line printed below stays instead
    bar = progress_bar(total=config.steps, disable=not config.progress, desc=label, leave=False)

    def validate() -> float:
        nonlocal running, count, best
        means = subset_means(per_transition_mse(model, val, config.val_n_context,
                                                config.eval_seed, config.eval_batch_size,
                                                config.sampling), val)
        history["step"].append(step)
        history["train_loss"].append(float(running) / count if count else math.nan)
        history["val_mse"].append(means["mse"])
        if "val_mse_at_rest" in history:
            rest = means["mse_at_rest"]
            history["val_mse_at_rest"].append(math.nan if rest is None else rest)
        val_mse = history[select_key][-1]
        history["time_s"].append(time.perf_counter() - t0)
        history["lr"].append(opt.param_groups[0]["lr"])
        running, count = torch.zeros((), device=device), 0
        if val_mse < best[0]:
            state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            best = (val_mse, step, state)
        bar.set_postfix(loss=history["train_loss"][-1], val=val_mse, refresh=False)
        return val_mse

    model.train()
    # a model that never reads the context gets none gathered; its indices are still drawn,
    # so every batch (and the run) is the same as with the points
    gather = model.uses_context
    while step < config.steps:
        batch = train.sample_batch(config.batch_size, config.train_n_context, rng, str(device),
                                   config.sampling, gather)
        loss = model.loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if config.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(params, config.grad_clip)
        opt.step()
        if sched is not None:
            sched.step()
        running += loss.detach()
        count += 1
        step += 1
        bar.update(1)
        out_of_time = (config.max_seconds is not None
                       and time.perf_counter() - t0 >= config.max_seconds)
        if step % config.eval_every == 0 or step == config.steps or out_of_time:
            val_mse = validate()
            if config.target_val_mse is not None and val_mse <= config.target_val_mse:
                stop_reason = "target_val_mse"
                break
            if out_of_time:
                stop_reason = "max_seconds"
                break
    bar.close()
    best_val, best_step, state = best
    if config.progress:
        print(f"{label}: {step} steps in {time.perf_counter() - t0:.0f} s, best validation MSE "
              f"{best_val:.3g} at step {best_step}")
    if state is not None:
        model.load_state_dict(state)
    model.eval()
    if not math.isfinite(best_val):
        raise RuntimeError(f"training {model.name!r} never produced a finite validation MSE "
                           f"(history: {history['val_mse'][:5]}...); lower the learning rate "
                           "or set grad_clip")
    return TrainResult(model=model, history=history, best_step=best_step,
                       best_val_mse=best_val, wall_time_s=time.perf_counter() - t0,
                       config=config, steps_done=step, stop_reason=stop_reason)
