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
command that produced them (``python -m iida_lite policy --body hopper``), the training time
and the coverage statistics of evaluation paths.

**Soft Actor-Critic (the paper's runner).** ``MLPPolicy`` is the deterministic actor of a SAC
agent trained by stable-baselines3 on the nominal body (``iida_lite.data.sac``; ``python -m
iida_lite policy --body humanoid --algo sac``), rolled out here in NumPy: two ReLU layers and a
``tanh`` squashed to the control range. It ships as ``data/policies/<body>-sac.npz`` (weights) and
``<body>-sac.json`` (a manifest: algorithm, library version, settings, learning curve, measured
forward velocity, command and the sha256 of the ``.npz``); ``load_policy(body, "sac")`` reads it.
``collect_paths`` rolls out either kind. ``load_policy(body)`` still returns the linear policy:
the shipped datasets and results were collected with it.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from iida_lite.checks import UnknownNameError, choice
from iida_lite.envs.bodies import BodyFamily, get_body
from iida_lite.envs.body_env import evaluate
from iida_lite.io import atomic_path, library_versions, read_json, sha256_file, write_json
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


MLP_KIND = "mlp-sac"
"""``kind`` of an ``MLPPolicy`` manifest (a ``LinearPolicy`` file has ``"linear-ars"``)."""


MLP_ARRAYS: tuple[str, ...] = ("W1", "b1", "W2", "b2", "W3", "b3")
"""Names of an ``MLPPolicy``'s arrays (layer ``i``: weight ``Wi (out, in)``, bias ``bi (out,)``)."""


@dataclass(frozen=True)
class MLPPolicy:
    """The deterministic actor of a Soft Actor-Critic agent on the observation ``o`` of a body:

        h = relu(W1 o + b1),  h = relu(W2 h + b2),  mu = W3 h + b3,
        a = low + (tanh(mu) + 1) / 2 (high - low),

    which is stable-baselines3's ``SAC.predict(o, deterministic=True)`` (the mean of the squashed
    Gaussian, rescaled from ``[-1, 1]`` to the control range), here in float64 NumPy.

    Attributes:
        body: the body's name.
        arrays: ``W1 (h1, do)``, ``b1 (h1,)``, ``W2 (h2, h1)``, ``b2 (h2,)``, ``W3 (da, h2)``,
            ``b3 (da,)`` (float64, read-only copies; SB3's default ``h1 = h2 = 256``).
        action_low, action_high: ``(da,)`` the control range the ``tanh`` is mapped onto.
        info: how the policy was made (algorithm, settings, learning curve, command...).
    """

    body: str
    arrays: dict[str, np.ndarray]
    action_low: np.ndarray
    action_high: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if set(self.arrays) != set(MLP_ARRAYS):
            raise ValueError(f"MLPPolicy needs the arrays {list(MLP_ARRAYS)}; got "
                             f"{sorted(self.arrays)}")
        arrays = {}
        for name in MLP_ARRAYS:
            a = np.array(self.arrays[name], dtype=np.float64)  # a copy
            if not np.all(np.isfinite(a)):
                raise ValueError(f"MLPPolicy array {name} is not finite")
            a.setflags(write=False)
            arrays[name] = a
        want = {"W1": 2, "b1": 1, "W2": 2, "b2": 1, "W3": 2, "b3": 1}
        bad = {n: arrays[n].shape for n in MLP_ARRAYS if arrays[n].ndim != want[n]}
        if bad:
            raise ValueError(f"MLPPolicy: weights must be matrices and biases vectors; got {bad}")
        w1, w2, w3 = arrays["W1"], arrays["W2"], arrays["W3"]
        chain = (w2.shape[1] == w1.shape[0] and w3.shape[1] == w2.shape[0]
                 and all(arrays[f"b{i}"].shape == (w.shape[0],)
                         for i, w in enumerate((w1, w2, w3), start=1)))
        if not chain:
            shapes = {n: arrays[n].shape for n in MLP_ARRAYS}
            raise ValueError(f"MLPPolicy: layer shapes do not chain: {shapes}")
        low = np.array(self.action_low, dtype=np.float64)
        high = np.array(self.action_high, dtype=np.float64)
        if low.shape != (w3.shape[0],) or high.shape != low.shape or not np.all(low < high):
            raise ValueError(f"MLPPolicy: action_low/high must be ({w3.shape[0]},) with low < "
                             f"high; got {low.shape}, {high.shape}")
        for a in (low, high):
            a.setflags(write=False)
        object.__setattr__(self, "arrays", arrays)
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)

    @property
    def obs_dim(self) -> int:
        """``do``, the observation size."""
        return int(self.arrays["W1"].shape[1])

    @property
    def action_dim(self) -> int:
        """``da``, the action size."""
        return int(self.arrays["W3"].shape[0])

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions ``(n, da)`` (control units, inside the range) for observations
        ``(n, do)`` (any leading shape works)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (self.obs_dim,):
            raise ValueError(f"observations must be (..., {self.obs_dim}); got {o.shape}")
        w = self.arrays
        h = np.maximum(o @ w["W1"].T + w["b1"], 0.0)
        h = np.maximum(h @ w["W2"].T + w["b2"], 0.0)
        squashed = np.tanh(h @ w["W3"].T + w["b3"])
        return self.action_low + 0.5 * (squashed + 1.0) * (self.action_high - self.action_low)

    def actions(self, family: BodyFamily, states: np.ndarray) -> np.ndarray:
        """Actions ``(n, da)`` for raw states ``(n, ds)`` (no exploration noise)."""
        return self.act(family.observation(states))

    def save(self, path: str | Path) -> Path:
        """Write the weights to ``<stem>.npz`` and a JSON manifest to ``<stem>.json`` (``path``
        may name either, or the stem); returns the manifest's path.

        The ``.npz`` is written with fixed zip timestamps, so equal weights give equal bytes; the
        manifest records its name, sha256 and array shapes (``load`` checks them)."""
        manifest, npz = _mlp_paths(path)
        _write_npz(npz, self.arrays)
        blob = {"body": self.body, "kind": MLP_KIND,
                "weights": {"file": npz.name, "sha256": sha256_file(npz),
                            "shapes": {n: list(self.arrays[n].shape) for n in MLP_ARRAYS}},
                "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
                "info": self.info}
        return write_json(manifest, blob)

    @classmethod
    def load(cls, path: str | Path) -> MLPPolicy:
        """Read a policy written by ``save`` (``path``: the manifest, the ``.npz`` or the stem).

        Raises ``FileNotFoundError`` for a missing file and ``ValueError`` when the manifest is
        not an MLP policy's, the ``.npz`` does not have the sha256 the manifest records (changed
        or damaged since the export) or its arrays do not have the recorded shapes."""
        manifest, _ = _mlp_paths(path)
        blob = read_json(manifest, "behaviour policy")
        if not isinstance(blob, dict) or blob.get("kind") != MLP_KIND:
            kind = blob.get("kind") if isinstance(blob, dict) else None
            raise ValueError(f"{manifest} is not an MLP policy manifest (kind {kind!r}, "
                             f"expected {MLP_KIND!r})")
        weights = blob["weights"]
        npz = manifest.parent / weights["file"]
        if not npz.exists():
            raise FileNotFoundError(f"{manifest} names the weights {npz}, which do not exist")
        have = sha256_file(npz)
        if have != weights["sha256"]:
            raise ValueError(f"{npz}: sha256 {have} does not match {weights['sha256']} recorded "
                             f"in {manifest.name} (the weights changed or were damaged after "
                             "the export; export the policy again)")
        with np.load(npz, allow_pickle=False) as z:
            arrays = {n: z[n] for n in z.files}
        shapes = {n: list(a.shape) for n, a in arrays.items()}
        if shapes != weights["shapes"]:
            raise ValueError(f"{npz}: arrays {shapes} do not have the shapes "
                             f"{weights['shapes']} recorded in {manifest.name}")
        return cls(blob["body"], arrays, np.asarray(blob["action_low"]),
                   np.asarray(blob["action_high"]), blob.get("info", {}))


