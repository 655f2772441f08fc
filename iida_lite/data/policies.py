"""The behaviour policy of the multi-step data: a linear feedback policy trained by ARS.

The paper collects its paths with a Soft Actor-Critic policy (the original code: an NPG linear
policy for Hopper and Swimmer, an unshipped SAC checkpoint for Humanoid). Here every body gets a
**linear policy on the normalised Gymnasium observation**,

    a = clip(W (o - mu) / sigma, ctrl range),

trained on the nominal body by **Augmented Random Search** (Mania, Guy, Recht 2018, "V2-t":
observation normalisation and the top-b directions) -- feasible on a laptop CPU, and our own
code. Each ARS iteration perturbs ``W`` along ``N`` random directions ``±nu delta_k``, runs the
``2N`` episodes side by side (one ``mujoco.rollout`` call per control step for the whole batch;
the ``frame_skip`` physics steps run inside it), and moves ``W`` along the best ``b`` directions:

    W <- W + alpha / (b sigma_R) sum_k (R+_k - R-_k) delta_k.

The reward is Gymnasium v5's, computed from the raw states (forward velocity of the root's
x position, control cost, healthy bonus where the body keeps it; see ``TRAIN_CONFIGS``).

**Humanoid.** ARS did not find a gait within a CPU budget (see ``TRAIN_CONFIGS``), so its policy
is the fixed linear part alone: an **LQR balance controller** around a static standing pose
(``standing_pose``: inverse dynamics with no force on the unactuated root; ``linearise``: finite
differences of one control step; ``lqr_gain``: the discrete Riccati equation), rewritten as a
linear map of the observation (``lqr_prior``). The Humanoid therefore stands and sways under the
exploration noise instead of walking -- a documented departure from the paper's SAC runner.
The shipped ``humanoid.json`` was made when ``lqr_gain`` iterated the Riccati recursion to a
tolerance; SciPy's exact solver gives a gain that differs by 0.08% of its largest entry. The file
is kept as made, so that every shipped Humanoid dataset and result stays reproducible.

Data collection (``collect_paths``) adds Gaussian exploration noise to the actions and starts
every path from Gymnasium's reset noise, so the data cover more than one orbit. Paths last at most
1000 control steps and stop at the first unhealthy state for Hopper and Humanoid (the transition
into it is kept, as in Gymnasium).

The trained weights ship in ``data/policies/<body>.json`` (13-67 kB) together with the exact
command that produced them (``python -m iida_lite.data.policies --body hopper``), the training time
and the coverage statistics of evaluation paths.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from iida_lite.envs.bodies import BodyFamily, get_body
from iida_lite.io import write_json
from iida_lite.paths import DATA_DIR

POLICY_DIR = DATA_DIR / "policies"

ACTION_NOISE: dict[str, float] = {"hopper": 0.05, "swimmer": 0.1, "humanoid": 0.1}
"""Std of the exploration noise of data collection per body, as a fraction of the control
half-range (Hopper's ARS gait falls within ~130 steps at 0.1, lasts ~850 steps at 0.05)."""


@dataclass(frozen=True)
class PolicyTrainConfig:
    """ARS hyper-parameters of one body.

    Attributes:
        iterations: ARS updates.
        n_directions: ``N`` random directions per update (``2N`` episodes).
        top_directions: ``b`` best directions used in the update.
        step_size: ``alpha``.
        noise: ``nu``, the exploration std of the weights.
        horizon: episode cap in control steps during training.
        forward_weight, ctrl_cost, healthy_reward: Gymnasium v5 reward terms; ``healthy_reward``
            is 0 where ARS's "shift" removes the alive bonus (Hopper) so that standing still does
            not pay.
        common_start: all ``2N`` episodes of an iteration start from one reset state (less
            variance in the ranking of directions); otherwise each ``±delta`` pair has its own.
        lqr_prior: add a fixed LQR balance controller around a standing pose (``lqr_prior``;
            Humanoid) to the learned linear map.
        seed: training seed.
    """

    iterations: int
    n_directions: int
    top_directions: int
    step_size: float
    noise: float
    horizon: int
    forward_weight: float
    ctrl_cost: float
    healthy_reward: float
    common_start: bool = False
    lqr_prior: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.top_directions <= self.n_directions:
            raise ValueError(f"need 1 <= top_directions <= n_directions, got "
                             f"{self.top_directions}, {self.n_directions}")
        if self.iterations < 0 or self.horizon < 1:
            raise ValueError("iterations must be >= 0 and horizon >= 1")


TRAIN_CONFIGS: dict[str, PolicyTrainConfig] = {
    "swimmer": PolicyTrainConfig(iterations=60, n_directions=4, top_directions=2, step_size=0.02,
                           noise=0.01, horizon=500, forward_weight=1.0, ctrl_cost=1e-4,
                           healthy_reward=0.0),
    "hopper": PolicyTrainConfig(iterations=400, n_directions=8, top_directions=4, step_size=0.01,
                          noise=0.025, horizon=1000, forward_weight=1.0, ctrl_cost=1e-3,
                          healthy_reward=0.0),
    "humanoid": PolicyTrainConfig(iterations=0, n_directions=16, top_directions=8, step_size=0.02,
                            noise=0.02, horizon=400, forward_weight=1.25, ctrl_cost=0.1,
                            healthy_reward=5.0, lqr_prior=True),
}
"""Default settings per body (ARS: Mania et al. 2018 Table 9 where affordable on 2 CPU cores).

The Humanoid runs 0 ARS iterations: its policy is the LQR balance prior alone. ARS from scratch
(150 iterations x 32 episodes) kept it up for only ~55 control steps, ARS on a joint-PD prior for
~95, and ARS on top of the LQR prior made it fall (the perturbations of ``W`` upset the
high-gain balance); the LQR alone kept 9 of 10 evaluation paths up for the full 1000 steps
under the collection noise (mean length 924).
"""


@dataclass(frozen=True)
class LinearPolicy:
    """``a = clip(K o + c + W (o - mu) / sigma)`` on the Gymnasium observation ``o`` of a body.

    ``W`` is learned by ARS; ``K, c`` are a fixed linear prior (zero for Hopper and Swimmer; for
    Humanoid an LQR controller balancing a standing pose, see ``lqr_prior``).

    Attributes:
        body: the body's name.
        weights: ``W``, ``(da, do)``.
        obs_mean, obs_std: ``(do,)`` observation normalisation.
        base_weights: ``K``, ``(da, do)``, or None for zero.
        base_bias: ``c``, ``(da,)``, or None for zero.
        info: how the policy was made (command, training time, settings, learning curve...).
    """

    body: str
    weights: np.ndarray
    obs_mean: np.ndarray
    obs_std: np.ndarray
    base_weights: np.ndarray | None = None
    base_bias: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def prior(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, c)`` with zeros where unset."""
        da, do = self.weights.shape
        k = np.zeros((da, do)) if self.base_weights is None else self.base_weights
        c = np.zeros(da) if self.base_bias is None else self.base_bias
        return k, c

    def actions(self, family: BodyFamily, states: np.ndarray) -> np.ndarray:
        """Clipped actions ``(n, da)`` for raw states ``(n, ds)`` (no exploration noise)."""
        obs = family.observation(states)
        k, c = self.prior()
        a = obs @ k.T + c + ((obs - self.obs_mean) / self.obs_std) @ self.weights.T
        return np.clip(a, family.action_low, family.action_high)

    def save(self, path: str | Path) -> Path:
        """Write JSON (weights as nested lists)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        k, c = self.prior()
        blob = {"body": self.body, "kind": "linear-ars", "weights": self.weights.tolist(),
                "obs_mean": self.obs_mean.tolist(), "obs_std": self.obs_std.tolist(),
                "base_weights": k.tolist(), "base_bias": c.tolist(), "info": self.info}
        return write_json(path, blob)

    @classmethod
    def load(cls, path: str | Path) -> LinearPolicy:
        blob = json.loads(Path(path).read_text())
        arr = (lambda key: None if blob.get(key) is None  # noqa: E731
               else np.asarray(blob[key], dtype=np.float64))
        return cls(blob["body"], arr("weights"), arr("obs_mean"), arr("obs_std"),
                   arr("base_weights"), arr("base_bias"), blob.get("info", {}))


def policy_path(body: str) -> Path:
    """Where the shipped policy of ``body`` lives (``data/policies/<body>.json``)."""
    family = get_body(body)  # unknown names raise KeyError listing the allowed ones
    return POLICY_DIR / f"{family.policy_body or body}.json"


def load_policy(body: str) -> LinearPolicy:
    """The shipped policy of ``body``; ``FileNotFoundError`` says how to train it."""
    path = policy_path(body)
    if not path.exists():
        raise FileNotFoundError(f"no behaviour policy at {path}; train it with "
                                f"`python -m iida_lite.data.policies --body {body}`")
    policy = LinearPolicy.load(path)
    family = get_body(body)
    do = family.observation(np.zeros(family.state_dim)).shape[-1]
    if policy.weights.shape != (family.action_dim, do):
        raise ValueError(f"{path}: weights of shape {policy.weights.shape}, expected "
                         f"({family.action_dim}, {do})")
    return policy


# ===================================================================== batched episodes
@dataclass(frozen=True)
class Paths:
    """Transitions of ``P`` paths, concatenated path after path (``N`` rows in all).

    Attributes:
        states, next_states: ``(N, ds)`` raw states ``qpos ⊕ qvel`` (nominal body).
        actions: ``(N, da)`` actions actually applied (noise included, clipped).
        path_index: ``(N,)`` path of every row; rows of a path are in time order.
        lengths: ``(P,)`` transitions per path.
        terminated: ``(P,)`` True where the path ended unhealthy (before the cap).
        returns: ``(P,)`` training reward summed along each path.
    """

    states: np.ndarray
    actions: np.ndarray
    next_states: np.ndarray
    path_index: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray
    returns: np.ndarray

    @property
    def n_paths(self) -> int:
        return int(self.lengths.size)


def run_episodes(family: BodyFamily, weights: np.ndarray, obs_mean: np.ndarray,
                 obs_std: np.ndarray, init_states: np.ndarray, max_steps: int,
                 reward: PolicyTrainConfig | None = None, action_noise: float = 0.0,
                 rng: np.random.Generator | None = None, record: bool = False,
                 nthread: int | None = None,
                 prior: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
    """Run ``B`` closed-loop episodes of linear policies side by side on the nominal body.

    One ``rollout`` call per control step advances every active episode by ``frame_skip``
    physics steps; episodes of terminating bodies stop at their first unhealthy state.

    Args:
        weights: ``(B, da, do)`` one weight matrix per episode (or ``(da, do)`` for all).
        obs_mean, obs_std: ``(do,)`` normalisation.
        init_states: ``(B, ds)`` initial raw states.
        max_steps: cap in control steps.
        reward: reward terms (default: the body's ``TRAIN_CONFIGS`` entry).
        action_noise: std of Gaussian action noise as a fraction of the control half-range.
        rng: generator of the action noise (needed when ``action_noise > 0``).
        record: also return the transitions as ``Paths``.
        prior: fixed ``(K (da, do), c (da,))`` added to every episode's action (default zero).

    Returns:
        ``{"returns" (B,), "lengths" (B,), "terminated" (B,), "obs_sum" (do,),
        "obs_sumsq" (do,), "obs_count", "paths": Paths or None}``.
    """
    cfg = reward or TRAIN_CONFIGS[family.policy_body or family.name]
    x = family.to_fullphysics(family.validate_states(init_states))
    n = x.shape[0]
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim == 2:
        w = np.broadcast_to(w, (n, *w.shape))
    if w.shape[0] != n:
        raise ValueError(f"weights must have one matrix per episode ({n}); got {w.shape}")
    if action_noise > 0 and rng is None:
        raise ValueError("action_noise > 0 needs an rng")
    model = family.nominal_model
    k = family.frame_skip
    half = 0.5 * (family.action_high - family.action_low)
    nthread = int(os.cpu_count() or 1) if nthread is None else int(nthread)
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    runner = mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    terminated = np.zeros(n, dtype=bool)
    active = np.arange(n)
    do = obs_mean.shape[0]
    obs_sum, obs_sumsq, obs_count = np.zeros(do), np.zeros(do), 0
    rec_s, rec_a, rec_s2, rec_p = [], [], [], []
    try:
        for _ in range(max_steps):
            if active.size == 0:
                break
            s = x[active, 1:]
            obs = family.observation(s)
            obs_sum += obs.sum(0)
            obs_sumsq += (obs * obs).sum(0)
            obs_count += obs.shape[0]
            a = np.einsum("bij,bj->bi", w[active], (obs - obs_mean) / obs_std)
            if prior is not None:
                a += obs @ prior[0].T + prior[1]
            if action_noise > 0:
                a = a + action_noise * half * rng.standard_normal(a.shape)
            a = np.clip(a, family.action_low, family.action_high)
            traj, _ = runner.rollout(model, datas, x[active], a[:, None, :], nstep=k)
            x_new = traj[:, -1]
            s_new = x_new[:, 1:]
            fwd = (family.forward_position(s_new) - family.forward_position(s)) / family.dt
            healthy = family.healthy(s_new)
            r = cfg.forward_weight * fwd - cfg.ctrl_cost * np.sum(a * a, axis=1)
            r += cfg.healthy_reward * healthy
            returns[active] += r
            lengths[active] += 1
            if record:
                rec_s.append(s)
                rec_a.append(a)
                rec_s2.append(s_new)
                rec_p.append(active)
            x[active] = x_new
            if family.terminates:
                terminated[active[~healthy]] = True
                active = active[healthy]
    finally:
        runner.close()
    paths = None
    if record:
        p = np.concatenate(rec_p) if rec_p else np.zeros(0, dtype=np.int64)
        order = np.argsort(p, kind="stable")  # path after path, time order kept
        cat = (lambda parts, d: np.concatenate(parts)[order] if parts  # noqa: E731
               else np.zeros((0, d)))
        paths = Paths(cat(rec_s, family.state_dim), cat(rec_a, family.action_dim),
                      cat(rec_s2, family.state_dim), p[order], lengths.copy(),
                      terminated.copy(), returns.copy())
    return {"returns": returns, "lengths": lengths, "terminated": terminated,
            "obs_sum": obs_sum, "obs_sumsq": obs_sumsq, "obs_count": obs_count, "paths": paths}


def collect_paths(family: BodyFamily, policy: LinearPolicy, n_paths: int, seed: int,
                  max_steps: int | None = None, action_noise: float | None = None,
                  nthread: int | None = None) -> Paths:
    """``n_paths`` behaviour paths on the nominal body, from Gymnasium reset states, with
    exploration noise (default ``ACTION_NOISE[body]``); at most ``max_steps`` (default 1000)
    control steps each."""
    if action_noise is None:
        action_noise = ACTION_NOISE[family.policy_body or family.name]
    if n_paths < 0:
        raise ValueError(f"n_paths must be >= 0, got {n_paths}")
    if policy.body != (family.policy_body or family.name):
        raise ValueError(f"policy of {policy.body!r} used for body {family.name!r}")
    steps = family.max_path_steps if max_steps is None else int(max_steps)
    if not 1 <= steps <= family.max_path_steps:
        raise ValueError(f"max_steps must lie in [1, {family.max_path_steps}], got {steps}")
    rng_init, rng_noise = (np.random.default_rng(s)
                           for s in np.random.SeedSequence([seed, 0xB0D7]).spawn(2))
    init = family.initial_states(n_paths, rng_init)
    out = run_episodes(family, policy.weights, policy.obs_mean, policy.obs_std, init, steps,
                       action_noise=action_noise, rng=rng_noise, record=True, nthread=nthread,
                       prior=policy.prior())
    return out["paths"]


def coverage(family: BodyFamily, paths: Paths) -> dict[str, Any]:
    """State-coverage statistics of ``paths``.

    Returns a dict with ``n_paths``, ``n_transitions``, path ``length_mean/min/max``,
    ``terminated_fraction``, ``forward_distance_mean/std/min/max`` (m; root x at the end minus
    the start), ``forward_velocity_mean`` (m/s), and per state coordinate ``state_std``,
    ``state_min``, ``state_max`` (dicts keyed by state name).
    """
    if paths.n_paths == 0:
        raise ValueError("no paths")
    starts = np.concatenate([[0], np.cumsum(paths.lengths)[:-1]])
    ends = starts + paths.lengths - 1
    x0 = family.forward_position(paths.states[starts])
    x1 = family.forward_position(paths.next_states[ends])
    dist = x1 - x0
    vel = dist / (paths.lengths * family.dt)
    s = paths.states
    names = family.state_names
    return {
        "n_paths": paths.n_paths,
        "n_transitions": int(paths.lengths.sum()),
        "length_mean": float(paths.lengths.mean()),
        "length_min": int(paths.lengths.min()),
        "length_max": int(paths.lengths.max()),
        "terminated_fraction": float(paths.terminated.mean()),
        "forward_distance_mean": float(dist.mean()),
        "forward_distance_std": float(dist.std()),
        "forward_distance_min": float(dist.min()),
        "forward_distance_max": float(dist.max()),
        "forward_velocity_mean": float(vel.mean()),
        "return_mean": float(paths.returns.mean()),
        "state_std": dict(zip(names, np.round(s.std(0), 5).tolist(), strict=True)),
        "state_min": dict(zip(names, np.round(s.min(0), 5).tolist(), strict=True)),
        "state_max": dict(zip(names, np.round(s.max(0), 5).tolist(), strict=True)),
    }
