"""Building the multi-step context datasets (Hopper, Swimmer, Humanoid), with a cache.

Recipe of the paper (Experimental Setup, "Multi-step Environments"), per split:

1. run the behaviour policy (``iida_lite.data.policies``, shipped in ``data/policies``) on the
   nominal body for the split's paths (Hopper and Swimmer: 80 / 10 / 10 paths; Humanoid
   40 / 5 / 5), at most 1000 control steps each, stopping at termination for Hopper and Humanoid;
2. draw the split's environments (10 per split; Humanoid 25) from the 30-ribbon split of the
   body's parameter space (``make_ribbon_split(space, seed)``), so validation and test bodies lie
   in ribbons never used for training;
3. relabel every transition of every path of the split under every environment of the split
   (``iida_lite.data.relabel``): ``s'_e = T_e(s_t, a_t)``.

The result is one ``ContextDataset`` per split. Rows are ordered environment by environment, and
inside an environment path by path in time order (``meta["path_lengths"]`` gives the paths), so
``states`` and ``actions`` repeat for every environment and only ``next_states`` differ. States are
the raw ``qpos ⊕ qvel`` (``meta["state_names"]``); ``params`` are the environments' true
parameters in physical units.

Every split is saved to ``cache_dir()/datasets`` as soon as it is built, keyed by the
configuration and the policy file, so a second build loads in a second.
"""

from __future__ import annotations

import hashlib
import json
import time
import zlib
from dataclasses import asdict, dataclass, replace

import numpy as np

from iida_lite import __version__
from iida_lite.checks import UnknownNameError
from iida_lite.data.context import FORMAT_VERSION, ContextDataset, load_or_build
from iida_lite.data.policies import (
    ACTION_NOISE,
    POLICY_VARIANTS,
    Paths,
    collect_paths,
    coverage,
    load_policy,
    policy_path,
)
from iida_lite.data.relabel import relabel
from iida_lite.data.ribbons import SPLITS, make_ribbon_split, split_index
from iida_lite.envs.bodies import get_body
from iida_lite.envs.original_edits import SUPPORTED, original_code_models
from iida_lite.envs.registry import BODIES
from iida_lite.paths import cache_dir

#: Paths per split (train, val, test) and environments per split at paper scale.
PAPER_PATHS: dict[str, tuple[int, int, int]] = {
    "hopper": (80, 10, 10), "swimmer": (80, 10, 10), "humanoid": (40, 5, 5)}
PAPER_ENVS: dict[str, int] = {"hopper": 10, "swimmer": 10, "humanoid": 25}
#: Smoke mode: a few short paths and a few environments, built in seconds.
SMOKE_PATHS: dict[str, tuple[int, int, int]] = {
    "hopper": (4, 2, 2), "swimmer": (4, 2, 2), "humanoid": (3, 1, 1)}
SMOKE_ENVS: dict[str, int] = {"hopper": 4, "swimmer": 4, "humanoid": 4}
SMOKE_MAX_STEPS: dict[str, int] = {"hopper": 60, "swimmer": 60, "humanoid": 40}
#: CPU scale (``experiments.scales.SCALE_TABLE``): a quarter of the paper's paths (Humanoid
#: 10/3/3), capped at 200 control steps, 10 environments per split -- built in well under a
#: minute per body.
CPU_PATHS: dict[str, tuple[int, int, int]] = {
    "hopper": (20, 5, 5), "swimmer": (20, 5, 5), "humanoid": (10, 3, 3)}
CPU_ENVS: dict[str, int] = {"hopper": 10, "swimmer": 10, "humanoid": 10}
CPU_MAX_STEPS: int = 200
#: Ways of compiling an environment (``MultiStepConfig.edits``).
EDITS: tuple[str, ...] = ("mjspec", "original")


