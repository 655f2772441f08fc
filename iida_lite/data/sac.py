"""Soft Actor-Critic behaviour policy (the paper's runner for the Humanoid), resumable on a CPU.

The paper rolls out a Soft Actor-Critic policy (Haarnoja et al. 2018) for whole episodes to
collect the Humanoid's paths. This module trains one with **stable-baselines3**'s ``SAC`` and its
default hyper-parameters (the RL Zoo's for ``Humanoid``: two 256-unit ReLU layers for actor and
critics, Adam 3e-4, batch 256, one gradient step per environment step, a replay buffer of 10^6
transitions, automatic entropy temperature, 10 000 random steps first) on ``BodyEnv`` -- the
family's nominal model with Gymnasium v5's reward and termination -- so that the policy acts on
exactly the body the data are collected on.

**Resumable.** ``train_sac`` works in chunks of ``SACConfig.chunk_steps`` environment steps;
after each chunk it evaluates the deterministic policy (``eval_episodes`` whole episodes from
fixed reset seeds; return, length, forward velocity of the root over the whole episode, m/s),
appends a row to the learning curve and saves the agent and its replay buffer atomically
(``os.replace`` of finished files) into ``work_dir``. A later call with the same settings and a
larger ``total_steps`` continues from the last saved chunk (a kill loses at most one chunk; the
episode running at the kill restarts from a fresh reset, so a resumed run is not bit-identical
to an uninterrupted one -- the curve records every resume).

**Export.** ``iida_lite.data.policies.export_sac_policy`` writes the best evaluated actor
(highest mean evaluation return) as a small ``MLPPolicy`` (``data/policies/<body>-sac.npz`` + a
JSON manifest with the algorithm, settings, curve, measured forward velocity and the command),
which the data room rolls out in NumPy without stable-baselines3.

Command line: ``python -m iida_lite policy --body humanoid --algo sac --steps 300000``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import ArgumentError, count
from iida_lite.checks import seed as check_seed
from iida_lite.data.policies import export_sac_policy
from iida_lite.envs.bodies import get_body
from iida_lite.envs.body_env import BodyEnv, evaluate  # also reachable as sac.evaluate
from iida_lite.io import atomic_path, library_versions, write_json
from iida_lite.paths import cache_dir

SAC_SUBDIR = "sac"
"""Sub-folder of the cache (``IIDA_CACHE``) holding resumable SAC runs; never shipped."""


@dataclass(frozen=True)
class SACConfig:
    """Settings of one SAC run (stable-baselines3 defaults unless named here).

    Attributes:
        body: the body (``"humanoid"``).
        total_steps: environment steps to reach (a resumed run trains only the missing ones).
        seed: seed of the agent, its replay sampling and the training resets.
        learning_starts: uniformly random steps before the first gradient step (RL Zoo: 10 000).
        buffer_size: replay capacity in transitions.
        chunk_steps: environment steps between evaluations and checkpoints.
        eval_episodes: deterministic evaluation episodes per chunk (reset seeds 10 000 + i).
        threads: torch CPU threads.
    """

    body: str = "humanoid"
    total_steps: int = 300_000
    seed: int = 0
    learning_starts: int = 10_000
    buffer_size: int = 1_000_000
    chunk_steps: int = 10_000
    eval_episodes: int = 5
    threads: int = 1

    def __post_init__(self) -> None:
        get_body(self.body)
        count("total_steps", self.total_steps)
        check_seed("seed", self.seed)
        if not isinstance(self.learning_starts, int) or self.learning_starts < 0:
            raise ArgumentError(f"learning_starts must be an int >= 0; got "
                                f"{self.learning_starts!r}")
        count("buffer_size", self.buffer_size)
        count("chunk_steps", self.chunk_steps)
        count("eval_episodes", self.eval_episodes)
        count("threads", self.threads)

    def identity(self) -> dict[str, Any]:
        """The settings a resumed run must share with the saved one (all but the step target,
        the chunking and the thread count, which do not change what a step does)."""
        d = asdict(self)
        for key in ("total_steps", "chunk_steps", "threads"):
            d.pop(key)
        return d


def run_dir(config: SACConfig, root: str | Path | None = None) -> Path:
    """Folder of the resumable run of ``config``: ``<root>/<body>-seed<k>``."""
    return Path(root or cache_dir() / SAC_SUBDIR) / f"{config.body}-seed{config.seed}"


def _atomic_save(save: Any, path: Path) -> None:
    """``save(file)`` into an open binary file that ``io.atomic_path`` renames onto ``path``:
    a kill never leaves a half-written file. (Given a file object, NumPy's and
    stable-baselines3's savers append no suffix of their own.)"""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        save(f)


def _actor_arrays(model: Any) -> dict[str, np.ndarray]:
    """The deterministic actor of an SB3 SAC agent as NumPy arrays (``W1, b1, ..., W3, b3``)."""
    actor = model.actor
    layers = [m for m in actor.latent_pi if hasattr(m, "weight")] + [actor.mu]
    out = {}
    for i, layer in enumerate(layers, start=1):
        out[f"W{i}"] = layer.weight.detach().cpu().double().numpy().copy()
        out[f"b{i}"] = layer.bias.detach().cpu().double().numpy().copy()
    return out


def train_sac(config: SACConfig, work_dir: str | Path | None = None,
              verbose: bool = True) -> dict[str, Any]:
    """Train (or resume) the SAC run of ``config`` up to ``config.total_steps`` steps.

    Returns ``{"steps", "curve" (list of rows), "best" (the best row), "dir"}``; the folder holds
    ``agent.zip``, ``replay.pkl``, ``curve.json``, ``best-actor.npz`` and ``run.json``.
    """
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(config.threads)
    folder = Path(work_dir) if work_dir is not None else run_dir(config)
    folder.mkdir(parents=True, exist_ok=True)
    meta_path, curve_path = folder / "run.json", folder / "curve.json"
    agent_path, buffer_path = folder / "agent.zip", folder / "replay.pkl"
    env = BodyEnv(config.body)
    curve: list[dict[str, Any]] = []
    if agent_path.exists():
        meta = json.loads(meta_path.read_text())
        if meta["identity"] != config.identity():
            raise ArgumentError(f"{folder} holds a SAC run with settings {meta['identity']}; "
                                f"asked for {config.identity()}: use another --work-dir")
        model = SAC.load(agent_path, env=env, device="cpu")
        model.load_replay_buffer(buffer_path)
        curve = json.loads(curve_path.read_text())
        meta["resumes"] = meta.get("resumes", 0) + 1
        if verbose:
            print(f"resumed {folder} at {model.num_timesteps} steps", flush=True)
    else:
        model = SAC("MlpPolicy", env, learning_starts=config.learning_starts,
                    buffer_size=config.buffer_size, seed=config.seed, device="cpu", verbose=0)
        meta = {"identity": config.identity(), "resumes": 0, "algorithm": "SAC",
                "library": "stable-baselines3", "versions": library_versions(),
                "hyperparameters": {"learning_rate": model.learning_rate,
                                    "batch_size": model.batch_size, "gamma": model.gamma,
                                    "tau": model.tau, "train_freq": 1, "gradient_steps": 1,
                                    "net_arch": [256, 256], "ent_coef": "auto"}}
    write_json(meta_path, meta)
    best = max(curve, key=lambda r: r["return"]) if curve else None
    while model.num_timesteps < config.total_steps:
        t0 = time.perf_counter()
        start = model.num_timesteps
        todo = min(config.chunk_steps, config.total_steps - start)
        model.learn(todo, reset_num_timesteps=False, progress_bar=False)
        seconds = time.perf_counter() - t0
        row = {"steps": int(model.num_timesteps), "seconds": round(seconds, 1),
               "steps_per_second": round((model.num_timesteps - start) / seconds, 1),
               "resumes": meta["resumes"], **evaluate(model, config.body, config.eval_episodes)}
        curve.append(row)
        if best is None or row["return"] >= best["return"]:
            best = row
            arrays = _actor_arrays(model)
            _atomic_save(lambda p, a=arrays: np.savez(p, **a), folder / "best-actor.npz")
        _atomic_save(model.save, agent_path)
        _atomic_save(model.save_replay_buffer, buffer_path)
        write_json(curve_path, curve)
        if verbose:
            print(f"SAC {config.body} {row['steps']:8d} steps: return {row['return']:8.1f}, "
                  f"length {row['length']:6.1f}, forward {row['forward_velocity']:+.3f} m/s, "
                  f"{row['steps_per_second']:.0f} steps/s", flush=True)
    return {"steps": int(model.num_timesteps), "curve": curve, "best": best, "dir": folder}


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m iida_lite policy --algo sac``."""
    d = SACConfig()
    p = argparse.ArgumentParser(prog="python -m iida_lite policy --algo sac",
                                description="Train (or resume) a SAC behaviour policy.")
    p.add_argument("--algo", choices=["sac"], default="sac")
    p.add_argument("--body", default=d.body, choices=["humanoid"])
    p.add_argument("--steps", type=int, default=d.total_steps, help="environment steps to reach")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--learning-starts", type=int, default=d.learning_starts)
    p.add_argument("--buffer-size", type=int, default=d.buffer_size,
                   help="replay capacity in transitions (part of the run's identity)")
    p.add_argument("--chunk-steps", type=int, default=d.chunk_steps)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--threads", type=int, default=d.threads)
    p.add_argument("--work-dir", type=Path, default=None,
                   help="resumable run folder (default <cache>/sac/<body>-seed<k>)")
    p.add_argument("--export", type=Path, default=None,
                   help="after training, write the best actor as an MLPPolicy here (.npz)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    args = build_parser().parse_args(argv)
    cfg = SACConfig(body=args.body, total_steps=args.steps, seed=args.seed,
                    learning_starts=args.learning_starts, buffer_size=args.buffer_size,
                    chunk_steps=args.chunk_steps,
                    eval_episodes=args.eval_episodes, threads=args.threads)
    out = train_sac(cfg, args.work_dir)
    if args.export is not None:
        argv_used = sys.argv[1:] if argv is None else list(argv)
        if "--algo" not in argv_used:  # run as `python -m iida_lite.data.sac`
            argv_used = ["--algo", "sac", *argv_used]
        command = "python -m iida_lite policy " + " ".join(shlex.quote(a) for a in argv_used)
        path = export_sac_policy(cfg, out, args.export, command)
        print(f"exported {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
