"""iida_lite.analysis.floors."""

from __future__ import annotations

import numpy as np

from iida_lite.data.relabel import relabel
from iida_lite.envs.bodies import BodyFamily
from iida_lite.envs.original_edits import original_code_models


def context_free_floor(dataset) -> dict[str, float]:
    """How much of a relabelled dataset's next state only the environment explains.

    In a relabelled split every environment sees the same ``(s, a)`` and only ``s'`` differs.
    The best prediction a model *without* context can make for one ``(s, a)`` is the mean of
    ``s'`` over the split's environments, so its error can never fall below

        floor = mean over (s, a) and state dims of Var_e[s'_e(s, a)]

    (original units, the same average as the tables' MSE); an oracle that knows ``e`` can reach
    0. A body whose floor is small next to the models' errors has little to gain from context.

    Args:
        dataset: a relabelled ``ContextDataset`` (rows environment by environment, the same
            ``(s, a)`` in every environment's block, as ``multistep_data`` builds them).

    Returns:
        ``{"floor": float, "delta_ms": mean squared s' - s (the scale of the targets),
        "share": floor / delta_ms}``.
    """
    n_env = dataset.n_envs
    if n_env < 2 or dataset.n_transitions % n_env:
        raise ValueError(f"need >= 2 environments with equal blocks; got {n_env} environments "
                         f"and {dataset.n_transitions} transitions")
    m = dataset.n_transitions // n_env
    order = np.argsort(dataset.env_ids, kind="stable")
    s = dataset.states[order].reshape(n_env, m, -1)
    a = dataset.actions[order].reshape(n_env, m, -1)
    if not (np.array_equal(s, np.broadcast_to(s[:1], s.shape))
            and np.array_equal(a, np.broadcast_to(a[:1], a.shape))):
        raise ValueError("not a relabelled dataset: the environments' blocks hold different "
                         "(s, a); the floor needs the same inputs in every environment")
    return spread_floor(dataset.next_states[order].reshape(n_env, m, -1), s[0])


def spread_floor(next_states: np.ndarray, states: np.ndarray) -> dict[str, float]:
    """``context_free_floor`` of relabelled arrays: ``next_states (E, M, ds)`` of the ``M``
    transitions starting at ``states (M, ds)`` under ``E`` environments (e.g. ``relabel``'s
    output); same keys and units."""
    nxt = np.asarray(next_states, dtype=np.float64)
    s = np.asarray(states, dtype=np.float64)
    if nxt.ndim != 3 or nxt.shape[0] < 2 or s.shape != nxt.shape[1:]:
        raise ValueError(f"need next_states (E >= 2, M, ds) and states (M, ds); got "
                         f"{nxt.shape} and {s.shape}")
    floor = float(nxt.var(axis=0).mean())
    delta = float(((nxt - s) ** 2).mean())
    return {"floor": floor, "delta_ms": delta, "share": floor / delta if delta > 0 else 0.0}


def floor_comparison(family: BodyFamily, dataset, nthread: int | None = None
                     ) -> dict[str, dict[str, float]]:
    """The context-free floor (``relabel.spread_floor``) of one relabelled split, recomputed
    with the split's own ``(s, a)`` and parameters under both kinds of edit.

    Args:
        family: ``get_body("hopper")`` or ``get_body("swimmer")``.
        dataset: a relabelled ``ContextDataset`` of that body (``multistep_data``), with params.

    Returns:
        ``{"mjspec": floor dict, "original": floor dict}`` (keys ``floor``, ``delta_ms``,
        ``share``; original units). ``mjspec`` equals ``context_free_floor(dataset)``.
    """
    if dataset.params is None:
        raise ValueError("the dataset has no environment parameters")
    ours = context_free_floor(dataset)  # the split's own next states: nothing to simulate
    first = np.flatnonzero(dataset.env_ids == 0)
    s, a = dataset.states[first], dataset.actions[first]
    orig = relabel(family, original_code_models(family, dataset.params), s, a, nthread=nthread)
    return {"mjspec": ours, "original": spread_floor(orig, s)}


def train_mean_floor(family: BodyFamily, train_params: np.ndarray, dataset,
                     nthread: int | None = None) -> dict[str, float]:
    """The error of a predictor that knows only the *training* environments: on the test
    split's ``(s, a)`` it predicts the mean next state over the training environments.

    ``context_free_floor`` bounds a context-free model by the spread of the test environments
    around *their own* mean; but a model trained on other environments predicts (at best) the
    training environments' mean, and the shift from that mean to the test environments' mean is
    error that identification can remove too. This bound is

        train_mean = mean over test (s, a), test e and dims of (s'_e - mean_{e' in train} s'_e')^2
                   = spread (context_free_floor) + shift (squared train-to-test mean gap)

    Args:
        family: the body family.
        train_params: ``(E_train, dp)`` the training split's environment parameters.
        dataset: the relabelled test ``ContextDataset`` (as ``context_free_floor``).

    Returns:
        ``{"train_mean", "spread", "shift", "delta_ms"}`` (original units; ``train_mean ==
        spread + shift`` up to rounding).
    """
    spread = context_free_floor(dataset)
    params = np.asarray(train_params, dtype=np.float64)
    if params.ndim != 2 or params.shape[0] < 1:
        raise ValueError(f"train_params must be (E_train >= 1, dp); got shape {params.shape}")
    n_env = dataset.n_envs
    m = dataset.n_transitions // n_env
    order = np.argsort(dataset.env_ids, kind="stable")
    s = dataset.states[order][:m].astype(np.float64)
    a = dataset.actions[order][:m].astype(np.float64)
    test_next = dataset.next_states[order].reshape(n_env, m, -1).astype(np.float64)
    train_next = relabel(family, family.build_models(params), s, a, nthread=nthread)
    pred = train_next.mean(axis=0)
    train_mean = float(((test_next - pred[None]) ** 2).mean())
    shift = float(((test_next.mean(axis=0) - pred) ** 2).mean())
    return {"train_mean": train_mean, "spread": spread["floor"], "shift": shift,
            "delta_ms": spread["delta_ms"]}


def extrapolation(train, test) -> dict[str, float]:
    """How far a test split's states reach outside its training split's.

    Args:
        train, test: ``ContextDataset`` splits of one body (states ``(n, ds)``, original
            units; ``meta["path_lengths"]`` where they are multi-step data).

    Returns:
        ``{"max_z": the largest |s - mean| / std of any test state coordinate, with the
        training states' mean and std per coordinate; "outside_share": the share of test states
        with a coordinate outside the training states' range; "shortest_path": the shortest
        test path in steps (a path ends early when the body falls), or -1 without path
        lengths}``. A model meets the test states far outside the training ones only by
        extrapolation, which can dominate a test MSE.
    """
    tr = np.asarray(train.states, dtype=np.float64)
    te = np.asarray(test.states, dtype=np.float64)
    if tr.ndim != 2 or te.ndim != 2 or tr.shape[1] != te.shape[1] or len(tr) < 2:
        raise ValueError(f"need train and test states (n, ds) of the same ds, n >= 2 for "
                         f"train; got {tr.shape} and {te.shape}")
    mean, std = tr.mean(axis=0), tr.std(axis=0)
    z = np.abs(te - mean) / np.where(std > 0, std, 1.0)  # a constant coordinate: raw offset
    outside = ((te < tr.min(axis=0)) | (te > tr.max(axis=0))).any(axis=1)
    lengths = test.meta.get("path_lengths") or []
    return {"max_z": float(z.max()), "outside_share": float(outside.mean()),
            "shortest_path": int(min(lengths)) if lengths else -1}
