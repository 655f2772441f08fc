"""Context-aware datasets: transitions ``(s, a, s')`` grouped by the environment they came from.

IIDA never sees the environment parameters ``e``; it sees *context points*: other transitions of
the same environment. ``ContextDataset`` stores the transitions of many environments, and its
sampler returns, for every query transition, ``N`` context transitions of the same environment.

Shapes (``M`` transitions, ``E`` environments, ``ds`` state dim, ``da`` action dim):

* ``states``, ``next_states``: ``(M, ds)`` float32, in the task's physical units;
* ``actions``: ``(M, da)`` float32;
* ``env_ids``: ``(M,)`` int64 in ``[0, E)``;
* ``params``: ``(E, dp)`` float64 true parameters (for analysis and Explicit ID only), or None;
* ``status`` (single-step data only, stored in ``meta["status"]``): ``(M,)`` end status of every
  transition, one of ``iida_lite.envs.task.STATUS_*`` (0 at rest, 1 never stopped within the
  cap, 2 off the table, 3 start overlap); ``None`` for data without end statuses (the bodies).

A context point is the concatenation ``[s, a, s']`` of width ``2 * ds + da``.

A dataset's arrays are read-only views (a value written into one later would surface far from
its cause); a cached file records its recipe and is loaded only for that recipe
(``ContextDataset.load``, ``load_or_build``).
"""

from __future__ import annotations

import json
import warnings
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from iida_lite.checks import is_int, positive_int
from iida_lite.checks import seed as check_seed
from iida_lite.io import atomic_path, check_writable, digest, json_default

FORMAT_VERSION = 2
#: ``meta`` entries with one value per transition (kept aligned by ``subset_envs``).
PER_TRANSITION_META: tuple[str, ...] = ("status", "duration_s")
#: Environments with more transitions than this draw contexts by rejection (``_distinct_draws``).
LARGE_ENV = 4096


@dataclass(frozen=True)
class ContextSampling:
    """How the context points of a query are drawn from its environment (one value, passed as
    one argument through sampling, evaluation and training).

    Attributes:
        exclude_query: never put the query itself in its own context (the default: its target
            ``s'`` would leak into the context). The original code could.
        replace: draw with replacement (the original code's sampler); the default draws
            without replacement.
    """

    exclude_query: bool = True
    replace: bool = False

    def __post_init__(self) -> None:
        for name in ("exclude_query", "replace"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"ContextSampling.{name} must be True or False; got "
                                 f"{getattr(self, name)!r}")

    @classmethod
    def original(cls) -> ContextSampling:
        """The original code's sampler: with replacement, the query allowed in its context."""
        return cls(exclude_query=False, replace=True)


DEFAULT_SAMPLING = ContextSampling()
"""Without replacement, the query excluded."""


@dataclass(frozen=True)
class ContextBatch:
    """A batch of query transitions, each with ``N`` context points from its own environment.

    Attributes (torch tensors on one device; ``B`` queries, ``N`` context points):
        s: ``(B, ds)`` query states.
        a: ``(B, da)`` query actions.
        s_next: ``(B, ds)`` query next states (the targets).
        context: ``(B, N, 2*ds + da)`` context points ``[s_i, a_i, s'_i]``; ``N`` may be 0.
        env_ids: ``(B,)`` environment of each query.
        params: ``(B, dp)`` true parameters of each query's environment, or None.
    """

    s: torch.Tensor
    a: torch.Tensor
    s_next: torch.Tensor
    context: torch.Tensor
    env_ids: torch.Tensor
    params: torch.Tensor | None = None

    @property
    def n_context(self) -> int:
        return int(self.context.shape[1])

    def __len__(self) -> int:
        return int(self.s.shape[0])


