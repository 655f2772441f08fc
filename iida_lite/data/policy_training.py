"""Training of the linear behaviour policies (ARS, the Humanoid's LQR balance prior) and the
``python -m iida_lite policy`` command, which hands ``--algo sac`` to ``iida_lite.data.sac``."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from scipy.linalg import solve_discrete_are

from iida_lite.data.policies import (
    ACTION_NOISE,
    TRAIN_CONFIGS,
    LinearPolicy,
    PolicyTrainConfig,
    collect_paths,
    coverage,
    policy_path,
    run_episodes,
)
from iida_lite.envs.bodies import BodyFamily, get_body
from iida_lite.envs.registry import BODIES
from iida_lite.io import library_versions


# ===================================================================== ARS
def train_ars(body: str, config: PolicyTrainConfig | None = None, nthread: int | None = None,
              verbose: bool = True) -> LinearPolicy:
    """Train a linear policy for ``body`` on its nominal model with ARS V2-t.

    Returns the policy; ``info`` holds the settings, the seconds taken and the learning curve
    (mean return and mean episode length of the ``2N`` perturbed episodes per iteration).
    """
    family = get_body(body)
    cfg = config or TRAIN_CONFIGS[body]
    t_start = time.perf_counter()
    prior = lqr_prior(family) if cfg.lqr_prior else None
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xA125]))
    do = family.observation(np.zeros(family.state_dim)).shape[-1]
    da = family.action_dim
    w = np.zeros((da, do))
    mean, std = np.zeros(do), np.ones(do)
    s_sum, s_sumsq, s_count = np.zeros(do), np.zeros(do), 0
    curve: list[dict[str, float]] = []
    for it in range(cfg.iterations):
        delta = rng.standard_normal((cfg.n_directions, da, do))
        cand = np.concatenate([w + cfg.noise * delta, w - cfg.noise * delta])
        init = family.initial_states(1 if cfg.common_start else cfg.n_directions, rng)
        init = np.repeat(init, cfg.n_directions, 0) if cfg.common_start else init
        init = np.concatenate([init, init])  # the same start for +delta and -delta
        out = run_episodes(family, cand, mean, std, init, cfg.horizon, reward=cfg,
                           nthread=nthread, prior=prior)
        r_plus, r_minus = np.split(out["returns"], 2)
        best = np.argsort(-np.maximum(r_plus, r_minus))[:cfg.top_directions]
        sigma_r = np.concatenate([r_plus[best], r_minus[best]]).std()
        step = np.einsum("k,kij->ij", r_plus[best] - r_minus[best], delta[best])
        w = w + cfg.step_size / (cfg.top_directions * max(sigma_r, 1e-8)) * step
        s_sum += out["obs_sum"]
        s_sumsq += out["obs_sumsq"]
        s_count += out["obs_count"]
        mean = s_sum / s_count
        std = np.sqrt(np.maximum(s_sumsq / s_count - mean**2, 1e-8))
        std = np.where(std < 1e-3, 1.0, std)  # constant coordinates stay unscaled
        row = {"iteration": it + 1, "return_mean": float(out["returns"].mean()),
               "return_max": float(out["returns"].max()),
               "length_mean": float(out["lengths"].mean()),
               "seconds": round(time.perf_counter() - t_start, 1)}
        curve.append(row)
        if verbose and (it % 5 == 0 or it == cfg.iterations - 1):
            print(f"{body} ARS {it + 1:4d}/{cfg.iterations}: return {row['return_mean']:9.1f} "
                  f"(max {row['return_max']:9.1f}), length {row['length_mean']:6.1f}, "
                  f"{row['seconds']:.0f} s", flush=True)
    seconds = time.perf_counter() - t_start
    info = {"train_config": asdict(cfg), "train_seconds": round(seconds, 1),
            "curve": curve, "versions": library_versions()}
    k, c = prior if prior is not None else (None, None)
    return LinearPolicy(body, w, mean, std, k, c, info)


# ===================================================================== LQR balance prior
def standing_pose(family: BodyFamily, knee: float = -0.06, tol: float = 1e-3
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A static standing pose of a free-floating body on its feet, and the holding controls.

    Starting from ``qpos0`` with both knees at ``knee`` rad (inside their limits), Gauss-Newton
    adjusts the root height, the root pitch and both ``hip_y`` angles until inverse dynamics at
    zero velocity and acceleration needs no force on the unactuated root (x force, z force and
    pitch torque below ``tol``): the contacts carry the weight and the centre of mass sits over the
    feet. Returns ``(qpos (nq,), ctrl (nu,))``. Humanoid only.
    """
    m = family.nominal_model
    d = mujoco.MjData(m)
    adr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in
           ("left_hip_y", "right_hip_y", "left_knee", "right_knee")}

    def pose(v: np.ndarray) -> np.ndarray:
        q = m.qpos0.copy()
        q[2] += v[0]
        q[3:7] = [np.cos(v[1] / 2), 0.0, np.sin(v[1] / 2), 0.0]
        for side in ("left", "right"):
            q[adr[f"{side}_hip_y"]] = v[2]
            q[adr[f"{side}_knee"]] = knee
        return q

    def residual(v: np.ndarray) -> np.ndarray:
        d.qpos[:], d.qvel[:], d.qacc[:] = pose(v), 0.0, 0.0
        mujoco.mj_inverse(m, d)
        return d.qfrc_inverse[[0, 2, 4]].copy()

    # start with the feet 1 mm into the floor margin: scan the height first
    heights = np.linspace(-0.15, -0.05, 401)
    v = np.array([heights[np.argmin([abs(residual(np.array([h, 0.0, 0.0]))[1])
                                     for h in heights])], 0.0, 0.0])
    for _ in range(50):
        r = residual(v)
        if np.max(np.abs(r)) < tol:
            break
        jac = np.stack([(residual(v + e) - residual(v - e)) / 2e-6 for e in np.eye(3) * 1e-6], 1)
        v += np.clip(np.linalg.lstsq(jac, -r, rcond=None)[0], -0.01, 0.01)
    else:
        raise RuntimeError(f"{family.name}: no static standing pose found (residual {r})")
    q = pose(v)
    d.qpos[:], d.qvel[:], d.qacc[:] = q, 0.0, 0.0
    mujoco.mj_inverse(m, d)
    dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    ctrl = d.qfrc_inverse[dofs] / m.actuator_gear[:, 0]
    return q, np.clip(ctrl, family.action_low, family.action_high)


