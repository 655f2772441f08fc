"""Simulate a stored dataset again with the installed simulator, and say how far it moved.

A shipped checkpoint's evaluation set (``train.cached.evaluation_set``) stores transitions of
its validation split as the simulator that made it computed them. ``resimulate`` replays their
``(e, s, a)`` with the MuJoCo installed here -- the single-step tasks' pushes through
``SingleStepTask.simulate``, the bodies' transitions through ``relabel`` -- so that a different
simulator build (or a changed task) is measured and named instead of trusted or ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from iida_lite.data.context import ContextDataset
from iida_lite.data.relabel import relabel
from iida_lite.envs import get_task
from iida_lite.envs.bodies import get_body
from iida_lite.envs.original_edits import original_code_models

#: Recipe kinds ``resimulate`` can replay (a robot log is a record of an arm, not a simulation).
SIMULATED_KINDS = ("single_step", "multi_step")


@dataclass(frozen=True)
class Replay:
    """A dataset simulated again.

    Attributes:
        next_states: ``(M, ds)`` float32 next states from the installed simulator, row for row.
        max_abs_diff: largest ``|s'_now - s'_stored|`` over every row and coordinate (the
            state's own units: m for the single-step tasks, qpos ⊕ qvel units for the bodies).
        median_abs_diff: the median over rows of each row's largest change.
        rows: rows replayed.

    A replay is never bit-identical, even with the same simulator: datasets store their inputs
    ``s, a`` in float32, rounded from the float64 values that were simulated.
    """

    next_states: np.ndarray
    max_abs_diff: float
    median_abs_diff: float
    rows: int

    def replaced(self, dataset: ContextDataset) -> ContextDataset:
        """``dataset`` with its next states replaced by the replayed ones (no recipe: these are
        not the bytes its recipe made)."""
        meta = {k: v for k, v in dataset.meta.items() if k != "recipe"}
        return ContextDataset.from_arrays(dataset.states, dataset.actions, self.next_states,
                                          dataset.env_ids, params=dataset.params,
                                          param_names=dataset.param_names, **meta)


def source_recipe(dataset: ContextDataset) -> dict[str, Any]:
    """The recipe of the split a dataset came from (an evaluation set's ``of``)."""
    recipe = dataset.recipe
    while recipe.get("kind") == "evaluation_set":
        recipe = recipe["of"]
    return recipe


def can_resimulate(dataset: ContextDataset) -> bool:
    """Whether ``resimulate`` can replay ``dataset`` (a simulated recipe with parameters)."""
    return source_recipe(dataset).get("kind") in SIMULATED_KINDS and dataset.params is not None


def resimulate(dataset: ContextDataset, nthread: int | None = None) -> Replay:
    """Replay every ``(e, s, a)`` of ``dataset`` with the installed simulator.

    Raises ``ValueError`` when the dataset's recipe names no simulation (``can_resimulate``).
    """
    if not can_resimulate(dataset):
        raise ValueError(f"{dataset!r} cannot be simulated again: its recipe is "
                         f"{source_recipe(dataset)} (simulated kinds: {list(SIMULATED_KINDS)}, "
                         "with true parameters)")
    recipe = source_recipe(dataset)
    out = np.empty_like(dataset.next_states)
    for env in range(dataset.n_envs):
        rows = np.flatnonzero(dataset.env_ids == env)
        s, a = dataset.states[rows], dataset.actions[rows]
        params = dataset.params[env:env + 1]
        if recipe["kind"] == "single_step":
            res = get_task(recipe["task"]).simulate(params, s[None].astype(np.float64),
                                                    a[None].astype(np.float64),
                                                    nthread=nthread)
            out[rows] = res.next_states[0]
        else:
            family = get_body(recipe["body"])
            models = (original_code_models(family, params) if recipe.get("edits") == "original"
                      else family.build_models(params))
            out[rows] = relabel(family, models, s.astype(np.float64), a.astype(np.float64),
                                nthread=nthread)[0]
    diff = np.abs(out.astype(np.float64) - dataset.next_states.astype(np.float64))
    per_row = diff.max(axis=1)
    return Replay(out, float(per_row.max()), float(np.median(per_row)), dataset.n_transitions)
