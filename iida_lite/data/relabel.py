"""Relabelling: one stored transition, replayed under many environments.

The multi-step data of the paper come from paths of a behaviour policy in the *nominal* body.
Every stored pair ``(s_t, a_t)`` is then relabelled under every environment ``e`` of its split:
set the full simulator state to ``s_t`` in the model compiled for ``e``, hold ``a_t`` for
``frame_skip`` physics steps and record

    s'_e = T_e(s_t, a_t),

so each environment gets the same inputs and its own next states -- the only difference between
environments is the dynamics, which is exactly what the context encoder must pick up.

Two paths, bit-identical (``tests/test_relabel.py``):

* ``relabel`` -- batched with ``mujoco.rollout``: the ``E x M`` (environment, transition) rows
  are flattened, each row gets its environment's model, its FULLPHYSICS initial state
  (time 0 | qpos | qvel) and its action tiled over ``frame_skip`` steps; ``s'`` is the state after
  the last step. Chunks of ``chunk_rows`` rows bound the memory; ``nthread`` threads.
* ``relabel_loop`` -- the plain reference: for every row, reset an ``MjData``, set ``qpos, qvel``
  and ``ctrl``, and call ``mj_step`` ``frame_skip`` times.

Both start from a zero solver warm start (the families disable warm starting), so the results do
not depend on chunking, threads or row order.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from iida_lite.envs.bodies import BodyFamily, size_signature
from iida_lite.progress import progress_bar


def _check_inputs(family: BodyFamily, models: Sequence[mujoco.MjModel], states: np.ndarray,
                  actions: np.ndarray) -> tuple[list[mujoco.MjModel], np.ndarray, np.ndarray]:
    """Validate ``models (E)``, ``states (M, ds)``, ``actions (M, da)`` before any work."""
    models = list(models)
    if not models:
        raise ValueError("need at least one model (one per environment)")
    sig = size_signature(family.nominal_model)
    for i, m in enumerate(models):
        if not isinstance(m, mujoco.MjModel):
            raise ValueError(f"models[{i}] is a {type(m).__name__}, not an MjModel; build models "
                             "with family.build_model(params)")
        if size_signature(m) != sig:
            raise ValueError(f"models[{i}] has size signature {size_signature(m)}, but the "
                             f"{family.name} family's is {sig}: not a model of this family")
    s = family.validate_states(states)
    a = family.validate_actions(actions)
    if s.ndim != 2:
        raise ValueError(f"states must have shape (M, {family.state_dim}); got {s.shape}")
    if a.shape != (s.shape[0], family.action_dim):
        raise ValueError(f"actions must have shape (M, {family.action_dim}) = ({s.shape[0]}, "
                         f"{family.action_dim}) to match states; got {a.shape}")
    return models, s, a


def relabel(family: BodyFamily, models: Sequence[mujoco.MjModel], states: np.ndarray,
            actions: np.ndarray, nthread: int | None = None, chunk_rows: int = 16384,
            progress: bool = False) -> np.ndarray:
    """Next states of every stored transition under every model, batched with ``rollout``.

    Args:
        family: the body family (state layout, ``frame_skip``).
        models: ``E`` compiled models of the family (one per environment).
        states: ``(M, ds)`` raw states ``qpos ⊕ qvel``.
        actions: ``(M, da)`` actions, inside the control range.
        nthread: rollout threads (default ``os.cpu_count()``).
        chunk_rows: (environment, transition) rows per ``rollout`` call.
        progress: show a ``tqdm.auto`` bar over rows.

    Returns:
        ``(E, M, ds)`` float64 next states; ``[e, m]`` is transition ``m`` replayed under model
        ``e``.

    Raises ``SimulatorResetError`` when MuJoCo reset any row during its step (its warning for
    NaN, inf or huge accelerations, e.g. a state with qvel = 1e9): such a row's "next state"
    would be the reset pose moved a little, finite but meaningless. Resets are found from the
    simulated time, which a reset sets back to zero.
    """
    models, s, a = _check_inputs(family, models, states, actions)
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")
    nthread = int(os.cpu_count() or 1) if nthread is None else int(nthread)
    if nthread < 1:
        raise ValueError(f"nthread must be >= 1, got {nthread}")
    n_env, m = len(models), s.shape[0]
    out = np.empty((n_env, m, family.state_dim))
    if m == 0:
        return out
    x0 = family.to_fullphysics(s)
    k = family.frame_skip
    total = n_env * m


    dt = np.array([mdl.opt.timestep for mdl in models])
    resets: list[tuple[int, int]] = []
    datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    runner = mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0)
    bar = progress_bar(total=total, desc=f"{family.name}: relabel", disable=not progress,
                       leave=False)
    try:
        for start in range(0, total, chunk_rows):
            rows = np.arange(start, min(start + chunk_rows, total))
            env, t = np.divmod(rows, m)
            ctrl = a[t][:, None, :]  # (n, 1, nu): rollout tiles it over the k steps
            traj, _ = runner.rollout([models[e] for e in env], datas, x0[t], ctrl, nstep=k)
            out[env, t] = family.from_fullphysics(traj[:, -1])
            bad = np.abs(traj[:, -1, 0] - k * dt[env]) > 0.5 * dt[env]  # time went back to 0
            resets += list(zip(env[bad].tolist(), t[bad].tolist(), strict=True))
            bar.update(len(rows))
    finally:
        runner.close()
        bar.close()
    if resets:
        raise SimulatorResetError(family.name, resets, total)
    return out


class SimulatorResetError(ValueError):
    """MuJoCo reset the simulation while relabelling some rows (an unstable state).

    Attributes:
        rows: ``[(environment, transition), ...]`` of every reset row.
    """

    def __init__(self, body: str, rows: list[tuple[int, int]], total: int) -> None:
        self.rows = rows
        transitions = sorted({t for _, t in rows})
        super().__init__(
            f"{body}: MuJoCo reset the simulation in {len(rows)} of {total} relabelled rows "
            f"(transitions {transitions[:8]}{' ...' if len(transitions) > 8 else ''}): their "
            "states are unstable (NaN, inf or huge velocities or accelerations), so their next "
            "states would be meaningless. Remove those states; relabelling refuses them.")


def relabel_loop(family: BodyFamily, models: Sequence[mujoco.MjModel], states: np.ndarray,
                 actions: np.ndarray) -> np.ndarray:
    """The plain reference of ``relabel``: a Python loop of ``mj_step``; same shapes, same
    values."""
    models, s, a = _check_inputs(family, models, states, actions)
    out = np.empty((len(models), s.shape[0], family.state_dim))
    resets = []
    for e, model in enumerate(models):
        data = mujoco.MjData(model)
        for t in range(s.shape[0]):
            out[e, t] = family.step_loop(model, s[t], a[t], data)
            if abs(data.time - family.frame_skip * model.opt.timestep) > 0.5 * model.opt.timestep:
                resets.append((e, t))
    if resets:
        raise SimulatorResetError(family.name, resets, len(models) * s.shape[0])
    return out


def random_transitions(family: BodyFamily, n: int, rng: np.random.Generator,
                       path_steps: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """``n`` reachable states ``(n, ds)`` and random actions ``(n, da)``: states along paths of
    uniformly random actions from reset states of the nominal body, ``path_steps`` control steps
    long (Hopper and Humanoid do not fall that early)."""
    model = family.nominal_model
    n_paths = -(-n // path_steps)
    x = family.to_fullphysics(family.initial_states(n_paths, rng))
    span = family.action_high - family.action_low
    ctrl = family.action_low + span * rng.random((n_paths, path_steps, family.action_dim))
    ctrl_k = np.repeat(ctrl, family.frame_skip, axis=1)
    traj, _ = mj_rollout.rollout(model, mujoco.MjData(model), x, ctrl_k)
    states = np.concatenate([x[:, None], traj[:, family.frame_skip - 1:-1:family.frame_skip]], 1)
    states = family.from_fullphysics(states).reshape(-1, family.state_dim)[:n]
    actions = family.action_low + span * rng.random((n, family.action_dim))
    return states, actions