BehaviourPolicy = LinearPolicy | MLPPolicy
"""Either kind of behaviour policy (both have ``body``, ``info`` and ``actions``)."""


def _mlp_paths(path: str | Path) -> tuple[Path, Path]:
    """``(manifest .json, weights .npz)`` of an ``MLPPolicy`` named by either file or the stem."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    return stem.with_name(stem.name + ".json"), stem.with_name(stem.name + ".npz")


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` with fixed member timestamps (equal arrays, equal bytes under one
    zlib), written atomically."""
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w") as zf:
        for name in MLP_ARRAYS:
            member = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            member.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(member, "w") as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(arrays[name]),
                                          allow_pickle=False)


POLICY_VARIANTS: dict[str, str] = {"linear": "{body}.json", "sac": "{body}-sac.json"}
"""Behaviour-policy files per variant under ``data/policies/``: ``"linear"`` (the ARS/LQR
``LinearPolicy`` every shipped dataset was collected with; the default) and ``"sac"`` (the
``MLPPolicy`` manifest of a Soft Actor-Critic actor, ``iida_lite.data.sac``)."""
POLICY_DATA_LABELS: dict[str, str] = {"linear": "standing-policy data", "sac": "SAC-policy data"}
"""How a body's data were collected, named wherever results of a ``TWO_POLICY_BODIES`` body
are shown (the Humanoid's linear policy balances in place; ``--policy sac``)."""
TWO_POLICY_BODIES = ("humanoid",)
"""The bodies whose results come from the data of both policy variants, so that every result
of theirs names its policy (``policy_data_label``)."""


