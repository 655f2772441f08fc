"""What identification can buy on a task: the oracle ceiling.

A context-free model (domain randomisation, DR) predicts one next state per ``(s, a)`` for all
environments; every identification method tries to remove the part of its error that comes from
not knowing the environment. The **oracle** removes all of that part and nothing else:

    oracle(s, a; e) = f_DR(s, a) + [ sim(e; s, a) - mean_{e' in train} sim(e'; s, a) ]

It keeps DR's prediction and adds the exact simulated shift between the test environment ``e``
and the mean of the training environments, for the same ``(s, a)``, from the task's own
simulator with ``e``'s true parameters. What it holds fixed:

* DR's model: its fit of the training environments' mean dynamics, errors included;
* the inputs ``(s, a)`` and the evaluation contexts (it reads none; the same evaluation seed as
  the table's test MSE);
* everything of a transition that is not the environment. Slide Puck, Push Box and the bodies
  are deterministic. On the simulated arm every logged slide is replayed with each training
  object under that slide's own nuisance (true start, executed action, slider start, the cell's
  tilt, the slide's friction scale, restitution and yaw; ``robot.sim.replay_slides``), so the
  shift is "what the object changed in this very slide"; the camera's detection error of the
  end is what is left (``sim_residual_ms``; 0 elsewhere).

Its error is DR's error measured against shifted targets, ``s' - shift``, so it reuses the
table's evaluation exactly (``oracle_mse``). The **ceiling** is ``oracle MSE / DR MSE``: the
share of DR's error left when the environment is known perfectly. ``1 - ceiling`` is what
identification can remove *on top of DR's fit*; a method that also fits the dynamics better
than DR can pass the oracle, so the ceiling measures identification, not the best possible
model. A method's **share of the possible gain** is ``(DR - method) / (DR - oracle)``
(``gain_share``): 100% at the oracle, 0% at DR, negative when it is worse than DR.

The training environments' mean is taken over at most ``max_train_envs`` of them (a fixed
random subset for Slide Puck's 1000); the estimate's own variance then adds about
``mean_bias = mean over (s, a) of Var_e'[sim(e'; s, a)] / n`` to the oracle MSE, recorded too.

Units: squared original units, averaged over transitions and state dimensions, as Table I.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from iida_lite.data.context import ContextDataset
from iida_lite.data.relabel import relabel
from iida_lite.envs import get_task
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES, ROBOT_TASKS
from iida_lite.robot.sim import get_robot_task, replay_slides
from iida_lite.train.loop import per_transition_mse

MAX_TRAIN_ENVS = 100
"""Default cap on the training environments whose mean next state the oracle subtracts."""


def _simulator(task: str):
    """``sim(params (E, dp), states (E, K, ds), actions (E, K, da)) -> (E, K, ds)`` of a
    single-step task (noise-free, the object starting exactly at the recorded state)."""
    engine = get_robot_task() if task in ROBOT_TASKS else get_task(task)

    def sim(params: np.ndarray, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return engine.simulate(params, states, actions).next_states

    return sim


def simulated_next(task: str, params: np.ndarray, states: np.ndarray,
                   actions: np.ndarray) -> np.ndarray:
    """Next states ``(E, M, ds)`` of the ``M`` transitions ``states (M, ds)``, ``actions
    (M, da)`` under each of ``E`` environments ``params (E, dp)`` (physical units), from the
    task's noise-free simulator (bodies: one control step from the full state, ``relabel``)."""
    p = np.asarray(params, dtype=np.float64)
    s = np.asarray(states, dtype=np.float64)
    a = np.asarray(actions, dtype=np.float64)
    if p.ndim != 2 or s.ndim != 2 or a.ndim != 2 or s.shape[0] != a.shape[0]:
        raise ValueError(f"need params (E, dp), states (M, ds), actions (M, da); got "
                         f"{p.shape}, {s.shape}, {a.shape}")
    if task in BODIES:
        family = get_body(task)
        return relabel(family, family.build_models(p), s, a)
    sim = _simulator(task)
    n = p.shape[0]
    return sim(p, np.broadcast_to(s, (n, *s.shape)).copy(),
               np.broadcast_to(a, (n, *a.shape)).copy())