def linearise(family: BodyFamily, qpos: np.ndarray, ctrl: np.ndarray, eps: float = 1e-6
              ) -> tuple[np.ndarray, np.ndarray]:
    """Central finite differences of one control step (``frame_skip`` steps, control held)
    around ``(qpos, qvel = 0, ctrl)`` in tangent coordinates ``(dq (nv), qvel (nv))``.

    Returns ``A (2 nv, 2 nv)`` and ``B (2 nv, nu)``. All perturbed rows run in one ``rollout``.
    """
    m = family.nominal_model
    nv, nq, k = m.nv, m.nq, family.frame_skip
    dx = np.concatenate([np.eye(2 * nv), -np.eye(2 * nv), np.zeros((2 * m.nu, 2 * nv))]) * eps
    du = np.concatenate([np.zeros((4 * nv, m.nu)), np.eye(m.nu), -np.eye(m.nu)]) * eps
    x0 = np.zeros((len(dx), 1 + nq + nv))
    for i, row in enumerate(dx):
        q = qpos.copy()
        mujoco.mj_integratePos(m, q, row[:nv], 1.0)
        x0[i, 1:1 + nq], x0[i, 1 + nq:] = q, row[nv:]
    traj, _ = mj_rollout.rollout(m, mujoco.MjData(m), x0, (ctrl + du)[:, None, :], nstep=k)
    out = np.zeros((len(dx), 2 * nv))
    dq = np.zeros(nv)
    for i, x in enumerate(traj[:, -1]):
        mujoco.mj_differentiatePos(m, dq, 1.0, qpos, x[1:1 + nq])
        out[i, :nv], out[i, nv:] = dq, x[1 + nq:]
    a = (out[:2 * nv] - out[2 * nv:4 * nv]).T / (2 * eps)
    b = (out[4 * nv:4 * nv + m.nu] - out[4 * nv + m.nu:]).T / (2 * eps)
    return a, b


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Discrete-time LQR gain ``K (nu, nx)`` (``u = -K x``) from SciPy's discrete algebraic
    Riccati solver: ``K = (R + B^T P B)^-1 B^T P A``."""
    p = solve_discrete_are(a, b, q, r)
    btp = b.T @ p
    return np.linalg.solve(r + btp @ b, btp @ a)


def lqr_prior(family: BodyFamily, pos_weight: float = 1.0, vel_weight: float = 0.01,
              ctrl_weight: float = 1.0, balance_weight: float = 1000.0
              ) -> tuple[np.ndarray, np.ndarray]:
    """An LQR balance controller of the Humanoid as a linear map of its observation.

    Linearise one control step around ``standing_pose``, weight joint and root deviations by
    ``pos_weight`` (not the horizontal root position: the floor is the same everywhere),
    velocities by ``vel_weight``, controls by ``ctrl_weight``, and the horizontal offset of the
    centre of mass from the midpoint of the feet by ``balance_weight``. The tangent-space gain is
    rewritten on the observation ``o = qpos[2:] ⊕ qvel``, using the root rotation
    ``2 vec(q*^-1 ⊗ q)`` (linear in the quaternion ``q``): ``a = K o + c``.

    Returns ``(K (nu, do), c (nu,))``.
    """
    m = family.nominal_model
    n_obs = family.observation(np.zeros(family.state_dim)).shape[-1]
    if m.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE or n_obs != family.nq - 2 + family.nv:
        raise ValueError(f"{family.name}: the LQR prior needs a free root joint and the "
                         "observation qpos[2:] ⊕ qvel")
    nv = m.nv
    qstar, ustar = standing_pose(family)
    a, b = linearise(family, qstar, ustar)
    d = mujoco.MjData(m)
    d.qpos[:] = qstar
    mujoco.mj_forward(m, d)
    jac_com = np.zeros((3, nv))
    mujoco.mj_jacSubtreeCom(m, d, jac_com, 1)
    feet = np.zeros((3, nv))
    for side in ("left", "right"):
        jac = np.zeros((3, nv))
        mujoco.mj_jacBodyCom(m, d, jac, None, m.body(f"{side}_foot").id)
        feet += 0.5 * jac
    balance = (jac_com - feet)[:2]
    weights = np.concatenate([np.full(nv, pos_weight), np.full(nv, vel_weight)])
    weights[:2] = 0.0
    q = np.diag(weights)
    q[:nv, :nv] += balance_weight * balance.T @ balance
    gain = lqr_gain(a, b, q, ctrl_weight * np.eye(m.nu))
    # u = u* - gain [dq; qvel]; rewrite dq on the observation (z, quat, joints) and qvel
    c_, s_ = qstar[3], qstar[5]  # q* = (cos(p/2), 0, sin(p/2), 0)
    rot = 2.0 * np.array([[0.0, c_, 0.0, -s_], [-s_, 0.0, c_, 0.0], [0.0, s_, 0.0, c_]])
    k_obs = np.zeros((m.nu, n_obs))
    k_obs[:, 0] = -gain[:, 2]                      # root z
    k_obs[:, 1:5] = -gain[:, 3:6] @ rot            # root orientation
    k_obs[:, 5:family.nq - 2] = -gain[:, 6:nv]     # hinge angles
    k_obs[:, family.nq - 2:] = -gain[:, nv:]       # velocities
    bias = ustar + gain[:, 2] * qstar[2] + gain[:, 6:nv] @ qstar[7:]
    return k_obs, bias


def reproduce_command(body: str, iterations: int, seed: int, eval_paths: int) -> str:
    """The shortest command that reproduces a policy file bit for bit: training is deterministic
    given the settings, and neither ``--nthread`` nor ``--out`` changes the result."""
    cmd = f"python -m iida_lite policy --body {body}"
    if iterations != TRAIN_CONFIGS[body].iterations:
        cmd += f" --iterations {iterations}"
    if seed != 0:
        cmd += f" --seed {seed}"
    if eval_paths != 10:
        cmd += f" --eval-paths {eval_paths}"
    return cmd


ALGORITHMS: tuple[str, ...] = ("ars", "sac")
"""Trainers of ``python -m iida_lite policy --algo``: ``ars`` (linear policies, this module; the
default) and ``sac`` (Soft Actor-Critic, ``iida_lite.data.sac``)."""


def algorithm(argv: list[str] | None) -> str:
    """The ``--algo`` that ``argv`` asks for (``"ars"`` when absent); the rest is left to the
    trainer's own parser."""
    pick = argparse.ArgumentParser(prog="python -m iida_lite policy", add_help=False)
    pick.add_argument("--algo", choices=ALGORITHMS, default="ars")
    return pick.parse_known_args(argv)[0].algo


