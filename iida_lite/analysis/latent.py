"""Analyses of the latent ``z``: does IIDA *identify* environments? (paper §V-C, §V-D, appendix).

The encoder ``g_phi`` is trained only to make predictions better, never to recover the hidden
parameters ``e``. These analyses ask whether it identifies environments anyway.

* ``collect_latents``      -- ``n_sets`` latents per environment from random context subsets.
* ``self_consistency``     -- the paper's *latent nearest neighbours*: how often is the nearest
  *other* latent one of the same environment? ``chance_level`` is the random baseline.
* ``context_size_sweep``   -- test MSE against the number of context points ``N``;
  ``train_test_grid`` trains at several ``N`` and tests each model at several ``N``.
* ``embed``                -- 2-D maps of the latents (t-SNE as the paper, or PCA).
* ``linear_probe``         -- ridge regression ``z -> e`` fitted on training environments, R^2
  per parameter on held-out ones (a new analysis; ``random_init_like`` gives its floor).
* ``plot_embedding``, ``plot_sweep``, ``plot_probe`` and ``latent_explorer`` draw them.

Shapes: ``E`` environments, ``S`` context sets per environment, ``n = E * S`` latents of width
``d = latent_dim``; ``dp`` true parameters.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from iida_lite.data.context import ContextDataset
from iida_lite.envs import get_task
from iida_lite.models.registry import make_model
from iida_lite.train.loop import evaluate

if TYPE_CHECKING:

    from iida_lite.models.dynamics import DynamicsModel

#: Context sizes of the sweeps (the paper's robot sweep used 2, 4, 8, 16).
DEFAULT_SIZES: tuple[int, ...] = (0, 1, 2, 4, 8, 16, 32)


# ---------------------------------------------------------------------- collecting latents
def collect_latents(model: DynamicsModel, dataset: ContextDataset, n_context: int,
                    n_sets: int = 20, envs: Sequence[int] | None = None, seed: int = 0,
                    batch_size: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """``n_sets`` latents per environment, each from a random context subset (paper §V-D.1).

    For every environment its transitions are subsampled ``n_sets`` times, ``n_context`` points
    each, without replacement within a set (``ContextDataset.env_context``), and every set is
    encoded by ``model.encode`` in eval mode without gradients.

    Args:
        model: an IIDA model (has ``encode`` and ``latent_dim``).
        dataset: transitions of the environments to encode.
        n_context: ``N`` points per set (0 gives the learned no-context vector).
        n_sets: ``S`` sets per environment (paper: 20).
        envs: environment ids to use (default: all ``E`` of ``dataset``), in that order.
        seed: seeds the subsampling: same seed, same latents.
        batch_size: sets encoded per forward pass.

    Returns:
        ``z``: ``(E * S, latent_dim)`` float array; ``labels``: ``(E * S,)`` environment ids,
        environment by environment (``S`` consecutive rows each).
    """
    if not hasattr(model, "encode") or not hasattr(model, "latent_dim"):
        raise TypeError(f"model {getattr(model, 'name', type(model).__name__)!r} has no context "
                        "encoder (encode / latent_dim); only IIDA models have a latent")
    if not isinstance(dataset, ContextDataset):
        raise TypeError(f"dataset must be a ContextDataset; got {type(dataset).__name__}")
    model.check_dataset(dataset)
    n_context, n_sets = int(n_context), int(n_sets)
    if n_context < 0:
        raise ValueError(f"n_context must be >= 0; got {n_context}")
    if n_sets < 1:
        raise ValueError(f"n_sets must be >= 1; got {n_sets}")
    envs = np.arange(dataset.n_envs) if envs is None else np.asarray(envs, dtype=np.int64)
    if envs.ndim != 1 or envs.size == 0:
        raise ValueError(f"envs must be a non-empty 1-D list of environment ids; got {envs}")
    if envs.min() < 0 or envs.max() >= dataset.n_envs:
        raise ValueError(f"envs must lie in [0, {dataset.n_envs}); got {envs.tolist()}")
    smallest = int(dataset.env_counts()[envs].min())
    if n_context > smallest:
        raise ValueError(f"n_context={n_context} is larger than the smallest chosen environment "
                         f"({smallest} transitions); use n_context <= {smallest}")
    rng = np.random.default_rng(seed)
    sets = np.concatenate([dataset.env_context(int(e), n_context, n_sets, rng) for e in envs])
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            ctx = torch.as_tensor(sets, dtype=torch.float32, device=model.device)
            z = torch.cat([model.encode(ctx[i:i + batch_size])
                           for i in range(0, len(ctx), batch_size)])
    finally:
        model.train(was_training)
    return z.double().cpu().numpy(), np.repeat(envs, n_sets)


def _check_latents(z: Any, labels: Any) -> tuple[np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=float)
    labels = np.asarray(labels)
    if z.ndim != 2:
        raise ValueError(f"z must have shape (n, latent_dim); got shape {z.shape}")
    if labels.ndim != 1:
        raise ValueError(f"labels must have shape (n,); got shape {labels.shape}")
    if labels.shape[0] != z.shape[0]:
        raise ValueError(f"mismatched lengths: z has {z.shape[0]} latents but labels has "
                         f"{labels.shape[0]} entries; give one label per latent")
    if z.shape[0] < 2:
        raise ValueError(f"need at least 2 latents (each needs a nearest *other* latent); got "
                         f"{z.shape[0]}")
    if not np.all(np.isfinite(z)):
        raise ValueError("z contains NaN or inf")
    return z, labels


# ---------------------------------------------------------------------- nearest neighbours
def neighbour_success(z: Any, labels: Any) -> np.ndarray:
    """Per latent: is its nearest *other* latent from the same environment? ``(n,)`` floats.

    Euclidean distances, the latent's distance to itself set to ``+inf``. A tie between several
    nearest latents (only happens for identical latents, e.g. ``N = 0``) counts the share of the
    tied ones from the same environment: the expected success of picking one at random.
    """
    from scipy.spatial.distance import cdist

    z, labels = _check_latents(z, labels)
    d = cdist(z, z)
    np.fill_diagonal(d, np.inf)
    nearest = d <= d.min(axis=1, keepdims=True)  # (n, n), usually one True per row
    same = labels[:, None] == labels[None, :]
    return (nearest & same).sum(axis=1) / nearest.sum(axis=1)


def self_consistency(z: Any, labels: Any, per_group: bool = False) -> float | dict[Any, float]:
    """The paper's self-consistency: success rate of the latent nearest neighbour (§V-D.1).

    Args:
        z: ``(n, latent_dim)`` latents (from ``collect_latents``).
        labels: ``(n,)`` environment of every latent.
        per_group: return ``{environment: success rate of its latents}`` instead.

    Returns:
        The overall success rate in ``[0, 1]`` (compare with ``chance_level(labels)``), or the
        per-environment rates.
    """
    success = neighbour_success(z, labels)
    if not per_group:
        return float(success.mean())
    labels = np.asarray(labels)
    return {lab.item() if hasattr(lab, "item") else lab: float(success[labels == lab].mean())
            for lab in np.unique(labels)}


def chance_level(labels: Any) -> float:
    """Expected self-consistency of a random "nearest" latent: ``sum_g n_g (n_g - 1) / n(n-1)``.

    For 10 environments x 20 latents: ``19 / 199 = 0.095`` (the paper's "0.1").
    """
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.size < 2:
        raise ValueError(f"labels must be 1-D with at least 2 entries; got shape {labels.shape}")
    _, counts = np.unique(labels, return_counts=True)
    n = labels.size
    return float((counts * (counts - 1)).sum() / (n * (n - 1)))


# ---------------------------------------------------------------------- context-size sweeps
class Sweep(dict):
    """``{model name: (len(sizes),) test MSE}``, plus the record of what was run.

    Attributes:
        sizes: the context sizes ``N`` that were evaluated (one value per size in each array).
        skipped: ``{N: reason}`` for requested sizes that the dataset cannot provide.
    """

    def __init__(self, curves: dict[str, np.ndarray], sizes: tuple[int, ...],
                 skipped: dict[int, str]) -> None:
        super().__init__(curves)
        self.sizes = sizes
        self.skipped = skipped


def possible_sizes(dataset: ContextDataset, sizes: Sequence[int]
                   ) -> tuple[tuple[int, ...], dict[int, str]]:
    """Split ``sizes`` into those every query can get (``N <= min count - 1``) and the rest."""
    most = int(dataset.env_counts().min()) - 1
    keep = tuple(int(n) for n in sizes if 0 <= int(n) <= most)
    skipped = {int(n): (f"N={n} < 0" if int(n) < 0 else
                        f"N={n} > {most}: the smallest environment has {most + 1} transitions, "
                        f"so a query has only {most} others")
               for n in sizes if not 0 <= int(n) <= most}
    return keep, skipped


def context_size_sweep(models: Mapping[str, DynamicsModel], dataset: ContextDataset,
                       sizes: Sequence[int] = DEFAULT_SIZES, seed: int = 0) -> Sweep:
    """Test MSE (original units) of every model at every context size ``N``.

    Sizes a query cannot get without replacement (``N`` above the smallest environment's count
    minus one: the query is excluded from its own context) are skipped with a ``UserWarning``
    and listed in ``result.skipped``; ``result.sizes`` are the evaluated ones.

    Returns:
        ``Sweep``: ``{name: (len(result.sizes),) MSE}``.
    """
    if not models:
        raise ValueError("models is empty; pass {name: model}")
    keep, skipped = possible_sizes(dataset, sizes)
    if not keep:
        raise ValueError(f"no requested context size is possible on this dataset: {skipped}")
    if skipped:
        warnings.warn(f"context_size_sweep skipped {sorted(skipped)}: "
                      f"{'; '.join(skipped.values())}", UserWarning, stacklevel=2)
    curves = {name: np.array([evaluate(m, dataset, n, seed=seed) for n in keep])
              for name, m in models.items()}
    return Sweep(curves, keep, skipped)


# ---------------------------------------------------------------------- embeddings and probes
def embed(z: Any, method: str = "tsne", seed: int = 0, perplexity: float = 30.0) -> np.ndarray:
    """2-D map of latents ``(n, d) -> (n, 2)``: scikit-learn t-SNE (as the paper) or PCA.

    t-SNE uses a fixed ``random_state=seed`` and ``perplexity`` lowered to ``(n - 1) / 3`` when
    there are few points (it must stay below ``n``). Distances between t-SNE clusters carry
    little meaning; PCA keeps the global geometry but is linear.
    """
    from threadpoolctl import threadpool_limits

    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[0] < 3:
        raise ValueError(f"z must have shape (n >= 3, d); got shape {z.shape}")
    if method == "pca":
        from sklearn.decomposition import PCA

        if z.shape[1] < 2:
            raise ValueError("PCA to 2-D needs latents of width >= 2")
        with threadpool_limits(1):
            return PCA(n_components=2, random_state=seed).fit_transform(z)
    if method == "tsne":
        from sklearn.manifold import TSNE

        perp = float(min(perplexity, max(1.0, (z.shape[0] - 1) / 3)))
        # one thread: OpenMP threads spinning against torch's on a busy CPU made t-SNE of 30
        # points take minutes instead of a fraction of a second
        with threadpool_limits(1):
            return TSNE(n_components=2, perplexity=perp, random_state=seed).fit_transform(z)
    raise ValueError(f"unknown embedding method {method!r}; use 'tsne' or 'pca'")


def linear_probe(z_train: Any, e_train: Any, z_test: Any, e_test: Any, alpha: float = 1.0,
                 names: Sequence[str] | None = None, clip: float | None = 3.0
                 ) -> dict[str | int, float]:
    """How linearly decodable is each true parameter from ``z``? R^2 on held-out environments.

    ``z`` is standardised and every parameter column of ``e`` standardised with the training
    statistics; a ridge regression (``alpha``) ``z -> e`` is fitted on the training latents and
    scored with ``r2_score`` per parameter on the test latents. 1 is perfect, 0 is no better
    than predicting the training mean, negative is worse.

    With ``clip`` (default 3) the latents are standardised robustly (median, and the
    interquartile range / 1.349 as the scale) and clipped to ``±clip``; ``clip=None`` uses mean
    and std and no clipping. Environments with extreme contexts (Slide Puck slides that never
    stop on a steep, slippery table) put their latents 10-20 standard deviations out; unclipped,
    those few points dominate the least-squares fit and every R^2 turns negative (paper-scale
    average encoder, seed 0: table tilt R^2 -1.06 unclipped).

    Args:
        z_train, z_test: ``(n_train, d)``, ``(n_test, d)`` latents.
        e_train, e_test: ``(n_train, dp)``, ``(n_test, dp)`` parameters of each latent's
            environment (``dataset.params[labels]``).
        alpha: ridge penalty.
        names: ``dp`` parameter names used as keys (default: column index).
        clip: bound on the standardised latents (winsorising outliers), or None.

    Returns:
        ``{name or index: R^2}``.
    """
    from sklearn.linear_model import Ridge
    from sklearn.metrics import r2_score

    arrays = []
    for what, a in (("z_train", z_train), ("e_train", e_train), ("z_test", z_test),
                    ("e_test", e_test)):
        a = np.asarray(a, dtype=float)
        a = a[:, None] if a.ndim == 1 and what.startswith("e") else a
        if a.ndim != 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"{what} must be a finite 2-D array; got shape {a.shape}")
        arrays.append(a)
    zt, et, zs, es = arrays
    for z_, e_, split in ((zt, et, "train"), (zs, es, "test")):
        if z_.shape[0] != e_.shape[0]:
            raise ValueError(f"mismatched lengths: z_{split} has {z_.shape[0]} rows but "
                             f"e_{split} has {e_.shape[0]}")
    if zt.shape[1] != zs.shape[1] or et.shape[1] != es.shape[1]:
        raise ValueError(f"train and test widths differ: z {zt.shape[1]} vs {zs.shape[1]}, e "
                         f"{et.shape[1]} vs {es.shape[1]}")
    if zt.shape[0] < 2 or zs.shape[0] < 2:
        raise ValueError("the probe needs at least 2 train and 2 test latents")
    if names is not None and len(names) != et.shape[1]:
        raise ValueError(f"names has {len(names)} entries for {et.shape[1]} parameters")

    def standardise(train: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mu, sd = train.mean(0), train.std(0)
        sd = np.where(sd > 1e-12, sd, 1.0)
        return (train - mu) / sd, (other - mu) / sd

    from threadpoolctl import threadpool_limits

    def robust_standardise(train: np.ndarray, other: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
        q25, med, q75 = np.percentile(train, [25, 50, 75], axis=0)
        sd = (q75 - q25) / 1.349  # the IQR of a normal distribution is 1.349 sd
        sd = np.where(sd > 1e-12, sd, np.maximum(train.std(0), 1e-12))
        return (train - med) / sd, (other - med) / sd

    if clip is not None and not clip > 0:
        raise ValueError(f"clip must be > 0 or None, got {clip}")
    if clip is None:
        zt, zs = standardise(zt, zs)
    else:
        zt, zs = robust_standardise(zt, zs)
        zt, zs = np.clip(zt, -clip, clip), np.clip(zs, -clip, clip)
    et, es = standardise(et, es)
    with threadpool_limits(1):
        pred = Ridge(alpha=alpha).fit(zt, et).predict(zs)
    r2 = r2_score(es, pred, multioutput="raw_values")
    keys = list(names) if names is not None else list(range(et.shape[1]))
    return {k: float(v) for k, v in zip(keys, r2, strict=True)}


def probe_encoder(model: DynamicsModel, train: ContextDataset,
                  test: ContextDataset | None = None, n_context: int = 8, n_sets: int = 5,
                  alpha: float = 1.0, seed: int = 0,
                  extra: Mapping[str, Any] | None = None) -> dict[str, float]:
    """``linear_probe`` of one encoder: latents of ``train`` environments -> their parameters.

    With ``test=None`` the training environments are split in two: the probe is fitted on the
    even environment ids and scored on the odd ones (held-out environments from the *same*
    distribution). With a ``test`` dataset it is fitted on all of ``train`` and scored on
    ``test``. ``extra`` adds derived targets, ``{name: f(params (E, dp)) -> (E,)}``.

    Returns:
        ``{parameter name: R^2}``.
    """
    def targets(data: ContextDataset) -> tuple[np.ndarray, list[str]]:
        cols = [data.params] + [np.asarray(f(data.params))[:, None]
                                for f in (extra or {}).values()]
        return np.concatenate(cols, axis=1), list(data.param_names) + list(extra or {})

    if train.params is None or (test is not None and test.params is None):
        raise ValueError("the probe needs datasets with true parameters")
    zt, lt = collect_latents(model, train, n_context, n_sets, seed=seed)
    et, names = targets(train)
    if test is None:
        fit = lt % 2 == 0
        return linear_probe(zt[fit], et[lt[fit]], zt[~fit], et[lt[~fit]], alpha, names)
    zs, ls = collect_latents(model, test, n_context, n_sets, seed=seed)
    return linear_probe(zt, et[lt], zs, targets(test)[0][ls], alpha, names)


def random_init_like(model: DynamicsModel, train: ContextDataset, seed: int = 12345
                     ) -> DynamicsModel:
    """The same architecture, freshly initialised (seed ``seed``), normaliser fitted on
    ``train``: the floor of the linear probe (what an *untrained* encoder's z already tells)."""
    spec = getattr(model, "spec", None)
    if spec is None:
        raise ValueError("model has no spec; build it with make_model")
    fresh = make_model(spec["name"], spec["state_dim"], spec["action_dim"], spec["param_dim"],
                       seed=seed, **spec["overrides"])
    fresh.fit_normalizer(train)
    return fresh.to(model.device).eval()


def param_labels(dataset: ContextDataset) -> list[str]:
    """``"name [unit]"`` of every parameter (units from the task's parameter space)."""
    names = list(dataset.param_names or [])
    try:
        units = dict(zip(get_task(dataset.meta["family"]).space.names,
                         get_task(dataset.meta["family"]).space.units, strict=True))
    except (KeyError, ImportError):
        units = {}
    return [f"{n} [{units[n]}]" if n in units else n for n in names]


# ------------------------------------------------------------------ printed verdicts
#: Self-consistency margin (fraction of latents) above the random-init floor and chance that a
#: verdict counts as identification; smaller margins are within what subset overlap and the
#: 20-draw noise give.
SC_MARGIN = 0.05
#: Probe R^2 above the random-init floor that a verdict counts as "decodable".
PROBE_MARGIN = 0.2


def sweep_verdicts(curves: Mapping[str, Any], sizes: Sequence[int], n_train: int) -> list[str]:
    """One line per model: how its test error changes from the training size ``n_train`` to the
    largest tested size, and its error without context (N = 0) relative to ``n_train``.
    ``curves``: ``{model: (len(sizes),)}`` errors."""
    sizes = [int(n) for n in sizes]
    if n_train not in sizes:
        raise ValueError(f"the training size {n_train} is not among the tested sizes {sizes}")
    i, j = sizes.index(n_train), len(sizes) - 1
    out = []
    for name, curve in curves.items():
        c = np.asarray(curve, dtype=float)
        ratio = c[j] / c[i]
        how = ("stays within 1%" if abs(ratio - 1) < 0.01 else  # never "falls by 0%"
               f"falls by {100 * (1 - ratio):.0f}%" if ratio <= 1 else
               f"rises by {100 * (ratio - 1):.0f}%" if ratio < 2 else f"rises {ratio:.1f}x")
        line = f"{name}: from N = {n_train} to N = {sizes[j]} the error {how}"
        if 0 in sizes:
            line += f"; at N = 0 it is {c[sizes.index(0)] / c[i]:.1f}x its error at N = {n_train}"
        out.append(line)
    return out


def sc_verdicts(scores: Mapping[str, Any], floor: Any, sizes: Sequence[int],
                chance: float) -> list[str]:
    """One line per encoder: the context sizes where its self-consistency is above both chance
    and the random-init floor by more than ``SC_MARGIN``, and its largest margin over the
    floor. ``scores``: ``{encoder: (len(sizes),)}``, ``floor``: ``(len(sizes),)``."""
    f = np.asarray(floor, dtype=float)
    out = []
    for name, values in scores.items():
        v = np.asarray(values, dtype=float)
        ok = [int(n) for n, a, b in zip(sizes, v, f, strict=True)
              if a > b + SC_MARGIN and a > chance + SC_MARGIN]
        k = int(np.argmax(v - f))
        where = f"N = {', '.join(map(str, ok))}" if ok else "no N"
        out.append(f"{name}: above chance and the random-init floor (by > {SC_MARGIN:.2f}) at "
                   f"{where}; largest margin over the floor {v[k] - f[k]:+.2f} at N = {sizes[k]}")
    return out


def probe_verdicts(scores: Mapping[str, Mapping[str, float]],
                   floor: Mapping[str, Mapping[str, float]]) -> list[str]:
    """One line per encoder: the parameters whose probe R^2 exceeds the random-init floor by
    more than ``PROBE_MARGIN`` (linearly decodable from z) and the rest."""
    out = []
    for enc, r2 in scores.items():
        yes = [p for p in r2 if r2[p] > floor[enc][p] + PROBE_MARGIN]
        no = [p for p in r2 if p not in yes]
        out.append(f"{enc}: decodable above the floor (R² margin > {PROBE_MARGIN:.1f}): "
                   f"{', '.join(yes) or 'none'}; not: {', '.join(no) or 'none'}")
    return out