def _as_2d(name: str, arr: Any, dtype: Any) -> np.ndarray:
    out = np.asarray(arr, dtype=dtype)
    if out.ndim == 1:
        out = out[:, None]
    if out.ndim != 2:
        raise ValueError(f"{name} must have shape (M, d); got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        rows = np.flatnonzero(~np.all(np.isfinite(out), axis=1))
        raise ValueError(f"{name} contains NaN or inf in {rows.size} row(s), first rows "
                         f"{rows[:5].tolist()}")
    return out


def _check_widths(states: np.ndarray, actions: np.ndarray, next_states: np.ndarray) -> None:
    """``states``, ``next_states`` ``(M, ds)`` and ``actions`` ``(M, da)`` with ``ds, da >= 1``;
    ``ValueError`` naming the array otherwise."""
    for name, arr in (("states", states), ("actions", actions), ("next_states", next_states)):
        if arr.ndim != 2:
            raise ValueError(f"{name} must have shape (M, d); got shape {arr.shape}")
        if arr.shape[1] < 1:
            raise ValueError(f"{name} must have at least one column (state_dim and action_dim "
                             f"are >= 1); got shape {arr.shape}")
    if next_states.shape[1] != states.shape[1]:
        raise ValueError(f"next_states width {next_states.shape[1]} != states width "
                         f"{states.shape[1]}")


def _read_only(arr: np.ndarray) -> np.ndarray:
    """A read-only view of ``arr`` (``arr`` itself when it is read-only already)."""
    if not arr.flags.writeable:
        return arr
    view = arr.view()
    view.flags.writeable = False
    return view


def check_status(raw: Any, n_transitions: int) -> np.ndarray:
    """End statuses as ``(M,)`` int8, after checking that there is one per transition and that
    each is a known code (``iida_lite.envs.task.STATUS_NAMES``); ``ValueError`` naming the
    first bad entries and the allowed codes otherwise (a code outside them would vanish from
    ``status_counts``)."""
    from iida_lite.envs.task import STATUS_NAMES  # envs sits above data: no cycle

    arr = np.asarray(raw)
    if arr.ndim != 1 or arr.shape[0] != n_transitions:
        raise ValueError(f"status (meta['status']) has shape {arr.shape} but the dataset has "
                         f"{n_transitions} transitions; it must have one per transition")
    if arr.size and not (np.issubdtype(arr.dtype, np.integer) or arr.dtype == bool):
        raise ValueError(f"status (meta['status']) must hold integer codes "
                         f"{dict(STATUS_NAMES)}; got dtype {arr.dtype}")
    known = np.isin(arr, list(STATUS_NAMES))
    if not np.all(known):
        bad = np.flatnonzero(~known)
        raise ValueError(f"status (meta['status']) holds unknown codes "
                         f"{sorted({int(v) for v in arr[bad]})[:5]} in {bad.size} of "
                         f"{n_transitions} transitions (first at {bad[:5].tolist()}); allowed: "
                         f"{dict(STATUS_NAMES)}")
    return _read_only(arr.astype(np.int8))


@dataclass(frozen=True, eq=False)
class ContextDataset:
    """Transitions of many environments; see the module docstring for shapes.

    Build one with ``ContextDataset.from_arrays`` (validates everything) or ``load``.
    ``meta`` carries ``family``, ``split``, ``seed``, ``state_names``, ``action_names`` and any
    build configuration.
    """

    states: np.ndarray
    actions: np.ndarray
    next_states: np.ndarray
    env_ids: np.ndarray
    params: np.ndarray | None = None
    param_names: tuple[str, ...] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Check the shapes (also of a dataset built directly, without ``from_arrays``) and
        keep read-only views of the arrays: a value written into a dataset later (a NaN, say)
        would surface far from its cause, as a diverging training run. The caller's own arrays
        stay writeable; nothing is copied."""
        arrays = {"states": self.states, "actions": self.actions,
                  "next_states": self.next_states, "env_ids": self.env_ids}
        if self.params is not None:
            arrays["params"] = self.params
        for name, arr in arrays.items():
            if not isinstance(arr, np.ndarray):
                raise TypeError(f"ContextDataset.{name} must be a numpy array; got "
                                f"{type(arr).__name__} (ContextDataset.from_arrays converts "
                                "and checks lists)")
        _check_widths(self.states, self.actions, self.next_states)
        m = self.states.shape[0]
        if self.env_ids.ndim != 1 or not np.issubdtype(self.env_ids.dtype, np.integer):
            raise ValueError(f"env_ids must be a 1-D integer array; got dtype "
                             f"{self.env_ids.dtype}, shape {self.env_ids.shape}")
        for name in ("actions", "next_states", "env_ids"):
            if arrays[name].shape[0] != m:
                raise ValueError(f"{name} has {arrays[name].shape[0]} rows but states has {m}; "
                                 "every array needs one row per transition")
        if m == 0:
            raise ValueError("a ContextDataset needs at least one transition; got 0 rows")
        if self.env_ids.min() < 0:
            raise ValueError(f"env_ids must be >= 0 (dense labels 0..E-1; from_arrays "
                             f"relabels any labels); got {int(self.env_ids.min())}")
        for name, arr in arrays.items():
            object.__setattr__(self, name, _read_only(arr))

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickling (a dataset sent to a worker process) keeps the arrays read-only, as
        ``__post_init__`` made them: pickle restores numpy arrays writeable."""
        self.__dict__.update(state)
        for name in ("states", "actions", "next_states", "env_ids", "params"):
            if isinstance(self.__dict__.get(name), np.ndarray):
                self.__dict__[name] = _read_only(self.__dict__[name])

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        states: Any,
        actions: Any,
        next_states: Any,
        env_ids: Any,
        params: Any = None,
        param_names: Any = None,
        **meta: Any,
    ) -> ContextDataset:
        """Validate arrays and build a dataset.

        Args:
            states, next_states: ``(M, ds)``.
            actions: ``(M, da)``.
            env_ids: ``(M,)`` integer labels (any values; relabelled to ``0..E-1`` in order of
                first appearance after sorting).
            params: per environment ``(E, dp)`` (row k belongs to the k-th sorted label) or per
                transition ``(M, dp)`` (must be constant within an environment); optional.
            param_names: ``dp`` names, required when ``params`` is given.
            **meta: stored with the dataset (``family``, ``split``, ``seed``, ...).
        """
        s = _as_2d("states", states, np.float32)
        a = _as_2d("actions", actions, np.float32)
        s2 = _as_2d("next_states", next_states, np.float32)
        ids = np.asarray(env_ids)
        if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"env_ids must be a 1-D integer array; got dtype {ids.dtype}, "
                             f"shape {ids.shape}")
        m = s.shape[0]
        for name, arr in (("actions", a), ("next_states", s2), ("env_ids", ids)):
            if arr.shape[0] != m:
                raise ValueError(f"{name} has {arr.shape[0]} rows but states has {m}; every "
                                 "array needs one row per transition")
        if m == 0:
            raise ValueError("a ContextDataset needs at least one transition; got 0 rows")
        _check_widths(s, a, s2)
        if meta.get("status") is not None:
            check_status(meta["status"], m)
        labels, dense = np.unique(ids, return_inverse=True)
        p = None
        names = None
        if params is not None:
            p = _as_2d("params", params, np.float64)
            if p.shape[0] == m and m != labels.size:
                per_env = np.zeros((labels.size, p.shape[1]))
                per_env[dense] = p
                if not np.allclose(per_env[dense], p):
                    raise ValueError("per-transition params differ within an environment")
                p = per_env
            if p.shape[0] != labels.size:
                raise ValueError(f"params must have one row per environment ({labels.size}) or "
                                 f"per transition ({m}); got {p.shape[0]} rows")
            if param_names is None or len(param_names) != p.shape[1]:
                raise ValueError(f"param_names must name the {p.shape[1]} parameter columns; "
                                 f"got {param_names}")
            names = tuple(str(n) for n in param_names)
        elif param_names is not None:
            names = tuple(str(n) for n in param_names)
        return cls(s, a, s2, dense.astype(np.int64), p, names, dict(meta))

    # ------------------------------------------------------------------ basic facts
    @property
    def n_transitions(self) -> int:
        return int(self.states.shape[0])

    @property
    def n_envs(self) -> int:
        return int(self.env_ids.max()) + 1

    @property
    def state_dim(self) -> int:
        return int(self.states.shape[1])

    @property
    def action_dim(self) -> int:
        return int(self.actions.shape[1])

    @property
    def context_dim(self) -> int:
        """Width of one context point ``[s, a, s']``."""
        return 2 * self.state_dim + self.action_dim

    def __len__(self) -> int:
        return self.n_transitions

    def __repr__(self) -> str:
        fam = self.meta.get("family", "?")
        split = self.meta.get("split", "?")
        # short enough for one line of a notebook column (param_names lists the parameters)
        return (f"ContextDataset({fam}/{split}: {self.n_envs} envs, {self.n_transitions} "
                f"transitions, state_dim={self.state_dim}, action_dim={self.action_dim}, "
                f"{len(self.param_names or ())} params)")

    def content_hash(self) -> str:
        """SHA-256 of the data (states, actions, next states, environment ids, parameters and
        their names; not ``meta``), computed once: equal hashes mean equal transitions, so the
        model cache never confuses two datasets."""
        if "content_hash" not in self._cache:
            names = json.dumps(list(self.param_names) if self.param_names else None)
            params = self.params if self.params is not None else np.zeros(0)
            self._cache["content_hash"] = digest(self.states, self.actions, self.next_states,
                                                 self.env_ids, params, names)
        return self._cache["content_hash"]

    @property
    def recipe(self) -> dict[str, Any]:
        """What made this dataset, as plain values (``meta["recipe"]``, set by the builders:
        ``DatasetConfig.recipe``, ``MultiStepConfig.recipe``, ``robot.dataset``), or
        ``{"content": content_hash()}`` for data with no recorded recipe (built from arrays,
        or a subset). Shipped checkpoints are found by the recipes of their data."""
        recipe = self.meta.get("recipe")
        return dict(recipe) if isinstance(recipe, dict) else {"content": self.content_hash()}

    def with_recipe(self, recipe: dict[str, Any]) -> ContextDataset:
        """The same data with ``recipe`` recorded as what made it (``recipe``); the arrays are
        shared, not copied."""
        if not isinstance(recipe, dict) or not recipe:
            raise ValueError(f"a recipe is a non-empty dict of plain values; got {recipe!r}")
        out = ContextDataset(self.states, self.actions, self.next_states, self.env_ids,
                             self.params, self.param_names, {**self.meta, "recipe": recipe})
        out._cache.update(self._cache)
        return out

    @property
    def status(self) -> np.ndarray | None:
        """End status of every transition, ``(M,)`` int8 (``envs.task.STATUS_*``), or None when
        the data records none (multi-step bodies, whose transitions have no end)."""
        raw = self.meta.get("status")
        if raw is None:
            return None
        if "status" not in self._cache:
            self._cache["status"] = check_status(raw, self.n_transitions)
        return self._cache["status"]

    def at_rest(self) -> np.ndarray:
        """``(M,)`` bool: transitions whose object came to rest (``STATUS_OK``). Data without
        statuses (``status is None``) raises ``ValueError``: "at rest" means nothing there."""
        if self.status is None:
            raise ValueError(f"{self!r} records no end statuses (only single-step simulation "
                             "data does); at-rest subsets exist only for those")
        return self.status == 0

    def status_counts(self) -> dict[str, int] | None:
        """``{status name: count}`` over every status name (zeros included), or None when the
        data records no statuses."""
        if self.status is None:
            return None
        from iida_lite.envs.task import STATUS_NAMES  # envs sits above data: no cycle
        return {name: int(np.sum(self.status == code)) for code, name in STATUS_NAMES.items()}

    def env_counts(self) -> np.ndarray:
        """Transitions per environment, shape ``(E,)``."""
        return np.bincount(self.env_ids, minlength=self.n_envs)

    def points(self) -> np.ndarray:
        """All transitions as context points ``[s, a, s']``, shape ``(M, 2*ds + da)``."""
        return np.concatenate([self.states, self.actions, self.next_states], axis=1)

    def subset_envs(self, envs: Any) -> ContextDataset:
        """The dataset restricted to some environments (relabelled ``0..k-1`` in given order)."""
        envs = np.asarray(envs)
        if envs.ndim != 1 or envs.size == 0 or not np.issubdtype(envs.dtype, np.integer):
            raise ValueError(f"envs must be a non-empty 1-D list of environment ids in "
                             f"[0, {self.n_envs}); got {envs.tolist()}")
        envs = envs.astype(np.int64)
        if envs.min() < 0 or envs.max() >= self.n_envs:
            raise ValueError(f"environment ids must lie in [0, {self.n_envs}); got {envs}")
        if np.unique(envs).size != envs.size:
            raise ValueError(f"envs lists an environment twice ({envs.tolist()}); each may "
                             "appear once")
        remap = np.full(self.n_envs, -1)
        remap[envs] = np.arange(envs.size)
        keep = remap[self.env_ids] >= 0
        p = None if self.params is None else self.params[envs]
        meta = dict(self.meta)
        meta.pop("recipe", None)  # a subset is not what its parent's recipe made
        for key in PER_TRANSITION_META:  # per-transition lists follow their transitions
            if meta.get(key) is not None:
                meta[key] = np.asarray(meta[key])[keep].tolist()
        return ContextDataset(self.states[keep], self.actions[keep], self.next_states[keep],
                              remap[self.env_ids[keep]], p, self.param_names, meta)

    # ------------------------------------------------------------------ sampling
    def _index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(order, offsets, counts): transitions sorted by env, start and size of each env."""
        if "index" not in self._cache:
            order = np.argsort(self.env_ids, kind="stable")
            counts = self.env_counts()
            offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
            pos = np.empty(self.n_transitions, dtype=np.int64)
            pos[order] = np.arange(self.n_transitions) - offsets[self.env_ids[order]]
            self._cache["index"] = (order, offsets, counts, pos)
        return self._cache["index"][:3]

    def _tensors(self, device: str | torch.device) -> dict[str, torch.Tensor]:
        """The arrays as tensors on ``device``, made once. On the CPU they share the (read-only)
        arrays' memory; nothing writes into them (every batch indexes them into new tensors),
        so torch's warning about non-writable arrays is silenced here, and only here."""
        key = f"tensors:{device}"
        if key not in self._cache:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
                t = {
                    "s": torch.as_tensor(self.states, device=device),
                    "a": torch.as_tensor(self.actions, device=device),
                    "s_next": torch.as_tensor(self.next_states, device=device),
                    "points": torch.as_tensor(self.points(), device=device),
                    "env_ids": torch.as_tensor(self.env_ids, device=device),
                }
                if self.params is not None:
                    t["params"] = torch.as_tensor(self.params, dtype=torch.float32,
                                                  device=device)
            self._cache[key] = t
        return self._cache[key]

    def context_indices(
        self,
        query: np.ndarray,
        n_context: int,
        rng: np.random.Generator,
        sampling: ContextSampling = DEFAULT_SAMPLING,
        ordered: bool = True,
    ) -> np.ndarray:
        """Indices of ``n_context`` context transitions for every query, shape ``(B, N)``.

        Context points come from the query's own environment. By default they are drawn without
        replacement and the query itself is excluded (so the target never leaks into the
        context); ``sampling=ContextSampling.original()`` reproduces the original code's sampler.

        Without replacement, the default draw gives every member of the environment a random key
        and keeps the ``N`` smallest: ``O(B * M)`` work for ``M`` transitions per environment.
        Above ``LARGE_ENV`` transitions (only the paper-scale multi-step sets: 5 000 to 80 000
        per environment) and for ``4 N <= M``, repeated draws are redrawn instead
        (``_distinct_draws``, ``O(B * N)``): the same distribution, a different random stream,
        so every smaller data set (CPU scale: at most 4 000) keeps its exact old samples.

        ``ordered=False`` (for order-invariant encoders only) skips the last step of a draw
        without replacement, the random permutation of each row: every row holds the same set
        of points as with ``ordered=True`` and the generator advances exactly as far (its random
        keys are still drawn), so later draws are unchanged too; only the order within a row
        differs. Saves an ``O(B N log N)`` sort per batch.

        Raises ``ValueError`` when an environment has too few transitions.
        """
        query = self._check_query(query)
        n_context = self._check_n_context(n_context)
        _check_rng(rng)
        _check_sampling(sampling)
        exclude_query, replace = sampling.exclude_query, sampling.replace
        order, offsets, counts = self._index()
        pos_in_env = self._cache["index"][3]
        env = self.env_ids[query]
        avail = counts[env] - (1 if exclude_query else 0)
        if n_context < 0:
            raise ValueError(f"n_context must be >= 0, got {n_context}")
        if n_context == 0:
            return np.zeros((query.size, 0), dtype=np.int64)
        if not replace and np.any(avail < n_context):
            worst = int(env[np.argmin(avail)])
            raise ValueError(f"environment {worst} has {int(counts[worst])} transitions; cannot "
                             f"draw {n_context} context points without replacement"
                             f"{' excluding the query' if exclude_query else ''}. Use fewer "
                             "context points or ContextSampling(replace=True)")
        if replace:
            if np.any(avail < 1):
                raise ValueError("an environment has no transition other than the query")
            local = (rng.random((query.size, n_context)) * avail[:, None]).astype(np.int64)
            if exclude_query:
                local += local >= pos_in_env[query][:, None]
        elif int(counts[env].max()) > LARGE_ENV and 4 * n_context <= int(avail.min()):
            local = _distinct_draws(avail, n_context, rng, ordered)
            if exclude_query:
                local += local >= pos_in_env[query][:, None]
        else:
            width = int(counts[env].max())
            keys = rng.random((query.size, width))
            keys[np.arange(width)[None, :] >= counts[env][:, None]] = np.inf
            if exclude_query:
                keys[np.arange(query.size), pos_in_env[query]] = np.inf
            local = np.argpartition(keys, n_context - 1, axis=1)[:, :n_context]
            # argpartition leaves the first N in arbitrary but deterministic order: shuffle them
            # by their keys so the LSTM sees a random order
            if ordered:
                local = np.take_along_axis(
                    local, np.argsort(np.take_along_axis(keys, local, 1), 1), 1)
        return order[offsets[env][:, None] + local]

    def _check_query(self, query: Any) -> np.ndarray:
        """Query indices as int64; refuses non-integers and indices outside ``[0, M)`` (a
        negative index would silently wrap to the last transitions)."""
        q = np.asarray(query)
        if q.size and not np.issubdtype(q.dtype, np.integer):
            raise ValueError(f"query indices must be integers; got dtype {q.dtype}")
        q = q.astype(np.int64).reshape(-1)
        if q.size and (q.min() < 0 or q.max() >= self.n_transitions):
            bad = q[(q < 0) | (q >= self.n_transitions)]
            raise ValueError(f"query indices must lie in [0, {self.n_transitions}); got "
                             f"{bad[:5].tolist()}")
        return q

    @staticmethod
    def _check_n_context(n_context: Any) -> int:
        if not is_int(n_context) or n_context < 0:
            raise ValueError(f"n_context must be an int >= 0 (context points per query); got "
                             f"{n_context!r}")
        return int(n_context)

    def make_batch(
        self,
        query: np.ndarray,
        n_context: int,
        rng: np.random.Generator,
        device: str | torch.device = "cpu",
        sampling: ContextSampling = DEFAULT_SAMPLING,
        gather_context: bool = True,
    ) -> ContextBatch:
        """The ``ContextBatch`` of the given query indices with ``n_context`` points each.

        ``gather_context=False`` (models that never read the context, in training) still draws
        the context indices -- the generator advances exactly as with the points, so the next
        batches are the same -- but gathers no points: ``context`` is ``(B, 0, c)``; it also
        skips the order within each row (``ordered=False``), which nobody reads."""
        query = self._check_query(query)
        ctx = self.context_indices(query, n_context, rng, sampling, ordered=gather_context)
        t = self._tensors(device)
        q = torch.as_tensor(query, device=device)
        if gather_context:
            context = gather_rows(t["points"], torch.as_tensor(ctx, device=device))
        else:
            context = t["points"].new_zeros((query.size, 0, self.context_dim))
        return ContextBatch(
            s=t["s"][q],
            a=t["a"][q],
            s_next=t["s_next"][q],
            context=context,
            env_ids=t["env_ids"][q],
            params=t["params"][t["env_ids"][q]] if "params" in t else None,
        )

    def sample_batch(
        self,
        batch_size: int,
        n_context: int | tuple[int, int],
        rng: np.random.Generator,
        device: str | torch.device = "cpu",
        sampling: ContextSampling = DEFAULT_SAMPLING,
        gather_context: bool = True,
    ) -> ContextBatch:
        """A random batch of queries (uniform over transitions), each with its context.

        ``n_context`` is an int, or a ``(low, high)`` pair from which one ``N`` is drawn
        uniformly (inclusive) for the whole batch: variable-N training. ``gather_context`` as
        in ``make_batch``.
        """
        batch_size = positive_int("batch_size", batch_size)
        _check_rng(rng)
        _check_sampling(sampling)
        n = draw_n_context(n_context, rng)
        query = rng.integers(0, self.n_transitions, size=batch_size)
        return self.make_batch(query, n, rng, device, sampling, gather_context)

    def iter_batches(
        self,
        batch_size: int,
        n_context: int,
        seed: int = 0,
        device: str | torch.device = "cpu",
        sampling: ContextSampling = DEFAULT_SAMPLING,
    ) -> Iterator[ContextBatch]:
        """One full pass over every transition as a query, in order, with fresh contexts drawn
        from a generator seeded by ``seed`` (evaluation: reproducible under the seed)."""
        t = self._tensors(device)
        for query, ctx in self.iter_index_batches(batch_size, n_context, seed, sampling):
            q = torch.as_tensor(query, device=device)
            c = torch.as_tensor(ctx, device=device)
            yield ContextBatch(s=t["s"][q], a=t["a"][q], s_next=t["s_next"][q],
                               context=gather_rows(t["points"], c), env_ids=t["env_ids"][q],
                               params=t["params"][t["env_ids"][q]] if "params" in t else None)

    def iter_index_batches(
        self,
        batch_size: int,
        n_context: int,
        seed: int = 0,
        sampling: ContextSampling = DEFAULT_SAMPLING,
        ordered: bool = True,
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """The indices behind ``iter_batches``: ``(query (B,), context (B, N))`` per batch, the
        same draws from the same generator (``ordered=False``: the same sets, see
        ``context_indices``). Evaluation's fast path gathers precomputed per-point features
        with them instead of the raw points."""
        batch_size = positive_int("batch_size", batch_size)
        _check_sampling(sampling)
        # a seed, never None: evaluation must draw the same contexts every time
        rng = np.random.default_rng(check_seed("seed", seed))
        for start in range(0, self.n_transitions, batch_size):
            query = np.arange(start, min(start + batch_size, self.n_transitions))
            yield query, self.context_indices(query, n_context, rng, sampling, ordered)

    def env_context(self, env: int, n_context: int, n_sets: int,
                    rng: np.random.Generator) -> np.ndarray:
        """``n_sets`` random context sets of one environment, shape ``(n_sets, N, 2*ds+da)``,
        each drawn without replacement (for latent analyses)."""
        if not 0 <= env < self.n_envs:
            raise ValueError(f"env must lie in [0, {self.n_envs}); got {env}")
        members = np.flatnonzero(self.env_ids == env)
        if n_context > members.size:
            raise ValueError(f"environment {env} has {members.size} transitions; asked for "
                             f"{n_context} context points")
        pts = self.points()
        idx = np.stack([rng.permutation(members)[:n_context] for _ in range(n_sets)])
        return pts[idx]

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` (atomically: a crash never leaves a half-written file)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        header = {
            "format_version": FORMAT_VERSION,
            "param_names": list(self.param_names) if self.param_names else None,
            "meta": self.meta,
        }
        arrays = {"states": self.states, "actions": self.actions,
                  "next_states": self.next_states, "env_ids": self.env_ids}
        if self.params is not None:
            arrays["params"] = self.params
        text = json.dumps(header, default=json_default)
        check = digest(text, *(arrays[k] for k in sorted(arrays)))
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, header=np.array(text), digest=np.array(check), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path, recipe: dict[str, Any] | None = None,
             identity: dict[str, Any] | None = None) -> ContextDataset:
        """Read a file written by ``save``; refuses other versions and damaged files.

        ``recipe`` (what the caller asked for: ``DatasetConfig.recipe(split)``...): the file
        must record this recipe (``meta["recipe"]``), else ``DatasetMismatchError`` names
        what the file holds and what was asked -- a file of another split, seed or task saved
        under the requested name is never taken for it. A file written before datasets
        recorded their recipe is checked on the ``meta`` entries of ``identity`` instead
        (``family``, ``split``, ``seed``, ``config``: recorded by every builder) and returned
        with ``recipe`` recorded.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no dataset file at {path}")
        rebuild = ("Delete it and rebuild the dataset (build_datasets / build_multistep "
                   "simulate it again).")
        try:
            with np.load(path, allow_pickle=False) as f:
                if not isinstance(f, np.lib.npyio.NpzFile):
                    raise ValueError("it holds a single array, not an npz archive")
                text = str(f["header"])
                header = json.loads(text)
                stored = str(f["digest"]) if "digest" in f.files else None
                arrays = {k: f[k] for k in f.files if k not in ("header", "digest")}
        except (zipfile.BadZipFile, EOFError, OSError, KeyError, ValueError, TypeError) as err:
            raise ValueError(f"{path} is not a readable iida-lite dataset (truncated, damaged "
                             f"or not written by ContextDataset.save: {err}). {rebuild}") from err
        if not isinstance(header, dict) or not isinstance(header.get("meta"), dict) or (
                "param_names" not in header):
            raise ValueError(f"{path} has no dataset header (meta, param_names). {rebuild}")
        version = header.get("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(f"{path} has dataset format version {version}; this iida-lite "
                             f"reads version {FORMAT_VERSION}. {rebuild}")
        missing = {"states", "actions", "next_states", "env_ids"} - set(arrays)
        if missing:
            raise ValueError(f"{path} lacks arrays {sorted(missing)}. {rebuild}")
        if stored != digest(text, *(arrays[k] for k in sorted(arrays))):
            raise ValueError(f"{path} does not match its content digest: the file was changed "
                             f"or damaged after it was written. {rebuild}")
        meta = header["meta"]
        if recipe is not None:
            _check_identity(path, meta, recipe, identity)
        data = cls.from_arrays(arrays["states"], arrays["actions"], arrays["next_states"],
                               arrays["env_ids"], arrays.get("params"), header["param_names"],
                               **meta)
        return data if recipe is None else data.with_recipe(recipe)


class DatasetMismatchError(ValueError):
    """A dataset file that is readable but not the dataset that was asked for (another split,
    seed, task or recipe saved under the requested name)."""


def _as_stored(obj: Any) -> Any:
    """``obj`` as a dataset file's header stores it (``save``: JSON through ``json_default``;
    tuples as lists, numpy scalars as numbers): how a recipe compares with the one a file
    recorded."""
    return json.loads(json.dumps(obj, default=json_default))


def _describe_meta(meta: dict[str, Any]) -> str:
    """A dataset's family, split and seed in a few words, for messages."""
    recipe = meta.get("recipe") if isinstance(meta.get("recipe"), dict) else {}
    fam = meta.get("family", recipe.get("task", recipe.get("body", "?")))
    return (f"{fam}/{meta.get('split', recipe.get('split', '?'))} (seed "
            f"{meta.get('seed', recipe.get('seed', '?'))})")


def _check_identity(path: Path, meta: dict[str, Any], recipe: dict[str, Any],
                    identity: dict[str, Any] | None) -> None:
    """``DatasetMismatchError`` unless the file's ``meta`` is the dataset of ``recipe``: its
    recorded recipe equals it, or (a file without one) its ``identity`` entries equal those
    asked for; a file with neither is refused too (it cannot show what it is)."""
    want = _as_stored(recipe)
    stored = meta.get("recipe")
    if stored is not None:
        if stored == want:
            return
        diff = sorted(k for k in set(want) | set(stored if isinstance(stored, dict) else {})
                      if not isinstance(stored, dict) or stored.get(k) != want.get(k))
        got = {k: stored.get(k) for k in diff} if isinstance(stored, dict) else stored
        raise DatasetMismatchError(
            f"{path} holds {_describe_meta(meta)}, not the dataset asked for "
            f"({_describe_meta({'recipe': want})}): its recipe differs in {diff} (file: {got}; "
            f"asked: { {k: want.get(k) for k in diff} })")
    if not identity:
        raise DatasetMismatchError(f"{path} records no recipe, so it cannot show that it is "
                                   f"the dataset asked for ({_describe_meta({'recipe': want})})")
    want_id = _as_stored(identity)
    diff = sorted(k for k in want_id if meta.get(k) != want_id[k])
    if diff:
        raise DatasetMismatchError(
            f"{path} holds {_describe_meta(meta)}, not the dataset asked for "
            f"({_describe_meta({**want_id, 'recipe': want})}): its {diff} differ (file: "
            f"{ {k: meta.get(k) for k in diff} }; asked: { {k: want_id[k] for k in diff} })")


def _check_rng(rng: Any) -> None:
    """``TypeError`` naming ``rng`` unless it is a ``numpy.random.Generator``."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)); "
                        f"got {rng!r}")


def _check_sampling(sampling: Any) -> None:
    """``TypeError`` naming ``sampling`` unless it is a ``ContextSampling``."""
    if not isinstance(sampling, ContextSampling):
        raise TypeError(f"sampling must be a ContextSampling (e.g. ContextSampling() or "
                        f"ContextSampling.original()); got {sampling!r}")


def gather_rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` for a row table ``(M, ...)`` and an index tensor of any shape, through
    ``index_select`` on the flat index: the same tensor, but on a CPU 30x faster than advanced
    indexing for the ``(64, 128)`` context indices of a paper-scale body batch (measured: 0.4 ms
    against 13.7 ms; ``benchmarks/bench_step.py``)."""
    flat = table.index_select(0, index.reshape(-1))
    return flat.view(*index.shape, *table.shape[1:])


def load_or_build(path: Path, build: Callable[[], ContextDataset], cache: bool = True,
                  what: str = "dataset", recipe: dict[str, Any] | None = None,
                  identity: dict[str, Any] | None = None) -> ContextDataset:
    """The dataset cached at ``path``, or ``build()`` saved there.

    ``recipe`` (``DatasetConfig.recipe(split)``, ``MultiStepConfig.recipe(split)``): what the
    dataset is; the built dataset records it (``with_recipe``) in its file, and a cached file
    is used only when it is that dataset (``ContextDataset.load``'s ``recipe`` and
    ``identity`` check). A damaged, old or mismatched cache file (a validation split copied
    over the training split's name, say) is rebuilt with a warning. The cache folder is checked
    for writing *before* building, so an unwritable cache fails at once with nothing computed;
    a write that still fails afterwards (a full disk, say) warns and returns the built dataset.
    """
    path = Path(path)
    if cache and path.exists():
        try:
            return ContextDataset.load(path, recipe, identity)
        except ValueError as err:
            warnings.warn(f"rebuilding {what}: {err}", stacklevel=3)
    if cache:
        check_writable(path.parent, "dataset cache (IIDA_CACHE)")
    data = build()
    if recipe is not None:
        data = data.with_recipe(recipe)
    if cache:
        try:
            data.save(path)
        except OSError as err:
            warnings.warn(f"could not write {path} ({err}); the {what} is kept in memory only",
                          stacklevel=3)
    return data


def _distinct_draws(avail: np.ndarray, n: int, rng: np.random.Generator,
                    ordered: bool = True) -> np.ndarray:
    """Rows of ``n`` distinct integers, row ``i`` uniform without replacement from
    ``[0, avail[i])``, in random order; shape ``(len(avail), n)``. Needs ``n <= avail``.

    Every entry is drawn with replacement; then, round by round, each repeated value keeps one
    entry and the others are drawn again. The procedure treats all values alike, so the set of a
    row is uniform over the ``n``-subsets; a final random permutation makes the order uniform
    too. With ``4 n <= avail`` fewer than ``n / 8`` entries of a row repeat on average, so a few
    rounds suffice. ``ordered=False`` draws the permutation's keys (the generator advances the
    same) but leaves each row sorted: the same sets.
    """
    avail = np.asarray(avail, dtype=np.int64)
    out = (rng.random((avail.size, n)) * avail[:, None]).astype(np.int64)
    srt = np.empty_like(out)
    active = np.arange(avail.size)  # rows that may hold a repeat: only those are sorted again
    while active.size:
        sub = out[active]
        order = np.argsort(sub, axis=1)  # each row sorted alone: the same as sorting them all
        sub = np.take_along_axis(sub, order, 1)
        srt[active] = sub
        r, c = np.nonzero(sub[:, 1:] == sub[:, :-1])
        if r.size == 0:
            break
        rows, cols = active[r], order[r, c + 1]  # row-major, as over all rows
        out[rows, cols] = (rng.random(rows.size) * avail[rows]).astype(np.int64)
        active = np.unique(rows)
    keys = rng.random(out.shape)
    if not ordered:
        return srt
    return np.take_along_axis(out, np.argsort(keys, axis=1), 1)


def draw_n_context(n_context: int | tuple[int, int], rng: np.random.Generator) -> int:
    """An int ``N``; a ``(low, high)`` pair draws one uniformly from ``low..high``."""
    if isinstance(n_context, tuple | list):
        if len(n_context) != 2 or not all(is_int(v) for v in n_context) or not (
                0 <= n_context[0] <= n_context[1]):
            raise ValueError(f"an n_context range must be (low, high) ints with 0 <= low <= "
                             f"high; got {n_context!r}")
        return int(rng.integers(n_context[0], n_context[1] + 1))
    return ContextDataset._check_n_context(n_context)

