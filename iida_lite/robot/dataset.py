"""A slide log as a ``ContextDataset``: one environment per object.

The data set is a pure function of the log (``iida_lite.robot.log``): every ``ok`` slide is one
transition ``s = start_xy`` (m), ``a = (angle [rad], velocity [m/s])``, ``s' = end_xy`` (m) --
Slide Puck's state and action, so models trained on Slide Puck take it unchanged. Environments
are the objects, numbered in the order they first appear in the log. True parameters
(``catalogue.PARAM_NAMES``) are kept only for logs of the simulated arm, for analysis; a real
arm's log has none.

This is the one module of ``iida_lite.robot`` that imports ``ContextDataset``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.data.context import ContextDataset
from iida_lite.data.multi_step import MultiStepConfig, build_multistep
from iida_lite.data.ribbons import SPLITS
from iida_lite.data.single_step import DatasetConfig, build_datasets
from iida_lite.envs.registry import BODIES, ROBOT_TASKS
from iida_lite.io import sha256_file
from iida_lite.paths import DATA_DIR
from iida_lite.robot.catalogue import PARAM_NAMES, TASK_VERSION
from iida_lite.robot.log import read_log

ROBOT_LOGS = {1: DATA_DIR / "robot" / "sim_slides.jsonl",
              2: DATA_DIR / "robot" / "sim_slides_v2.jsonl"}
"""The shipped simulated collection of every robot task version (``data/robot/README.md``)."""
ROBOT_LOG = ROBOT_LOGS[TASK_VERSION]
"""The collection behind the ``robot_slide`` task: that of the course's task version."""


def log_to_dataset(path: str | Path, splits: Sequence[str] | None = None,
                   objects: Sequence[str] | None = None) -> ContextDataset:
    """The ``ok`` slides of the log at ``path`` as a ``ContextDataset``.

    Args:
        splits: keep only objects of these splits (``"train"``, ``"val"``, ``"test"``).
        objects: keep only these object names.

    Shapes: ``states``/``next_states (M, 2)`` m, ``actions (M, 2)``, ``env_ids (M,)``;
    ``params (E, 8)`` for a simulated log, else None. ``meta`` has ``object_names``,
    ``surfaces``, ``splits`` (per environment), ``backend``, ``command``, ``log`` and
    ``recipe`` (the log's sha256, the task version and the selection: what the data are a
    function of, by which shipped checkpoints are found).
    Raises ``LogError`` for a foreign or corrupt log, ``ValueError`` if nothing is left.
    """
    contents = read_log(path)
    backend = contents.header.get("robot", {}).get("backend", "?")
    objs = contents.objects()
    rows = []
    for s in contents.completed_slides():
        obj = objs[s["intent"]["object"]]
        if splits is not None and obj["split"] not in splits:
            continue
        if objects is not None and obj["name"] not in objects:
            continue
        rows.append((obj, s["intent"]["action"], s["result"]))
    if not rows:
        raise ValueError(f"{path}: no ok slides (for splits={splits}, objects={objects})")
    names: list[str] = []
    info: dict[str, dict] = {}
    for obj, _, _ in rows:
        if obj["name"] not in info:
            names.append(obj["name"])
            info[obj["name"]] = obj
    env = np.array([names.index(o["name"]) for o, _, _ in rows], dtype=np.int64)
    states = np.array([r["start_xy"] for _, _, r in rows])
    next_states = np.array([r["end_xy"] for _, _, r in rows])
    actions = np.array([[a["angle"], a["velocity"]] for _, a, _ in rows])
    params = None
    param_names = None
    if backend == "sim" and all(set(PARAM_NAMES) <= set(info[n]["params"]) for n in names):
        params = np.array([[info[n]["params"][p] for p in PARAM_NAMES] for n in names])
        param_names = PARAM_NAMES
    split = splits[0] if splits is not None and len(splits) == 1 else "all"
    recipe = {"kind": "robot_log",
              "task_version": int(contents.header.get("task_version", TASK_VERSION)),
              "log_sha256": sha256_file(Path(path)),
              "splits": None if splits is None else list(splits),
              "objects": None if objects is None else list(objects)}
    return ContextDataset.from_arrays(
        states, actions, next_states, env, params=params, param_names=param_names,
        family="robot_slide", split=split, backend=backend, object_names=names,
        surfaces=[info[n]["surface"] for n in names], splits=[info[n]["split"] for n in names],
        command=contents.header.get("command", ""), log=str(path), recipe=recipe,
        state_names=["object_x [m]", "object_y [m]"],
        action_names=["angle [rad]", "velocity [m/s]"])


# ---------------------------------------------------------------------- every task's data
# The one room below the experiments that sees both the simulators' data (``data``) and the
# robot's log (this module): every study gets its datasets here, by task name.
def task_datasets(task: str, scale: str, seed: int, progress: bool,
                  edits: str = "mjspec", splits: tuple[str, ...] | None = None,
                  policy: str = "linear") -> dict[str, Any]:
    """``{split: ContextDataset}`` of any task of the course: the robot's shipped collection
    (``ROBOT_LOG``), a single-step task or a relabelled multi-step body at
    ``scale`` (single-step tasks use the paper's data at the CPU scale); ``edits`` and
    ``policy`` (bodies only) as in ``ExperimentConfig``. ``splits`` (single-step tasks only):
    build just these, with the same content as in the whole set (each split draws from its
    own seed), e.g. ``("test",)`` to evaluate a shipped model without simulating its training
    set."""
    if splits is not None and (task in ROBOT_TASKS or task in BODIES):
        raise ValueError(f"splits= applies to the single-step tasks; {task!r} builds all splits")
    if task in ROBOT_TASKS:  # one shipped collection; the seed is the training seed only
        return {split: log_to_dataset(ROBOT_LOG, splits=[split]) for split in SPLITS}
    if task in BODIES:
        cfg = MultiStepConfig.for_scale(task, scale, seed).with_edits(edits).with_policy(policy)
        return build_multistep(cfg, progress=progress)
    if policy != "linear":
        raise ValueError(f"policy={policy!r} applies to the multi-step bodies, not {task!r}")

    cfg = DatasetConfig.for_mode(task, scale == "smoke", seed)
    if splits is not None:
        unknown = sorted(set(splits) - {name for name, _, _ in cfg.sizes})
        if unknown:
            raise ValueError(f"unknown split(s) {unknown}; {task} has "
                             f"{[name for name, _, _ in cfg.sizes]}")
        cfg = dataclasses.replace(cfg, sizes=tuple(x for x in cfg.sizes if x[0] in splits))
    return build_datasets(cfg, progress=progress)
