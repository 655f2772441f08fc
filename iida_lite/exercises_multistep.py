"""The exercise of notebook 07 ("relabel-step") and its reference solution.

Importing this module registers the check with ``iida_lite.exercises``. The reference solution
is ``relabel_step`` (wired into ``iida_lite.solutions`` under the same name).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from iida_lite.exercises import ExerciseError, register


def relabel_step(model: mujoco.MjModel, state: np.ndarray, action: np.ndarray,
                 frame_skip: int) -> np.ndarray:
    """Next raw state of one control step under ``model``.

    Args:
        model: a compiled body (one environment).
        state: ``(nq + nv,)`` raw state ``qpos ⊕ qvel``.
        action: ``(nu,)`` control, held for the whole control step.
        frame_skip: physics steps per control step.

    Returns:
        ``(nq + nv,)`` the state ``qpos ⊕ qvel`` after ``frame_skip`` calls of ``mj_step``.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = state[:model.nq]
    data.qvel[:] = state[model.nq:]
    data.ctrl[:] = action
    for _ in range(frame_skip):
        mujoco.mj_step(model, data)
    return np.concatenate([data.qpos, data.qvel])


@register("relabel-step")
def _check_relabel_step(fn: Callable[..., np.ndarray]) -> str:
    from iida_lite.envs.bodies import get_body
    from iida_lite.relabel import random_transitions, relabel

    rng = np.random.default_rng(2024)
    for name in ("swimmer", "hopper"):
        family = get_body(name)
        states, actions = random_transitions(family, 3, rng, path_steps=3)
        models = family.build_models(family.space.sample_uniform(2, rng))
        want = relabel(family, models, states, actions, nthread=1)
        for e, model in enumerate(models):
            for t in range(len(states)):
                got = np.asarray(fn(model, states[t].copy(), actions[t].copy(),
                                    family.frame_skip), dtype=float)
                if got.shape != want[e, t].shape:
                    raise ExerciseError(f"{name}: expected the raw state qpos ⊕ qvel of shape "
                                        f"{want[e, t].shape}, got shape {got.shape}")
                if not np.allclose(got, want[e, t], rtol=1e-7, atol=1e-9):
                    single = relabel_step(model, states[t], actions[t], 1)
                    hint = (" It matches ONE mj_step: hold the action for frame_skip steps."
                            if np.allclose(got, single, rtol=1e-7, atol=1e-9) else
                            " Set qpos and qvel from the state, ctrl from the action, then call "
                            "mj_step frame_skip times on this model.")
                    err = np.max(np.abs(got - want[e, t]))
                    raise ExerciseError(f"{name}, environment {e}, transition {t}: next state "
                                        f"differs from the simulator's (max abs error "
                                        f"{err:.3g}).{hint}")
    return "One relabelled step = set the stored state in this environment's model, step once."
