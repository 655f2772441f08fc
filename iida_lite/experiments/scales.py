"""iida_lite.experiments.scales."""

from __future__ import annotations

import copy
import dataclasses
import json
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from iida_lite.checks import (
    ArgumentError,
    UnknownNameError,
    choice,
    count,
    is_int,
    is_num,
    names,
    seeds,
    widths,
)
from iida_lite.data.multi_step import EDITS
from iida_lite.data.policies import POLICY_VARIANTS
from iida_lite.envs.registry import ALL_TASKS, BODIES
from iida_lite.experiments import paper
from iida_lite.models.registry import MODEL_REGISTRY, model_fields
from iida_lite.train.loop import TrainConfig, resolve_device

SCALES = ("smoke", "cpu", "paper")
#: Tasks whose simulated transitions record an end status (at rest, never stopped, off the
#: table): their runs select checkpoints on the at-rest validation MSE by default.
AT_REST_TASKS = ("slide_puck", "push_box")

@dataclass(frozen=True)
class MethodScale:
    """What a scale changes for one method: model fields (``model``, e.g. iMAML's narrower
    network) and training fields (``train``; a ``steps`` here is the method's own budget, which
    an experiment's ``steps`` does not override)."""

    model: Mapping[str, Any] = field(default_factory=dict)
    train: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Scale:
    """One scale of one task: its training fields (``TrainConfig`` fields, with
    ``lr_decay_step``, the step of a x0.1 LR decay), its context size ``n_context`` (points at
    training and test time) and each method's changes (``methods``)."""

    train: Mapping[str, Any]
    n_context: int
    methods: Mapping[str, MethodScale] = field(default_factory=dict)


#: Method-specific learning rates (paper: iMAML's outer LR 2.5e-3; everything else 1e-3).
METHOD_LR: dict[str, float] = {"imaml": 2.5e-3}
_SINGLE = ("slide_puck", "push_box")
_BODIES = ("hopper", "swimmer", "humanoid")
#: iMAML adapts a weight copy per task, ~100x the cost of an IIDA step at the paper's sizes on a
#: CPU: the smoke and CPU scales use 16 tasks per meta-batch and a 128-wide network (stated
#: wherever its numbers are shown).
_IMAML_SMALL = {"hidden": (128, 128)}