def environment_shift(task: str, train: ContextDataset, test: ContextDataset,
                      max_train_envs: int = MAX_TRAIN_ENVS, seed: int = 0) -> dict[str, Any]:
    """The oracle's correction of every test transition.

    Returns:
        ``{"shift" (M, ds): sim(e; s, a) - mean over training environments, "sim_residual_ms":
        mean squared (s' - sim(e; s, a)) (what the true parameters do not predict), "mean_bias":
        the training mean's estimation variance (see the module docstring), "n_train_envs"}``.
    """
    if train.params is None or test.params is None:
        raise ValueError("the oracle needs the true environment parameters of both splits; "
                         "a real arm's log has none")
    n_train = train.params.shape[0]
    pick = np.arange(n_train)
    if n_train > max_train_envs:
        pick = np.sort(np.random.default_rng([seed, 0xCE11]).choice(n_train, max_train_envs,
                                                                    replace=False))
    s = test.states.astype(np.float64)
    a = test.actions.astype(np.float64)
    y = test.next_states.astype(np.float64)
    if task in BODIES:  # relabelled: every test environment's block holds the same (s, a)
        n_env = test.n_envs
        m = test.n_transitions // n_env
        order = np.argsort(test.env_ids, kind="stable")
        blocks = s[order].reshape(n_env, m, -1)
        if test.n_transitions % n_env or not np.array_equal(
                blocks, np.broadcast_to(blocks[:1], blocks.shape)):
            raise ValueError("a body's test split must be relabelled (the same (s, a) in every "
                             "environment's block)")
        train_next = simulated_next(task, train.params[pick], blocks[0], a[order][:m])
        mean = np.empty_like(y)
        mean[order] = np.tile(train_next.mean(axis=0), (n_env, 1))
        spread = np.tile(train_next.var(axis=0, ddof=1), (n_env, 1)) if pick.size > 1 else 0 * y
        test_sim = y  # the split itself is the exact simulation
    elif task in ROBOT_TASKS:  # the very slides, replayed with the training objects
        log = test.meta.get("log")
        rep = replay_slides(log, train.params[pick], split=test.meta.get("split"))
        if not np.allclose(rep["starts"], s, rtol=0, atol=1e-6):  # float32 storage
            raise ValueError(f"{log}: the replayed slides are not the test split's transitions")
        train_next = rep["ends"]
        mean = train_next.mean(axis=0)
        spread = train_next.var(axis=0, ddof=1) if pick.size > 1 else np.zeros_like(y)
        if not np.allclose(rep["own_ends"], rep["true_ends"], rtol=0, atol=1e-6):
            raise ValueError(f"{log}: replaying the slides with their own objects does not give "
                             "the logged ends; the log was made by another simulator")
        test_sim = rep["true_ends"]
    else:
        train_next = simulated_next(task, train.params[pick], s, a)
        mean = train_next.mean(axis=0)
        spread = train_next.var(axis=0, ddof=1) if pick.size > 1 else np.zeros_like(y)
        test_sim = _simulator(task)(test.params[test.env_ids].copy(),
                                    s[:, None, :].copy(), a[:, None, :].copy())[:, 0]
    return {"shift": test_sim - mean, "sim_residual_ms": float(((y - test_sim) ** 2).mean()),
            "mean_bias": float(np.mean(spread) / pick.size), "n_train_envs": int(pick.size)}


def oracle_dataset(test: ContextDataset, shift: np.ndarray) -> ContextDataset:
    """``test`` with targets ``s' - shift``: DR's error on it is the oracle's error on ``test``."""
    shift = np.asarray(shift, dtype=np.float64)
    if shift.shape != test.next_states.shape:
        raise ValueError(f"shift must have the test targets' shape {test.next_states.shape}; "
                         f"got {shift.shape}")
    targets = (test.next_states.astype(np.float64) - shift).astype(test.next_states.dtype)
    return dataclasses.replace(test, next_states=targets, _cache={})


def oracle_mse(model: Any, test: ContextDataset, shift: np.ndarray, n_context: int,
               seed: int) -> float:
    """Test MSE of the oracle built on the context-free ``model`` (same contexts and units as
    ``train.loop.evaluate`` with ``seed``)."""
    if model.uses_context:
        raise ValueError("the oracle keeps a context-free (DR) model's prediction; got a model "
                         "that reads its context")
    return float(per_transition_mse(model, oracle_dataset(test, shift), n_context,
                                    seed=seed).mean())


def gain_share(dr: float, oracle: float, method: float) -> float:
    """Share of the possible gain a method reached: ``(dr - method) / (dr - oracle)`` (1 at the
    oracle, 0 at DR; NaN when the oracle gains nothing)."""
    room = dr - oracle
    return float((dr - method) / room) if room > 0 else float("nan")