def policy_variant(policy: str) -> str:
    """The results-block variant of data collected by ``policy``: "" for the standing
    ``"linear"`` policy, ``"<policy>-policy"`` otherwise (``"sac-policy"``); the results files'
    names end in ``-<variant>`` (``policy_suffix``). Unknown policies raise ``UnknownNameError``."""
    choice("policy variant", policy, POLICY_VARIANTS)
    return "" if policy == "linear" else f"{policy}-policy"


def policy_suffix(policy: str) -> str:
    """The results files' name suffix of ``policy``: "" or ``"-sac-policy"``."""
    variant = policy_variant(policy)
    return f"-{variant}" if variant else ""


def policy_data_label(task: str, policy: str = "linear") -> str:
    """Whose data a result of ``task`` rests on (``POLICY_DATA_LABELS``), for the
    ``TWO_POLICY_BODIES`` and for any data of another policy than the standing one; "" else."""
    choice("policy variant", policy, POLICY_VARIANTS)
    return POLICY_DATA_LABELS[policy] if task in TWO_POLICY_BODIES or policy != "linear" else ""


def policy_path(body: str, variant: str = "linear") -> Path:
    """Where the shipped policy of ``body`` and ``variant`` lives (``data/policies/<body>.json``,
    or ``<body>-sac.json`` for ``"sac"``). Unknown bodies and variants raise
    ``UnknownNameError`` listing the allowed ones."""
    family = get_body(body)  # unknown names raise KeyError listing the allowed ones
    choice("policy variant", variant, POLICY_VARIANTS)
    return POLICY_DIR / POLICY_VARIANTS[variant].format(body=family.policy_body or body)


def read_policy(path: str | Path) -> BehaviourPolicy:
    """The policy in ``path``, of the kind its file names (``LinearPolicy`` for ``linear-ars``,
    ``MLPPolicy`` for ``mlp-sac``)."""
    manifest = Path(path)
    if manifest.suffix == ".npz":
        manifest = manifest.with_suffix(".json")
    blob = read_json(manifest, "behaviour policy")
    kind = blob.get("kind", "linear-ars") if isinstance(blob, dict) else None
    if kind == MLP_KIND:
        return MLPPolicy.load(manifest)
    if kind == "linear-ars":
        return LinearPolicy.load(manifest)
    raise UnknownNameError(f"{manifest}: unknown policy kind {kind!r}; allowed: "
                           f"['linear-ars', {MLP_KIND!r}]")


def load_policy(body: str, variant: str = "linear") -> BehaviourPolicy:
    """The shipped policy of ``body`` (``variant`` as ``policy_path``; the default, ``"linear"``,
    is the ``LinearPolicy`` of the shipped datasets). ``FileNotFoundError`` says how to train a
    missing one; ``ValueError`` names a file whose shapes do not fit the body."""
    path = policy_path(body, variant)
    if not path.exists():
        cmd = f"python -m iida_lite policy --body {body}"
        if variant == "sac":
            cmd += f" --algo sac --steps 300000 --export {path}"
        raise FileNotFoundError(f"no {variant} behaviour policy at {path}; train it with "
                                f"`{cmd}`")
    policy = read_policy(path)
    family = get_body(body)
    do = family.observation(np.zeros(family.state_dim)).shape[-1]
    if isinstance(policy, LinearPolicy):
        shape = policy.weights.shape
    else:
        shape = (policy.action_dim, policy.obs_dim)
    if shape != (family.action_dim, do):
        raise ValueError(f"{path}: weights of shape {shape}, expected "
                         f"({family.action_dim}, {do}) (actions, observations)")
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
        returns: ``(P,)`` reward summed along each path: ``TRAIN_CONFIGS``' Gymnasium v5 terms
            with the root's forward velocity and no contact cost, whatever the policy (a SAC
            policy's own training reward, ``BodyEnv``'s, differs).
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


ActionFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``act(obs (m, do), active (m,)) -> (m, da)``: the noise-free, unclipped actions of the ``m``
active episodes (``active``: their indices in the batch) -- one call per control step."""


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
    init_states = family.validate_states(init_states)
    n = init_states.shape[0]
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim == 2:
        w = np.broadcast_to(w, (n, *w.shape))
    if w.shape[0] != n:
        raise ValueError(f"weights must have one matrix per episode ({n}); got {w.shape}")

    def act(obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        a = np.einsum("bij,bj->bi", w[active], (obs - obs_mean) / obs_std)
        if prior is not None:
            a += obs @ prior[0].T + prior[1]
        return a

    return rollout_batch(family, act, init_states, max_steps, reward=reward,
                         action_noise=action_noise, rng=rng, record=record, nthread=nthread)


def rollout_batch(family: BodyFamily, act: ActionFn, init_states: np.ndarray, max_steps: int,
                  reward: PolicyTrainConfig | None = None, action_noise: float = 0.0,
                  rng: np.random.Generator | None = None, record: bool = False,
                  nthread: int | None = None) -> dict[str, Any]:
    """Run ``B`` closed-loop episodes of any policy side by side on the nominal body.

    Every control step makes one batched policy call ``act(obs, active)`` for all active
    episodes, adds the exploration noise, clips to the control range and advances them by
    ``frame_skip`` physics steps in one ``rollout`` call; episodes of terminating bodies stop at
    their first unhealthy state. Arguments and result as ``run_episodes`` (``returns``: the
    ``TRAIN_CONFIGS`` reward of Gymnasium v5's terms with the root's forward velocity and no
    contact cost, for every policy kind).
    """
    cfg = reward or TRAIN_CONFIGS[family.policy_body or family.name]
    x = family.to_fullphysics(family.validate_states(init_states))
    n = x.shape[0]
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
    do = family.observation(np.zeros(family.state_dim)).shape[-1]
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
            a = act(obs, active)
            if a.shape != (active.size, family.action_dim):
                raise ValueError(f"the policy returned actions of shape {a.shape} for "
                                 f"{active.size} episodes; expected "
                                 f"({active.size}, {family.action_dim})")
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


def collect_paths(family: BodyFamily, policy: BehaviourPolicy, n_paths: int, seed: int,
                  max_steps: int | None = None, action_noise: float | None = None,
                  nthread: int | None = None) -> Paths:
    """``n_paths`` behaviour paths on the nominal body, from Gymnasium reset states, with
    exploration noise (default ``ACTION_NOISE[body]``); at most ``max_steps`` (default 1000)
    control steps each.

    ``policy`` is a ``LinearPolicy`` or an ``MLPPolicy`` (anything with ``body`` and a batched
    ``act(obs (m, do)) -> (m, da)``); one policy evaluation per control step serves every
    active path. The reset states and the noise depend on ``seed`` alone, so two policies
    started with one seed see the same starts and the same noise draws (while their paths
    last equally long)."""
    if action_noise is None:
        action_noise = ACTION_NOISE[family.policy_body or family.name]
    if n_paths < 0:
        raise ValueError(f"n_paths must be >= 0, got {n_paths}")
    if not isinstance(policy, LinearPolicy) and not callable(getattr(policy, "act", None)):
        raise TypeError(f"policy must be a LinearPolicy or an MLPPolicy; got "
                        f"{type(policy).__name__}")
    if policy.body != (family.policy_body or family.name):
        raise ValueError(f"policy of {policy.body!r} used for body {family.name!r}")
    steps = family.max_path_steps if max_steps is None else int(max_steps)
    if not 1 <= steps <= family.max_path_steps:
        raise ValueError(f"max_steps must lie in [1, {family.max_path_steps}], got {steps}")
    rng_init, rng_noise = (np.random.default_rng(s)
                           for s in np.random.SeedSequence([seed, 0xB0D7]).spawn(2))
    init = family.initial_states(n_paths, rng_init)
    if isinstance(policy, LinearPolicy):
        out = run_episodes(family, policy.weights, policy.obs_mean, policy.obs_std, init, steps,
                           action_noise=action_noise, rng=rng_noise, record=True,
                           nthread=nthread, prior=policy.prior())
    else:
        out = rollout_batch(family, lambda obs, active: policy.act(obs), init, steps,
                            action_noise=action_noise, rng=rng_noise, record=True,
                            nthread=nthread)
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


# ===================================================================== SAC export
EVAL_SEED = 12345
"""Seed of the evaluation paths recorded in every policy file (``eval_coverage``)."""


def export_sac_policy(cfg: Any, out: dict[str, Any], path: str | Path, command: str,
                      eval_paths: int = 10) -> Path:
    """Write the best actor of a SAC run (``iida_lite.data.sac.train_sac``) as an ``MLPPolicy``.

    Reads ``out["dir"]``'s ``best-actor.npz`` (the actor of the highest mean evaluation return),
    ``curve.json`` and ``run.json``, measures the exported actor itself -- ``eval_paths`` paths
    of ``collect_paths`` (seed ``EVAL_SEED``, the data-collection noise ``ACTION_NOISE``), the
    same evaluation as the linear policies' ``eval_coverage``, and ``cfg.eval_episodes``
    deterministic whole episodes of ``body_env.evaluate`` -- and saves ``<path stem>.npz`` and
    ``<path stem>.json``.

    Args:
        cfg: the run's settings (an ``iida_lite.data.sac.SACConfig``; not imported here, as
            ``sac`` imports this module).
        out: ``train_sac``'s result (``"dir"``; ``"best"``, the best curve row, if present).
        path: where to write (``.npz``, ``.json`` or the stem).
        command: the command that made the run and the export (recorded as ``info["command"]``).
        eval_paths: evaluation paths with exploration noise.

    Returns the manifest's path. The manifest's ``info`` holds ``algorithm`` ("SAC"),
    ``library`` and ``library_version`` (stable-baselines3), ``hyperparameters``, ``config``,
    ``run`` (resumes, versions of the training), ``curve``, ``best``, ``forward_velocity``
    (m/s, root x over whole episodes: ``with_collection_noise`` and ``deterministic``),
    ``eval_coverage``, ``evaluation`` and ``command``.
    """
    folder = Path(out["dir"])
    family = get_body(cfg.body)
    actor = folder / "best-actor.npz"
    if not actor.exists():
        raise FileNotFoundError(f"no best actor at {actor}: train the run first")
    with np.load(actor, allow_pickle=False) as z:
        arrays = {n: z[n] for n in z.files}
    curve = read_json(folder / "curve.json", "SAC learning curve")
    run = read_json(folder / "run.json", "SAC run")
    best = out.get("best") or max(curve, key=lambda r: r["return"])
    policy = MLPPolicy(cfg.body, arrays, family.action_low, family.action_high)
    noise = ACTION_NOISE[family.policy_body or family.name]
    cov = coverage(family, collect_paths(family, policy, eval_paths, seed=EVAL_SEED,
                                         action_noise=noise))
    det = evaluate(policy, cfg.body, cfg.eval_episodes)
    info = {
        "algorithm": "SAC", "library": "stable-baselines3",
        "library_version": importlib.metadata.version("stable-baselines3"),
        "hyperparameters": run.get("hyperparameters", {}), "config": asdict(cfg),
        "run": {k: v for k, v in run.items() if k != "hyperparameters"},
        "train_steps": int(curve[-1]["steps"]) if curve else 0,
        "curve": curve, "best": best,
        "forward_velocity": {"with_collection_noise": cov["forward_velocity_mean"],
                             "deterministic": det["forward_velocity"], "units": "m/s",
                             "measure": "root x travelled over whole episodes / duration"},
        "eval_coverage": {"seed": EVAL_SEED, "action_noise": noise, **cov},
        "evaluation": {"episodes": cfg.eval_episodes, "reset_seeds": "10000 + i", **det},
        "versions": library_versions(), "command": command,
    }
    return replace(policy, info=info).save(path)