#: Every scale x task, the one table of the experiments' settings (``resolve`` merges it with an
#: experiment's own choices).
#:
#: * ``paper``: the paper's data and training lengths. Slide Puck: the original's 4000 epochs of
#:   ~16 iterations with a x0.1 step at half; Push Box 20000 epochs of 2 iterations, step at 15000
#:   epochs. The bodies: the original trained 30 / 4 / 4 "epochs" of one step per transition
#:   (millions of steps); we use a fixed budget with the same x0.1 decay near the end. Robot
#:   sliding (appendix): 10 000 steps, best validation checkpoint, x0.1 LR at half. Context: 8
#:   single-step, 128 multi-step, 4 on the robot. iMAML: meta-batches of 16 tasks (the paper
#:   does not state its meta-batch; 16 is the iMAML authors' script default).
#: * ``cpu``: the largest runs that finish on 2 CPU cores in about an hour per table block.
#:   Single-step tasks: the paper's data, 10 000 steps (x0.1 LR at 5 000). Multi-step bodies: the
#:   ``MultiStepConfig.cpu`` data (20/5/5 paths of <= 200 steps, Humanoid 10/3/3; 10
#:   environments per split), N = 32 context points, 2 000 steps (x0.1 LR at 1 500). The robot:
#:   840 slides, the paper's 10 000 steps fit a CPU. iMAML: 1 000 meta-steps on single-step
#:   tasks, 300 on the bodies (whose inner loops see 32 points).
#: * ``smoke``: small data, 1 500 steps; smoke-mode multi-step data has as few as 40 transitions
#:   per environment, so N = 32 there. iMAML: 100 steps.
SCALE_TABLE: dict[tuple[str, str], Scale] = {
    **{("paper", t): Scale({"steps": steps, "lr_decay_step": decay, "eval_every": 1000}, n,
                           {"imaml": MethodScale(train={"batch_size": 16})})
       for t, steps, decay, n in (("slide_puck", 64000, 32000, 8), ("push_box", 40000, 30000, 8),
                                  *((b, 20000, 15000, 128) for b in _BODIES))},
    ("paper", "robot_slide"): Scale({"steps": 10000, "lr_decay_step": 5000, "eval_every": 250},
                                    4, {"imaml": MethodScale(train={"batch_size": 16})}),
    **{("cpu", t): Scale({"steps": 10000, "lr_decay_step": 5000, "eval_every": 1000}, 8,
                         {"imaml": MethodScale(_IMAML_SMALL, {
                             "steps": 1000, "lr_decay_step": 500, "eval_every": 500,
                             "batch_size": 16})})
       for t in _SINGLE},
    **{("cpu", b): Scale({"steps": 2000, "lr_decay_step": 1500, "eval_every": 250}, 32,
                         {"imaml": MethodScale(_IMAML_SMALL, {
                             "steps": 300, "lr_decay_step": 225, "eval_every": 100,
                             "batch_size": 16})})
       for b in _BODIES},
    ("cpu", "robot_slide"): Scale({"steps": 10000, "lr_decay_step": 5000, "eval_every": 250}, 4,
                                  {"imaml": MethodScale(_IMAML_SMALL, {
                                      "steps": 1000, "lr_decay_step": 500, "eval_every": 500,
                                      "batch_size": 16})}),
    **{("smoke", t): Scale({"steps": 1500, "eval_every": 250}, n,
                           {"imaml": MethodScale(_IMAML_SMALL, {"steps": 100, "batch_size": 16,
                                                                "eval_every": 50})})
       for t, n in (("slide_puck", 8), ("push_box", 8), *((b, 32) for b in _BODIES),
                    ("robot_slide", 4))},
}


def scale_of(scale: str, task: str) -> Scale:
    """The ``SCALE_TABLE`` entry of ``scale`` and ``task`` (clear errors for unknown names)."""
    choice("scale", scale, SCALES)
    choice("task", task, ALL_TASKS)
    return SCALE_TABLE[(scale, task)]


