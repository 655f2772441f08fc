"""Open-loop multi-step prediction (beyond the paper): roll a one-step model forward ``k`` steps.

The paper scores one-step predictions only. A model used for planning is chained: from a test
state ``s_t`` it predicts ``s_{t+1}``, feeds that back in with the next stored action, and so on.
Errors compound, and a model that identified the environment well should drift more slowly.

For a relabelled multi-step dataset (rows environment by environment, then path by path in time
order; ``meta["path_lengths"]``), ``open_loop_error`` picks start points on the stored paths, takes
the next ``horizon`` actions of the path, simulates the *true* trajectory of that environment with
``mujoco.rollout`` (its own compiled model, from the same start state), and compares it with the
model's chained predictions given ``n_context`` context points of that environment.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout

from iida_lite.data.context import ContextBatch, ContextDataset
from iida_lite.data.policies import policy_data_label
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.style import count, method_color, method_label

Predictor = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def true_rollouts(family, model: mujoco.MjModel, states: np.ndarray,
                  actions: np.ndarray) -> np.ndarray:
    """True trajectories of one environment.

    Args:
        family: the ``BodyFamily`` (state layout, ``frame_skip``).
        model: that environment's compiled model.
        states: ``(n, ds)`` raw start states ``qpos ⊕ qvel``.
        actions: ``(n, H, da)`` actions, each held for ``frame_skip`` physics steps.

    Returns:
        ``(n, H, ds)``: the raw state after each of the ``H`` control steps.
    """
    states = family.validate_states(states)
    actions = np.asarray(actions, dtype=np.float64)
    if actions.ndim != 3 or actions.shape[0] != states.shape[0]:
        raise ValueError(f"actions must have shape (n, H, da) with n={states.shape[0]}; got "
                         f"{actions.shape}")
    k = family.frame_skip
    ctrl = np.repeat(actions, k, axis=1)  # (n, H * k, da)
    traj, _ = mj_rollout.rollout(model, mujoco.MjData(model), family.to_fullphysics(states),
                                 ctrl)
    return family.from_fullphysics(traj[:, k - 1::k])


def _path_starts(dataset: ContextDataset, horizon: int) -> list[tuple[int, int]]:
    """(offset inside an environment's rows, remaining length) of every path."""
    lengths = dataset.meta.get("path_lengths")
    if not lengths:
        raise ValueError("the dataset has no meta['path_lengths']: open-loop evaluation needs a "
                         "multi-step dataset built by iida_lite.data.multi_step")
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    return [(int(o), int(n)) for o, n in zip(offsets, lengths, strict=True) if n > horizon]


def open_loop_error(predict: Predictor, family, dataset: ContextDataset, horizon: int = 20,
                    n_starts: int = 16, n_context: int = 32, seed: int = 0,
                    envs: list[int] | None = None) -> np.ndarray:
    """Mean squared error of chained predictions after 1..``horizon`` steps.

    Args:
        predict: a ``DynamicsModel`` (called through ``predict``, with the environment's true
            parameters for explicit identification), or any callable
            ``(s (B, ds), a (B, da), context (B, N, c)) -> s' (B, ds)`` in original units.
        family: the dataset's ``BodyFamily``.
        dataset: a relabelled multi-step dataset with true ``params``.
        horizon: number of chained steps ``H``.
        n_starts: start points per environment.
        n_context: context points drawn (without replacement) from that environment.
        seed: start points and contexts.
        envs: environments to use (default: all).

    Returns:
        ``(H,)``: MSE over starts, environments and state dimensions after ``k = 1..H`` steps.
    """
    if dataset.params is None:
        raise ValueError("open-loop evaluation needs the true parameters (dataset.params) to "
                         "simulate the reference trajectories")
    if horizon < 1 or n_starts < 1:
        raise ValueError(f"horizon and n_starts must be >= 1; got {horizon}, {n_starts}")
    paths = _path_starts(dataset, horizon)
    if not paths:
        raise ValueError(f"no path is longer than the horizon {horizon}")
    rng = np.random.default_rng(seed)
    per_env = int(sum(dataset.meta["path_lengths"]))
    envs = list(range(dataset.n_envs)) if envs is None else list(envs)
    errors = []
    for e in envs:
        base = e * per_env
        pick = rng.integers(0, len(paths), size=n_starts)
        rows = np.array([base + paths[p][0] + rng.integers(0, paths[p][1] - horizon)
                         for p in pick])
        s0 = dataset.states[rows].astype(np.float64)
        acts = np.stack([dataset.actions[r:r + horizon] for r in rows]).astype(np.float64)
        truth = true_rollouts(family, family.build_model(dataset.params[e]), s0, acts)
        ctx = torch.as_tensor(dataset.env_context(e, n_context, 1, rng)).expand(n_starts, -1, -1)
        params = torch.tensor(dataset.params[e], dtype=torch.float32).expand(n_starts, -1)
        s = torch.as_tensor(s0, dtype=torch.float32)
        preds = []
        with torch.no_grad():
            for k in range(horizon):
                a = torch.as_tensor(acts[:, k], dtype=torch.float32)
                if isinstance(predict, DynamicsModel):  # explicit ID gets the true parameters
                    s = predict.predict(ContextBatch(s, a, s, ctx, torch.full((n_starts,), e),
                                                     params))
                else:
                    s = predict(s, a, ctx)
                preds.append(s.double().numpy())
        errors.append(((np.stack(preds, axis=1) - truth) ** 2).mean(axis=(0, 2)))
    return np.mean(errors, axis=0)


def plot_open_loop(ax, res: dict) -> None:
    """Open-loop MSE against the number of chained steps, one fixed colour per method: the mean
    over seeds, the band between the best and worst seed; log scale. The title names whose
    data the curves rest on where that needs saying (``data.policies.policy_data_label``)."""
    from matplotlib.ticker import MaxNLocator


    k = np.arange(1, res["config"]["horizon"] + 1)
    for method, per_seed in res["curves"].items():
        arr = np.asarray(per_seed)
        if arr.size == 0:
            continue
        ax.plot(k, arr.mean(0), marker="o", ms=3, color=method_color(method),
                label=method_label(method))
        if len(arr) > 1:
            ax.fill_between(k, arr.min(0), arr.max(0), color=method_color(method), alpha=0.15)
    n = max(len(v) for v in res["curves"].values())
    data = policy_data_label(res["config"]["task"], res["config"].get("policy", "linear"))
    data = f", {data}" if data else ""  # whose paths, where a body has two policies' data
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(yscale="log", xlabel="steps predicted open loop $k$",
           ylabel="MSE of $s_{t+k}$ (mixed units)",
           title=f"{res['config']['task']} ({res['config']['scale']} scale, "
                 f"{count(n, 'seed')}{data})")
    # the legend above the curves: a third more height (log axis) kept free for it
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi * (hi / lo) ** 0.35)
    ax.legend(fontsize=7, loc="upper left", ncols=2)