def build_parser(algo: str = "ars") -> argparse.ArgumentParser:
    """The parser of ``python -m iida_lite policy`` (it parses its own arguments) for ``algo``
    (``iida_lite.data.sac.build_parser`` for ``"sac"``)."""
    if algo == "sac":
        # the SAC trainer (gymnasium env, stable-baselines3) loads only for --algo sac
        from iida_lite.data.sac import build_parser as sac_parser

        return sac_parser()
    parser = argparse.ArgumentParser(prog="python -m iida_lite policy",
                                     description="Train a behaviour policy by ARS and ship it "
                                     "(--algo sac: Soft Actor-Critic, see --algo sac --help).")
    parser.add_argument("--algo", choices=ALGORITHMS, default="ars",
                        help="ars: linear policy (default); sac: Soft Actor-Critic (Humanoid)")
    parser.add_argument("--body", required=True, choices=BODIES)
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--nthread", type=int, default=None)
    parser.add_argument("--eval-paths", type=int, default=10)
    parser.add_argument("--out", type=Path, default=None,
                        help="output JSON (default data/policies/<body>.json)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m iida_lite policy --body hopper [--iterations N] ...``;
    ``--algo sac`` hands the arguments to ``iida_lite.data.sac.main``."""
    if algorithm(argv if argv is not None else sys.argv[1:]) == "sac":
        # the SAC trainer (gymnasium env, stable-baselines3) loads only for --algo sac
        from iida_lite.data.sac import main as sac_main

        return sac_main(argv)
    args = build_parser().parse_args(argv)
    cfg = TRAIN_CONFIGS[args.body]
    overrides: dict[str, Any] = {"seed": args.seed}
    if args.iterations is not None:
        overrides["iterations"] = args.iterations
    from dataclasses import replace

    cfg = replace(cfg, **overrides)
    policy = train_ars(args.body, cfg, nthread=args.nthread)
    family = get_body(args.body)
    t0 = time.perf_counter()
    paths = collect_paths(family, policy, args.eval_paths, seed=12345, nthread=args.nthread)
    cov = coverage(family, paths)
    cov["collect_seconds"] = round(time.perf_counter() - t0, 1)
    argv_used = sys.argv[1:] if argv is None else list(argv)
    info = dict(policy.info)
    info["command"] = reproduce_command(args.body, cfg.iterations, args.seed, args.eval_paths)
    info["invoked_as"] = "python -m iida_lite policy " + " ".join(shlex.quote(a)
                                                                    for a in argv_used)
    info["eval_coverage"] = {"seed": 12345, "action_noise": ACTION_NOISE[args.body], **cov}
    policy = LinearPolicy(policy.body, policy.weights, policy.obs_mean, policy.obs_std,
                          policy.base_weights, policy.base_bias, info)
    out = policy.save(args.out or policy_path(args.body))
    print(f"saved {out}: {args.eval_paths} evaluation paths, length {cov['length_mean']:.0f} "
          f"(min {cov['length_min']}), forward distance {cov['forward_distance_mean']:.2f} m, "
          f"train {info['train_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