def resolve(scale: str, task: str, method: str, steps: int | None = None
            ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The one merge of the settings of a (scale, task, method): ``(training fields, model
    fields)``. Training: the scale's, then the method's (``MethodScale.train``), then
    ``steps`` unless the method fixes its own; the x0.1 LR decay moves to half of a ``steps``
    that ends before it. Model: the method's ``MethodScale.model``. Also the learning rate
    (``METHOD_LR``)."""
    spec = scale_of(scale, task)
    own = spec.methods.get(method, MethodScale())
    t = {**spec.train, **own.train}
    decay = ({"lr_decay_gamma": 0.1, "lr_decay_step": t.pop("lr_decay_step")}
             if "lr_decay_step" in t else {})
    if steps is not None and "steps" not in own.train:
        t["steps"] = steps
        if decay and decay["lr_decay_step"] >= steps:
            decay = {"lr_decay_gamma": 0.1, "lr_decay_step": max(1, steps // 2)}
    return {"lr": METHOD_LR.get(method, 1e-3), **t, **decay}, dict(own.model)


@dataclass(frozen=True)
class ExperimentConfig:
    """One Table I experiment on one task.

    Attributes:
        task: single-step task name (``"slide_puck"``, ``"push_box"``).
        methods: model registry names.
        seeds: data and training seeds (the paper: 3).
        scale: ``"smoke"`` (small data, short training), ``"cpu"`` (the largest runs that
            fit 2 CPU cores, see ``CPU_TRAINING``) or ``"paper"`` (the paper's data sizes and
            training lengths).
        n_context: context points at training and test time; None: the task's default
            (paper: 8 single-step, 128 multi-step; smoke multi-step: 32).
        steps: override the number of gradient steps (None: the scale's default).
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        overrides: ``((method, ((field, value), ...)), ...)`` model overrides.
        edits: multi-step bodies only: ``"mjspec"`` (ours) or ``"original"`` (Hopper and
            Swimmer environments edited as the original code did, ``envs.original_edits``).
        select_on: which validation MSE keeps a checkpoint (``TrainConfig.select_on``); None:
            ``"at_rest"`` for single-step tasks (slides that never stop, whose errors are
            10-100x the rest, no longer decide the kept step), ``"all"`` for the bodies (their
            transitions have no end status, and for any data without statuses). ``"all"`` is
            the rule of the files made before the change.
        variant: a label for a control experiment (e.g. ``"dr-imaml-budget"``: DR with
            iMAML's network and step count); a non-empty variant is its own table block.
        train: ``((field, value), ...)``: ``TrainConfig`` fields set on every run after the
            scale's (``--set train.lr=2e-3`` on the command line); the experiment's own fields
            (``n_context``, ``steps``, ``device``, ``select_on``) and a run's ``seed`` are set
            by their own names, not here.
        policy: multi-step bodies only: the behaviour policy of the data
            (``MultiStepConfig.policy``): ``"linear"`` (the standing policy of the shipped
            rows) or ``"sac"`` (the Soft Actor-Critic actor); a non-default policy is its own
            table block (``results.block_key``).
    """

    task: str = "slide_puck"
    methods: tuple[str, ...] = paper.METHODS
    seeds: tuple[int, ...] = (0, 1, 2)
    scale: str = "paper"
    n_context: int | None = None
    steps: int | None = None
    device: str = "auto"
    overrides: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = field(default=())
    edits: str = "mjspec"
    select_on: str | None = None
    variant: str = ""
    policy: str = "linear"
    train: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        choice("scale", self.scale, SCALES)
        choice("task", self.task, ALL_TASKS)
        names("methods", self.methods, sorted(MODEL_REGISTRY))
        seeds("seeds", self.seeds)
        choice("edits", self.edits, EDITS)
        if self.edits != "mjspec" and self.task not in BODIES:
            raise ValueError(f"edits={self.edits!r} applies to the multi-step bodies, not "
                             f"{self.task!r}")
        choice("policy", self.policy, POLICY_VARIANTS)
        if self.policy != "linear" and self.task not in BODIES:
            raise ValueError(f"policy={self.policy!r} applies to the multi-step bodies, not "
                             f"{self.task!r}")
        if not isinstance(self.variant, str) or not all(
                c.isalnum() or c in "-_." for c in self.variant):
            raise ValueError(f"variant must be a short label of letters, digits, '-', '_' or "
                             f"'.'; got {self.variant!r}")
        if self.select_on is not None and self.select_on not in ("all", "at_rest"):
            raise ValueError(f"unknown select_on {self.select_on!r}; allowed: 'all', 'at_rest' "
                             "or None (the task's default)")
        if self.select_on == "at_rest" and self.task in BODIES:
            raise ValueError(f"select_on='at_rest' needs end statuses; {self.task!r} is a "
                             "multi-step body whose transitions have none: use 'all'")
        count("steps", self.steps, optional=True)
        if self.n_context is not None and (not is_int(self.n_context) or self.n_context < 0):
            raise ValueError(f"n_context must be an int >= 0 or None, got {self.n_context!r}")
        resolve_device(self.device)  # a CUDA device on a CPU-only machine fails here, at once
        for name in ("methods", "seeds"):
            values = tuple(getattr(self, name))
            unique = tuple(dict.fromkeys(values))
            if len(unique) != len(values):
                warnings.warn(f"ExperimentConfig.{name} lists a value twice ({list(values)}); "
                              f"each runs once: {list(unique)}", stacklevel=3)
            object.__setattr__(self, name, unique)
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        if self.steps is not None:
            object.__setattr__(self, "steps", int(self.steps))
        _check_overrides(self.overrides, self.methods)
        object.__setattr__(self, "train", _check_train(self.train))
        if self.train:  # every run's TrainConfig checks the values, before any work
            for method in self.methods:
                self.train_config(method, self.seeds[0])

    def single(self, method: str, seed: int) -> ExperimentConfig:
        """The one run ``(method, seed)`` of this experiment, as a configuration of its own
        that keeps every setting, ``overrides`` of the other methods included: a launcher's
        job records the whole experiment's settings in the results file it shares with its
        sibling jobs (their configurations may differ only in methods and seeds). The only
        configuration whose ``overrides`` may name a method it does not run."""
        choice("method", method, self.methods)
        if seed not in self.seeds:
            raise ArgumentError(f"seed must be one of this experiment's seeds {list(self.seeds)};"
                                f" got {seed!r}")
        out = copy.copy(self)  # no __post_init__: the other methods' overrides stay
        object.__setattr__(out, "methods", (method,))
        object.__setattr__(out, "seeds", (int(seed),))
        return out

    @property
    def selection(self) -> str:
        """``select_on``, or the task's default: ``"at_rest"`` for the simulated single-step
        tasks (``AT_REST_TASKS``), ``"all"`` for every other (the bodies, and tasks whose data
        record no end statuses), so a caller that passes no validation set gets the same rule
        as the runner."""
        if self.select_on is not None:
            return self.select_on
        return "at_rest" if self.task in AT_REST_TASKS else "all"

    @property
    def context_size(self) -> int:
        """``n_context``, or the task's default at this scale."""
        if self.n_context is not None:
            return self.n_context
        return scale_of(self.scale, self.task).n_context

    def method_overrides(self, method: str) -> dict[str, Any]:
        """Model fields of ``method``: the scale's defaults, then ``overrides``."""
        _, out = resolve(self.scale, self.task, method)
        out.update(dict(dict(self.overrides).get(method, ())))
        return out

    def train_config(self, method: str, seed: int, val: Any = None) -> TrainConfig:
        """The ``TrainConfig`` of one run.

        ``steps`` overrides every method's steps except where the scale fixes a method's own
        (smoke and CPU iMAML). ``val``, the validation ``ContextDataset`` when known: with the
        default ``select_on`` (None), data that records no end statuses is selected on all
        transitions (there is nothing to leave out); an explicit ``select_on="at_rest"`` on such
        data fails in ``fit``."""
        train, _ = resolve(self.scale, self.task, method, self.steps)
        select = self.selection
        if self.select_on is None and val is not None and val.status is None:
            select = "all"
        return TrainConfig(n_context=self.context_size, seed=seed, device=self.device,
                           select_on=select, **{**train, **dict(self.train)})

    def to_json(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


#: ``TrainConfig`` fields an experiment sets by their own names (``ExperimentConfig.train``
#: refuses them), each with where it is set: the context size, the steps, the device, the
#: selection rule, the seed and the progress bar.
OWN_TRAIN_FIELDS: dict[str, str] = {
    "n_context": "--n-context or --set n_context=...", "steps": "--steps or --set steps=...",
    "device": "--device or --set device=...", "select_on": "--select or --set select_on=...",
    "seed": "the run's seed, one of --seeds", "progress": "the runner (progress bars)"}


def _check_train(pairs: Any) -> tuple[tuple[str, Any], ...]:
    """``ExperimentConfig.train`` as sorted ``((field, value), ...)``: every field a
    ``TrainConfig`` field not in ``OWN_TRAIN_FIELDS``, every value of its default's kind
    (``_check_override_value``); ``ArgumentError`` naming what is wrong otherwise."""
    if isinstance(pairs, str | bytes) or not isinstance(pairs, tuple | list) or not all(
            isinstance(p, tuple | list) and len(p) == 2 and isinstance(p[0], str)
            for p in pairs):
        raise ArgumentError(f"train must be a tuple of (field, value) pairs; got {pairs!r}")
    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    out = {}
    for name, value in pairs:
        if name in OWN_TRAIN_FIELDS:
            raise ArgumentError(f"train field {name!r} is the experiment's own; set it with "
                                f"{OWN_TRAIN_FIELDS[name]}")
        if name not in defaults:
            raise ArgumentError(f"TrainConfig has no field {name!r}; its fields are "
                                f"{sorted(set(defaults) - set(OWN_TRAIN_FIELDS))}")
        value = tuple(value) if isinstance(value, list) else value
        _check_override_value(f"train.{name}", value, defaults[name])
        out[name] = value
    return tuple(sorted(out.items()))


def _check_overrides(overrides: Any, methods: tuple[str, ...]) -> None:
    """Check ``ExperimentConfig.overrides``, ``((method, ((field, value), ...)), ...)``: every
    method is registered and run by the experiment (an override of a method that does not run
    would be silently ignored), every field is one of the method's model fields, and every value
    is of its default's kind (``_check_override_value``). Raises ``KeyError`` for an unknown
    method, ``ValueError`` (``ArgumentError``) for everything else."""
    def pairs(what: str, value: Any) -> tuple:
        if isinstance(value, str | bytes) or not isinstance(value, tuple | list):
            raise ArgumentError(f"{what} must be a tuple of (name, value) pairs; got {value!r}")
        if not all(isinstance(p, tuple | list) and len(p) == 2 and isinstance(p[0], str)
                   for p in value):
            raise ArgumentError(f"{what} must be a tuple of (name, value) pairs; got {value!r}")
        return tuple(value)

    for method, fields in pairs("overrides", overrides):
        if method not in MODEL_REGISTRY:
            raise UnknownNameError(f"override for unknown method {method!r}; allowed: "
                                   f"{sorted(MODEL_REGISTRY)}")
        if method not in methods:
            raise ArgumentError(f"overrides name method {method!r}, which this experiment does "
                                f"not run (methods: {list(methods)}); add it to methods or drop "
                                "its override (it would be silently ignored)")
        known = model_fields(method)
        fields = pairs(f"overrides of {method!r}", fields)
        bad = [f for f, _ in fields if f not in known]
        if bad:
            raise ValueError(f"{method} has no field(s) {bad}; its fields are "
                             f"{sorted(known)}")
        for f, value in fields:
            _check_override_value(f"{method}.{f}", value, known[f])


def _check_override_value(name: str, value: Any, default: Any) -> None:
    """Refuse a model-field override ``value`` that is not of its ``default``'s kind: a bool for
    a bool field, an int for an int field, a finite number for a float field, a sequence of
    positive ints for a widths field (e.g. ``hidden``), a string for a string field; a field
    whose default is None (or that has none) takes None, a bool, a finite number, a string or a
    sequence of numbers. ``--override imaml.hidden=abc`` arrives as the string ``'abc'``."""
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "a bool"
    elif is_int(default):
        ok, kind = is_int(value), "an int"
    elif is_num(default):
        ok, kind = is_num(value), "a finite number"
    elif isinstance(default, str):
        ok, kind = isinstance(value, str), "a string"
    elif isinstance(default, tuple | list):
        widths(f"override {name} (default {default!r})", value)
        return
    else:
        ok = (value is None or isinstance(value, bool | str) or is_num(value)
              or (isinstance(value, tuple | list) and all(is_num(v) for v in value)))
        kind = "None, a bool, a finite number, a string or a sequence of numbers"
    if not ok:
        raise ArgumentError(f"override {name} must be {kind}, like its default {default!r}; "
                            f"got {value!r}")
