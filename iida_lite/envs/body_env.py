"""Gymnasium view of a multi-step body (Hopper, Swimmer, Humanoid) on one of its models.

``BodyEnv(body)`` steps the family's **nominal model** (or the model of a parameter vector) with
Gymnasium v5's reward, termination and reset, so that a library agent (Soft Actor-Critic from
stable-baselines3, ``iida_lite.data.sac``) trains its behaviour policy on exactly the body that
the multi-step data are collected on:

* observation: ``family.observation(state)`` as float32 -- Gymnasium v5's without the
  ``cinert``, ``cvel``, ``qfrc_actuator`` and ``cfrc_ext`` blocks (Humanoid: ``qpos[2:] ⊕
  qvel``, 45 numbers);
* action: the actuator controls, in their control range (Humanoid: ±0.4);
* reward (Humanoid-v5's terms; ``REWARDS`` per body): ``w_fwd * v_x - w_ctrl * |a|^2
  - min(w_contact * |cfrc_ext|^2, 10) + r_healthy`` where ``v_x`` (m/s) is the forward velocity of
  the **centre of mass** over the control step (as Gymnasium), ``cfrc_ext`` the external contact
  wrenches of every body and ``r_healthy`` paid while healthy;
* termination: the first unhealthy state (``family.healthy``; Hopper and Humanoid); truncation
  after ``max_steps`` control steps (1000, as Gymnasium's ``TimeLimit``);
* reset: ``family.initial_states`` (Gymnasium's uniform reset noise), drawn with ``np_random``.

``info`` carries ``x_velocity`` (centre of mass, m/s), ``root_x_velocity`` (the root body, m/s --
the forward velocity that ``iida_lite.data.policies.coverage`` reports) and the reward terms.

``evaluate(policy, body, episodes)`` runs whole deterministic episodes of a policy (a
stable-baselines3 agent or an ``MLPPolicy``) in it: the learning curve of ``iida_lite.data.sac``
and the export of its policy (``iida_lite.data.policies.export_sac_policy``) measure with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from iida_lite.envs.bodies import BodyFamily, get_body


@dataclass(frozen=True)
class BodyReward:
    """Gymnasium v5 reward weights of one body (defaults of its ``*-v5`` environment)."""

    forward: float
    ctrl: float
    healthy: float
    contact: float = 0.0
    contact_max: float = 10.0


REWARDS: dict[str, BodyReward] = {
    "hopper": BodyReward(forward=1.0, ctrl=1e-3, healthy=1.0),
    "swimmer": BodyReward(forward=1.0, ctrl=1e-4, healthy=0.0),
    "humanoid": BodyReward(forward=1.25, ctrl=0.1, healthy=5.0, contact=5e-7),
}
"""Gymnasium 1.x ``Hopper-v5``, ``Swimmer-v5`` and ``Humanoid-v5`` defaults."""


class BodyEnv(gymnasium.Env):
    """Episodes of one body model with Gymnasium v5's reward (see the module docstring).

    Args:
        body: ``"hopper"``, ``"swimmer"`` or ``"humanoid"`` (or a ``BodyFamily``).
        params: parameter vector ``(dp,)`` in the family's units; None: the nominal model.
        max_steps: truncation in control steps (1..1000).
    """

    metadata = {"render_modes": []}

    def __init__(self, body: str | BodyFamily = "humanoid", params: np.ndarray | None = None,
                 max_steps: int = 1000) -> None:
        family = get_body(body) if isinstance(body, str) else body
        if not isinstance(family, BodyFamily):
            raise TypeError(f"body must be a body name or a BodyFamily; got {type(body).__name__}")
        if not 1 <= int(max_steps) <= family.max_path_steps:
            raise ValueError(f"max_steps must lie in [1, {family.max_path_steps}]; got "
                             f"{max_steps!r}")
        self.family = family
        self.reward_terms = REWARDS[family.policy_body or family.name]
        self.model = (family.nominal_model if params is None
                      else family.build_model(np.asarray(params, dtype=np.float64)))
        self.data = mujoco.MjData(self.model)
        self.max_steps = int(max_steps)
        self._mass = self.model.body_mass.copy()
        obs_dim = family.observation(np.zeros(family.state_dim)).shape[-1]
        self.observation_space = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = spaces.Box(family.action_low.astype(np.float32),
                                       family.action_high.astype(np.float32), dtype=np.float32)
        self._t = 0

    # ------------------------------------------------------------------ helpers
    def state(self) -> np.ndarray:
        """The raw state ``qpos ⊕ qvel`` ``(state_dim,)`` (a copy)."""
        return np.concatenate([self.data.qpos, self.data.qvel])

    def _com_x(self) -> float:
        return float(self._mass @ self.data.xipos[:, 0] / self._mass.sum())

    def _obs(self) -> np.ndarray:
        return self.family.observation(self.state()).astype(np.float32)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        s0 = self.family.initial_states(1, self.np_random)[0]
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = s0[:self.family.nq]
        self.data.qvel[:] = s0[self.family.nq:]
        mujoco.mj_forward(self.model, self.data)
        self._t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(self.family.action_dim)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite; got {a}")
        a = np.clip(a, self.family.action_low, self.family.action_high)
        x_com, x_root = self._com_x(), float(self.data.qpos[0])
        self.data.ctrl[:] = a
        mujoco.mj_step(self.model, self.data, nstep=self.family.frame_skip)
        mujoco.mj_rnePostConstraint(self.model, self.data)  # cfrc_ext, as Gymnasium reads it
        dt = self.family.dt
        v_com = (self._com_x() - x_com) / dt
        v_root = (float(self.data.qpos[0]) - x_root) / dt
        terms = self.reward_terms
        state = self.state()
        healthy = bool(self.family.healthy(state))
        ctrl_cost = terms.ctrl * float(a @ a)
        contact_cost = min(terms.contact * float(np.sum(self.data.cfrc_ext ** 2)),
                           terms.contact_max)
        reward = (terms.forward * v_com - ctrl_cost - contact_cost
                  + terms.healthy * healthy)
        self._t += 1
        terminated = self.family.terminates and not healthy
        truncated = self._t >= self.max_steps and not terminated
        info = {"x_velocity": v_com, "root_x_velocity": v_root, "ctrl_cost": ctrl_cost,
                "contact_cost": contact_cost, "healthy": healthy}
        return self._obs(), float(reward), terminated, truncated, info


def evaluate(policy: Any, body: str, episodes: int, max_steps: int = 1000) -> dict[str, float]:
    """Whole deterministic episodes of ``policy`` (anything with ``predict(obs,
    deterministic=True)`` as stable-baselines3, or ``act(obs (n, do)) -> (n, da)``) on the nominal
    body from reset seeds ``10 000 + i``.

    Returns mean ``return``, ``length`` (control steps), ``forward_velocity`` (root x travelled
    over the episode divided by its duration, m/s, as ``coverage``) and its minimum over episodes.
    """
    env = BodyEnv(body, max_steps=max_steps)
    rets, lens, vels = [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=10_000 + i)
        x0 = float(env.data.qpos[0])
        ret, n, done = 0.0, 0, False
        while not done:
            if hasattr(policy, "predict"):
                a, _ = policy.predict(obs, deterministic=True)
            else:
                a = policy.act(np.asarray(obs, dtype=np.float64)[None])[0]
            obs, r, term, trunc, _ = env.step(a)
            ret += r
            n += 1
            done = term or trunc
        rets.append(ret)
        lens.append(n)
        vels.append((float(env.data.qpos[0]) - x0) / (n * env.family.dt))
    return {"return": float(np.mean(rets)), "length": float(np.mean(lens)),
            "forward_velocity": float(np.mean(vels)),
            "forward_velocity_min": float(np.min(vels))}
