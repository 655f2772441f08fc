"""Gymnasium view of a single-step task: every episode is one push.

``reset`` picks the environment parameters ``e`` (a uniform draw from the whole parameter box
with the env's ``np_random``, unless ``options["params"]`` gives them) and the initial state (a
``task.sample_states`` draw, unless ``options["state"]``); ``step(action)`` simulates the push and
ends the episode (``terminated=True``).

    env = gymnasium.make("iida_lite/SlidePuck-v0")
    obs, info = env.reset(seed=0, options={"params": {"puck_mass": 0.3}, "goal": [0.2, 0.1]})
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())

Reward: ``-||s' - goal||`` (Euclidean over the whole observation) when ``options["goal"]`` was
given, else ``0.0``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from iida_lite.checks import UnknownNameError
from iida_lite.envs import get_task
from iida_lite.envs.task import STATUS_NAMES, SingleStepTask

OBS_MARGIN = 0.5
"""Observation-space margin (in the observation's units) beyond the task's state bounds, so that
end states just past the table edge (``STATUS_OFF_TABLE``) still lie in the space."""


def _bounded_box(low: np.ndarray, high: np.ndarray, names: tuple[str, ...]) -> spaces.Box:
    """float32 observation Box: state bounds widened by ``OBS_MARGIN`` except for sin/cos."""
    low = np.asarray(low, float).copy()
    high = np.asarray(high, float).copy()
    for j, name in enumerate(names):
        if not (name.startswith("sin") or name.startswith("cos")):
            low[j] -= OBS_MARGIN
            high[j] += OBS_MARGIN
    return spaces.Box(low=low.astype(np.float32), high=high.astype(np.float32), dtype=np.float32)


class OneStepEnv(gymnasium.Env):
    """One-step episodes of a ``SingleStepTask``.

    Args:
        task: a task name (``"slide_puck"``, ``"push_box"``) or a ``SingleStepTask``.
        render_mode: ``None`` or ``"rgb_array"`` (frames from ``task.render``: the start of the
            push after ``reset``, its end after ``step``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str | SingleStepTask = "slide_puck",
                 render_mode: str | None = None) -> None:
        if isinstance(task, str):
            task = get_task(task)
        if not isinstance(task, SingleStepTask):
            raise TypeError(f"task must be a task name or a SingleStepTask, got {type(task)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.task = task
        self.render_mode = render_mode
        self.action_space = spaces.Box(low=task.action_low.astype(np.float32),
                                       high=task.action_high.astype(np.float32),
                                       dtype=np.float32)
        self.observation_space = _bounded_box(task.state_low, task.state_high, task.state_names)
        self._params: np.ndarray | None = None
        self._state: np.ndarray | None = None
        self._goal: np.ndarray | None = None
        self._last_action: np.ndarray | None = None
        self._t_end: float | None = None
        self._done = True

    def _parse_params(self, value: Any) -> np.ndarray:
        space = self.task.space
        if isinstance(value, Mapping):
            return space.from_dict(value)
        vec = space.validate(value)
        if vec.ndim != 1:
            raise ValueError(f"options['params'] must be one vector of shape ({space.dim},) or "
                             f"a dict over {list(space.names)}; got shape {vec.shape}")
        return vec

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a push episode; ``options`` may hold ``"params"`` (vector or dict), ``"state"``
        (``(ds,)``) and ``"goal"`` (``(ds,)``). Returns ``(s as float32, info)``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"params", "state", "goal"}
        if unknown:
            raise UnknownNameError(f"unknown reset option(s) {sorted(unknown)}; allowed: "
                                   f"['params', 'state', 'goal']")
        if options.get("params") is not None:
            self._params = self._parse_params(options["params"])
        else:
            self._params = self.task.space.sample_uniform(1, self.np_random)[0]
        if options.get("state") is not None:
            state = self.task.validate_states(options["state"])
            if state.shape != (self.task.state_dim,):
                raise ValueError(f"options['state'] must have shape ({self.task.state_dim},), "
                                 f"got {state.shape}")
            self._state = state.copy()
        else:
            self._state = self.task.sample_states(1, self.np_random)[0]
        if options.get("goal") is not None:
            goal = np.asarray(options["goal"], dtype=np.float64)
            if goal.shape != (self.task.state_dim,) or not np.all(np.isfinite(goal)):
                raise ValueError(f"options['goal'] must be finite with shape "
                                 f"({self.task.state_dim},), got {goal!r}")
            self._goal = goal
        else:
            self._goal = None
        self._last_action = None
        self._t_end = None
        self._done = False
        info = {"params": self._params.copy(), "param_names": self.task.space.names}
        return self._state.astype(np.float32), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Simulate the push; the episode ends at once (``terminated=True``)."""
        if self._done or self._params is None or self._state is None:
            raise RuntimeError("each episode is one push: call reset() before step()")
        act = self.task.validate_actions(np.asarray(action, dtype=np.float64))
        if act.shape != (self.task.action_dim,):
            raise ValueError(f"action must have shape ({self.task.action_dim},) "
                             f"({list(self.task.action_names)}), got {act.shape}")
        result = self.task.simulate(self._params[None, :], self._state[None, None, :],
                                    act[None, None, :], nthread=1)
        next_state = result.next_states[0, 0]
        status = int(result.status[0, 0])
        reward = 0.0
        if self._goal is not None:
            reward = -float(np.linalg.norm(next_state - self._goal))
        self._last_action = act
        self._t_end = float(result.duration_s[0, 0])
        self._done = True
        info = {"status": status, "status_name": STATUS_NAMES[status],
                "duration_s": self._t_end, "params": self._params.copy(),
                "state": self._state.copy()}
        obs = np.clip(next_state, self.observation_space.low, self.observation_space.high)
        return obs.astype(np.float32), reward, True, False, info

    def render(self) -> np.ndarray | None:
        """RGB frame ``(360, 480, 3)`` uint8 in ``"rgb_array"`` mode, else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        if self._params is None or self._state is None:
            raise RuntimeError("call reset() before render()")
        action = self._last_action
        if action is None:  # before the push: show the start of a typical push
            action = self.task.sample_actions(self._state[None, :], np.random.default_rng(0))[0]
        return self.task.render(self._params, self._state, action, t=self._t_end)