@dataclass(frozen=True)
class MultiStepConfig:
    """What to build for one multi-step body.

    Attributes:
        body: ``"hopper"``, ``"swimmer"`` or ``"humanoid"``.
        paths: ``((split, n_paths), ...)`` for the splits to build.
        envs_per_split: environments drawn for every split.
        max_steps: path cap in control steps (<= 1000).
        action_noise: exploration noise of the behaviour policy (fraction of the control
            half-range); None takes the body's default ``ACTION_NOISE[body]``.
        seed: data seed: the ribbon split, the environments and the paths derive from it.
        n_ribbons: stripes per parameter (paper: 30).
        train_fraction: share of stripes for training (paper: 0.8).
        edits: how environments are compiled: ``"mjspec"`` (ours: MjSpec edits, recompiled)
            or ``"original"`` (Hopper and Swimmer only: the original code's runtime edits with
            their stale inertia, ``envs.original_edits``; only to measure what they did).
        train_envs: environments of the training split only (None: ``envs_per_split``): the
            training-environment sweep keeps the paths and the other splits and varies this.
        policy: the behaviour policy that runs the paths, a key of ``POLICY_VARIANTS``:
            ``"linear"`` (the standing ARS/LQR policy of every shipped dataset) or ``"sac"``
            (the Soft Actor-Critic actor, ``data/policies/<body>-sac.npz``).
    """

    body: str = "hopper"
    paths: tuple[tuple[str, int], ...] = ()
    envs_per_split: int = 10
    max_steps: int = 1000
    action_noise: float | None = None
    seed: int = 0
    n_ribbons: int = 30
    train_fraction: float = 0.8
    edits: str = "mjspec"
    train_envs: int | None = None
    policy: str = "linear"

    def __post_init__(self) -> None:
        family = get_body(self.body)  # unknown names raise KeyError listing the allowed ones
        if self.policy not in POLICY_VARIANTS:
            raise ValueError(f"unknown policy {self.policy!r}; allowed: {list(POLICY_VARIANTS)}")
        if self.edits not in EDITS:
            raise ValueError(f"unknown edits {self.edits!r}; allowed: {list(EDITS)}")
        if self.edits == "original" and self.body not in SUPPORTED:
            raise ValueError(f"edits='original' exists for {list(SUPPORTED)}, not "
                             f"{self.body!r}")
        if self.action_noise is None:
            object.__setattr__(self, "action_noise",
                               ACTION_NOISE[family.policy_body or self.body])
        for split, n in self.paths:
            split_index(split)
            if n < 1:
                raise ValueError(f"split {split!r}: need >= 1 path, got {n}")
        if self.envs_per_split < 1:
            raise ValueError(f"envs_per_split must be >= 1, got {self.envs_per_split}")
        if self.train_envs is not None and (not isinstance(self.train_envs, int)
                                            or isinstance(self.train_envs, bool)
                                            or self.train_envs < 1):
            raise ValueError(f"train_envs must be an int >= 1 or None, got {self.train_envs!r}")
        if not 1 <= self.max_steps <= family.max_path_steps:
            raise ValueError(f"max_steps must lie in [1, {family.max_path_steps}], got "
                             f"{self.max_steps}")
        if not 0.0 <= self.action_noise <= 1.0:
            raise ValueError(f"action_noise must lie in [0, 1], got {self.action_noise}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @classmethod
    def paper(cls, body: str, seed: int = 0) -> MultiStepConfig:
        """The paper's sizes: 80/10/10 paths x 10 envs (Humanoid 40/5/5 x 25), 1000 steps."""
        k = _check_body(body)
        return cls(body, tuple(zip(SPLITS, PAPER_PATHS[k], strict=True)), PAPER_ENVS[k],
                   1000, seed=seed)

    @classmethod
    def smoke(cls, body: str, seed: int = 0) -> MultiStepConfig:
        """A few short paths and environments: a notebook builds it in seconds."""
        k = _check_body(body)
        return cls(body, tuple(zip(SPLITS, SMOKE_PATHS[k], strict=True)), SMOKE_ENVS[k],
                   SMOKE_MAX_STEPS[k], seed=seed)

    @classmethod
    def cpu(cls, body: str, seed: int = 0) -> MultiStepConfig:
        """The CPU scale: 20/5/5 paths (Humanoid 10/3/3) of <= 200 steps x 10 envs."""
        k = _check_body(body)
        return cls(body, tuple(zip(SPLITS, CPU_PATHS[k], strict=True)), CPU_ENVS[k],
                   CPU_MAX_STEPS, seed=seed)

    @classmethod
    def for_mode(cls, body: str, smoke: bool, seed: int = 0) -> MultiStepConfig:
        return cls.smoke(body, seed) if smoke else cls.paper(body, seed)

    @classmethod
    def for_scale(cls, body: str, scale: str, seed: int = 0) -> MultiStepConfig:
        """``scale`` in ``("smoke", "cpu", "paper")``."""
        makers = {"smoke": cls.smoke, "cpu": cls.cpu, "paper": cls.paper}
        if scale not in makers:
            raise ValueError(f"unknown scale {scale!r}; allowed: {list(makers)}")
        return makers[scale](body, seed)

    def with_seed(self, seed: int) -> MultiStepConfig:
        return replace(self, seed=seed)

    def with_edits(self, edits: str) -> MultiStepConfig:
        return replace(self, edits=edits)

    def with_policy(self, policy: str) -> MultiStepConfig:
        return replace(self, policy=policy)

    def policy_sha256(self) -> str | None:
        """sha256 of the behaviour-policy file of ``body`` and ``policy`` (None when missing):
        the recipes and the cache keys carry it, so new weights make new data."""
        path = policy_path(self.body, self.policy)
        return hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None

    def identity(self) -> dict:
        """The fields that identify the data (cache keys, ``meta["config"]``): all of them,
        except ``edits`` at its default, so data made before the field existed keep their
        keys and the models trained on them."""
        cfg = asdict(self)
        if cfg["edits"] == "mjspec":
            del cfg["edits"]
        if cfg["train_envs"] is None:  # likewise: the keys of data made before it existed
            del cfg["train_envs"]
        if cfg["policy"] == "linear":  # and the policy (the file's hash is in the key too)
            del cfg["policy"]
        return cfg

    def envs(self, split: str) -> int:
        """Environments drawn for ``split`` (``train_envs`` for the training split if set)."""
        if split == "train" and self.train_envs is not None:
            return self.train_envs
        return self.envs_per_split

    def n_paths(self, split: str) -> int:
        """Paths of ``split``; ``KeyError`` when the configuration does not build it."""
        for s, n in self.paths:
            if s == split:
                return n
        have = [s for s, _ in self.paths]
        raise UnknownNameError(f"split {split!r} is not in this configuration ({have})")

    def recipe(self, split: str) -> dict:
        """What makes one split, as plain values: the body, its simulation version and
        revision (``BodyFamily.version``, ``revision``), its parameter space
        (``ParameterSpace.digest``), the behaviour policy file (sha256 of its bytes: git keeps
        ``data/`` byte for byte, ``.gitattributes``),
        the split's paths, the environments, the path cap, the exploration noise, the seed, the
        ribbon split and the edits. Shipped checkpoints are found by these recipes
        (``train.cached.shipped_recipe``), not by the bytes a simulator build produced."""
        family = get_body(self.body)
        policy = self.policy_sha256()
        return {"kind": "multi_step", "body": self.body, "body_version": family.version,
                "body_revision": family.revision, "space": family.space.digest(),
                "policy_sha256": policy, "split": split,
                "n_paths": self.n_paths(split), "envs_per_split": self.envs(split),
                "max_steps": self.max_steps, "action_noise": self.action_noise,
                "seed": self.seed, "n_ribbons": self.n_ribbons,
                "train_fraction": self.train_fraction, "edits": self.edits}

    def key(self, split: str) -> str:
        """Cache key of one split: changes with the configuration, the policy file, the dataset
        format and the package version."""
        policy = self.policy_sha256()
        fields = {"cfg": self.identity(), "split": split, "format": FORMAT_VERSION,
                  "version": __version__, "policy": policy[:16] if policy else ""}
        revision = get_body(self.body).revision  # e.g. Humanoid's foot axis
        if revision:
            fields["body_revision"] = revision
        blob = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _check_body(body: str) -> str:
    """``body`` itself, once it is known to be one of ``BODIES``."""
    if body not in BODIES:
        raise UnknownNameError(f"unknown body {body!r}; allowed: {list(BODIES)}")
    return body


def _seeds(config: MultiStepConfig, split: str) -> tuple[int, np.random.Generator]:
    """(seed of the split's paths, generator of its environment parameters)."""
    root = np.random.SeedSequence([config.seed, zlib.crc32(config.body.encode()),
                                   split_index(split)])
    path_seq, param_seq = root.spawn(2)
    return int(path_seq.generate_state(1)[0]), np.random.default_rng(param_seq)


def split_paths(config: MultiStepConfig, split: str, nthread: int | None = None) -> Paths:
    """The behaviour paths of one split (nominal body), reproducible from the config."""
    family = get_body(config.body)
    path_seed, _ = _seeds(config, split)
    return collect_paths(family, load_policy(config.body, config.policy), config.n_paths(split),
                         path_seed, max_steps=config.max_steps,
                         action_noise=config.action_noise, nthread=nthread)


def split_params(config: MultiStepConfig, split: str) -> np.ndarray:
    """The split's environments ``(config.envs(split), dp)``, drawn from its ribbons."""
    family = get_body(config.body)
    ribbons = make_ribbon_split(family.space, seed=config.seed, n_ribbons=config.n_ribbons,
                                train_fraction=config.train_fraction)
    _, rng = _seeds(config, split)
    return ribbons.sample(split, config.envs(split), rng)


def build_split(config: MultiStepConfig, split: str, progress: bool = False,
                nthread: int | None = None) -> ContextDataset:
    """Collect, draw and relabel one split (see the module docstring)."""
    family = get_body(config.body)
    t0 = time.perf_counter()
    paths = split_paths(config, split, nthread)
    t1 = time.perf_counter()
    params = split_params(config, split)
    if config.edits == "original":
        models = original_code_models(family, params)
    else:
        models = family.build_models(params)
    nxt = relabel(family, models, paths.states, paths.actions, nthread=nthread,
                  progress=progress)
    t2 = time.perf_counter()
    n_env, m = nxt.shape[:2]
    states = np.tile(paths.states.astype(np.float32), (n_env, 1))
    actions = np.tile(paths.actions.astype(np.float32), (n_env, 1))
    cov = coverage(family, paths)
    return ContextDataset.from_arrays(
        states, actions, nxt.reshape(n_env * m, -1).astype(np.float32),
        np.repeat(np.arange(n_env), m), params=params, param_names=family.space.names,
        family=config.body, split=split, seed=config.seed,
        state_names=list(family.state_names), action_names=list(family.action_names),
        frame_skip=family.frame_skip, dt=family.dt,
        path_lengths=paths.lengths.tolist(), terminated=paths.terminated.tolist(),
        coverage={k: v for k, v in cov.items() if not k.startswith("state_")},
        policy_command=load_policy(config.body, config.policy).info.get("command", ""),
        collect_seconds=round(t1 - t0, 3), relabel_seconds=round(t2 - t1, 3),
        config=config.identity())


def cache_path(config: MultiStepConfig, split: str):
    """Cache file of one split."""
    return cache_dir() / "datasets" / f"{config.body}-{split}-{config.key(split)}.npz"


def build_multistep(config: MultiStepConfig, progress: bool = True, cache: bool = True,
                    nthread: int | None = None) -> dict[str, ContextDataset]:
    """Build (or load from the cache) every split of ``config``; returns ``{split: dataset}``."""
    out = {}
    for split, n_paths in config.paths:

        def build(split=split, n_paths=n_paths) -> ContextDataset:
            if progress:
                print(f"building {config.body} {split}: {n_paths} path{'s' * (n_paths != 1)} x "
                      f"{config.envs(split)} environments (<= {config.max_steps} steps per "
                      "path)")
            return build_split(config, split, progress, nthread)

        identity = {"family": config.body, "split": split, "seed": config.seed,
                    "config": config.identity()}
        out[split] = load_or_build(cache_path(config, split), build, cache,
                                   f"{config.body} {split} split", config.recipe(split),
                                   identity)
    return out
