"""Why some Slide Puck slides never stop: re-simulation with wind off and with tilt off, and the
static force balance of a puck at rest.

A slide ends at rest (``STATUS_OK``), at the 10 s cap (``STATUS_NOT_STOPPED``) or off the table
(``STATUS_OFF_TABLE``). ``stop_causes`` takes the transitions of a dataset that did not end at
rest and simulates each again, unchanged (which must reproduce its status), with the wind set to
zero, with the tilt set to zero, and with both zero; whichever change makes them stop is their
cause. ``rest_force_ratio`` measures the same thing without simulating a slide: for a puck at
rest it divides the planar force that pushes it (wind drag from MuJoCo's own fluid model, plus
the tilted gravity's planar part) by the largest static friction force ``mu m |g_z|``; a ratio
above 1 means the puck cannot stay at rest anywhere on the table.

``force_ratio_census`` applies the ratio to parameters drawn uniformly over the family's box
(the paper's ranges) and finds the wind bound that would keep every environment below 1: the
numbers behind the decision to keep the paper's wind range (``docs/differences.md``).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from iida_lite.checks import UnknownNameError
from iida_lite.data.context import ContextDataset
from iida_lite.envs import get_task
from iida_lite.envs.task import STATUS_NAMES, STATUS_OK

#: The re-simulation variants of ``stop_causes``: parameter name -> value set for the variant.
VARIANTS: dict[str, dict[str, float]] = {
    "as drawn": {},
    "wind off": {"wind_x": 0.0, "wind_y": 0.0},
    "tilt off": {"table_tilt_x": 0.0, "table_tilt_y": 0.0},
    "wind and tilt off": {"wind_x": 0.0, "wind_y": 0.0, "table_tilt_x": 0.0,
                          "table_tilt_y": 0.0},
}


def _slide_puck_dataset(dataset: ContextDataset) -> None:
    if not isinstance(dataset, ContextDataset):
        raise TypeError(f"dataset must be a ContextDataset; got {type(dataset).__name__}")
    if dataset.meta.get("family") != "slide_puck":
        raise ValueError(f"stop causes are measured on Slide Puck data; this dataset's family "
                         f"is {dataset.meta.get('family')!r}")
    if dataset.status is None or dataset.params is None:
        raise ValueError("the dataset needs end statuses and environment parameters (the "
                         "datasets build_datasets simulates have both)")


def rest_force_ratio(params: Any) -> np.ndarray:
    """``(E,)`` ratio of the planar force on a Slide Puck puck at rest (wind drag + tilted
    gravity) to the largest static friction ``mu m |g_z|``, for parameter vectors ``(E, dp)``.

    Drag is MuJoCo's: the model is compiled for each vector, the puck placed at rest in its
    resting pose, and ``qfrc_passive`` read after ``mj_forward`` (the pusher is kept away).
    """
    task = get_task("slide_puck")
    p = task.validate_params(np.atleast_2d(np.asarray(params, dtype=float)))
    names = task.space.names
    out = np.empty(len(p))
    for i, row in enumerate(p):
        model = task.build_model(row)
        data = mujoco.MjData(model)
        data.qpos[:7] = [0.0, 0.0, task.rest_height(), 1.0, 0.0, 0.0, 0.0]
        data.qpos[7:9] = [-1.0, -1.0]
        mujoco.mj_forward(model, data)
        mass = float(model.body("puck").mass[0])
        g = np.asarray(model.opt.gravity)
        drag = np.asarray(data.qfrc_passive[:2])
        planar = drag + mass * g[:2]
        mu = 0.5 * (row[names.index("floor_friction")] + row[names.index("puck_friction")])
        out[i] = float(np.linalg.norm(planar) / (mu * mass * abs(g[2])))
    return out


def resimulate(params: Any, states: Any, actions: Any, changes: dict[str, float] | None = None,
               nthread: int | None = None) -> np.ndarray:
    """End statuses ``(n,)`` of ``n`` Slide Puck slides (``params (n, dp)``, ``states (n, 2)``,
    ``actions (n, 2)``), each in its own environment, after setting the parameters named in
    ``changes`` (e.g. ``VARIANTS["wind off"]``)."""
    task = get_task("slide_puck")
    names = task.space.names
    p = np.array(params, dtype=float, ndmin=2)
    for name, value in (changes or {}).items():
        if name not in names:
            raise UnknownNameError(f"Slide Puck has no parameter {name!r}; its parameters: {names}")
        p[:, names.index(name)] = value
    s = np.asarray(states, dtype=float).reshape(len(p), 1, -1)
    a = np.asarray(actions, dtype=float).reshape(len(p), 1, -1)
    return task.simulate(p, s, a, nthread=nthread).status.reshape(-1)


def stop_causes(dataset: ContextDataset, nthread: int | None = None) -> dict[str, Any]:
    """Re-simulate the transitions of ``dataset`` that did not end at rest, as drawn and with
    each ``VARIANTS`` change, and report how each variant ends them.

    Returns ``{"n_transitions", "n_suspect", "envs" (suspect environment ids), "variants":
    {variant: {status name: count}}, "force_ratio": {env id: rest_force_ratio},
    "tan_tilt_over_mu": {env id: tan(combined tilt) / mu}, "rows": [{"env", "params",
    "state", "action", "status": {variant: status code}}]}`` (``rows``: every suspect
    transition, enough to simulate it again).
    """
    _slide_puck_dataset(dataset)
    task = get_task("slide_puck")
    names = task.space.names
    rows = np.flatnonzero(dataset.status != STATUS_OK)
    out: dict[str, Any] = {"n_transitions": dataset.n_transitions, "n_suspect": int(rows.size),
                           "envs": sorted({int(e) for e in dataset.env_ids[rows]}),
                           "variants": {}, "force_ratio": {}, "tan_tilt_over_mu": {},
                           "rows": []}
    if rows.size == 0:
        return out
    base = dataset.params[dataset.env_ids[rows]]
    states = dataset.states[rows].astype(float)[:, None, :]
    actions = dataset.actions[rows].astype(float)[:, None, :]
    codes = {}
    for variant, changes in VARIANTS.items():
        status = resimulate(base, states[:, 0], actions[:, 0], changes, nthread)
        codes[variant] = status
        out["variants"][variant] = {n: int(np.sum(status == c)) for c, n in STATUS_NAMES.items()}
    for i, r in enumerate(rows):
        out["rows"].append({"env": int(dataset.env_ids[r]), "params": base[i].tolist(),
                            "state": dataset.states[r].astype(float).tolist(),
                            "action": dataset.actions[r].astype(float).tolist(),
                            "status": {v: int(codes[v][i]) for v in VARIANTS}})
    envs = out["envs"]
    ratio = rest_force_ratio(dataset.params[envs])
    for e, r in zip(envs, ratio, strict=True):
        row = dataset.params[e]
        mu = 0.5 * (row[names.index("floor_friction")] + row[names.index("puck_friction")])
        tilt = np.hypot(row[names.index("table_tilt_x")], row[names.index("table_tilt_y")])
        out["force_ratio"][str(e)] = round(float(r), 4)
        out["tan_tilt_over_mu"][str(e)] = round(float(np.tan(np.radians(tilt)) / mu), 4)
    return out


def force_ratio_census(n: int = 1000, seed: int = 0,
                       wind_bounds: tuple[float, ...] = (5.0, 4.0, 3.0, 2.0, 1.0, 0.0),
                       thresholds: tuple[float, ...] = (0.9, 1.0)) -> dict[str, Any]:
    """Rest-force ratios of ``n`` parameter vectors uniform over Slide Puck's box (the paper's
    ranges), and what bounding the wind range would change.

    For each bound ``b`` of ``wind_bounds`` the same draws are used with their wind scaled by
    ``b / 5`` (uniform over ``[-b, b]`` m/s). Returns ``{"n", "seed", "thresholds",
    "share_tilt_alone_above_1" (tan(tilt) > mu), "share_above": {b: {threshold: share of
    environments whose ratio exceeds it}}, "max_ratio": {b: largest ratio}}``. The slides that
    never stop in our datasets come from environments with ratios of about 0.94 to 1.09
    (MuJoCo's soft friction lets a puck creep near the limit), hence a threshold below 1.
    """
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    task = get_task("slide_puck")
    space, names = task.space, task.space.names
    w_max = float(space.high[names.index("wind_x")])
    if any(not 0 <= b <= w_max for b in wind_bounds):
        raise ValueError(f"wind bounds must lie in [0, {w_max}] m/s (the paper's range); got "
                         f"{list(wind_bounds)}")
    rng = np.random.default_rng(seed)
    p = rng.uniform(space.low, space.high, size=(int(n), space.dim))
    mu = 0.5 * (p[:, names.index("floor_friction")] + p[:, names.index("puck_friction")])
    tilt = np.hypot(p[:, names.index("table_tilt_x")], p[:, names.index("table_tilt_y")])
    out: dict[str, Any] = {"n": int(n), "seed": int(seed), "thresholds": list(thresholds),
                           "share_tilt_alone_above_1": float(np.mean(
                               np.tan(np.radians(tilt)) > mu)),
                           "share_above": {}, "max_ratio": {}}
    for b in wind_bounds:
        q = p.copy()
        for name in ("wind_x", "wind_y"):
            q[:, names.index(name)] *= b / w_max
        ratio = rest_force_ratio(q)
        out["share_above"][f"{b:g}"] = {f"{t:g}": float(np.mean(ratio > t)) for t in thresholds}
        out["max_ratio"][f"{b:g}"] = round(float(ratio.max()), 4)
    return out
