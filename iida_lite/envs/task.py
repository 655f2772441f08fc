"""The single-step task interface and the shared push-and-slide simulator.

A *single-step task* maps an environment's hidden parameters ``e`` (physical units), an initial
object observation ``s`` and one action ``a`` to the object observation ``s'`` at the end of the
push: one transition ``(s, a) -> s'`` per simulation. Both tasks of this package (Slide Puck and
Push Box) share the same mechanics, implemented here once:

* **Scene.** One free-jointed object on a table (the world ``z = 0`` plane) and a pusher on two
  slide joints (world x and y) driven by velocity actuators (``ctrl`` = desired pusher velocity in
  m/s, like a robot's tool speed). Every contact is an explicit ``<pair>``; all geoms have
  ``contype = conaffinity = 0``.
* **Push.** The pusher follows a trapezoidal speed profile along a fixed direction: it accelerates
  at ``push_accel`` (m/s^2) to the cruise speed ``v``, cruises, and decelerates at the same rate
  until it stops, having travelled ``push_distance`` m. The profile is sampled at the start of every
  step: ``ctrl_k = speed(k * dt) * (cos angle, sin angle)``.
* **End of an episode.** The first step after the push has finished at which the object is at
  rest gives ``STATUS_OK``: planar speed below ``rest_speed``, planar speed change over the step
  below ``rest_accel * dt`` (so that a puck turning round on a table tilted beyond its friction
  angle does not count as stopped), and, where set, yaw rate below ``rest_yaw_rate``. Leaving
  the table (``|x|`` or ``|y|`` beyond ``table_half_extent``) gives ``STATUS_OFF_TABLE``;
  reaching the step cap gives ``STATUS_NOT_STOPPED``. ``s'`` is the
  observation of the state at that step and ``duration_s`` its simulated time.
* **Island discovery is disabled** (``mjDSBL_ISLAND``): pointless for one object, and about
  20% of the step time of these scenes. Textures are small (64 px) because the compiler builds
  them on every compile (512 px textures made a compile take 6 ms instead of 1.1 ms).
* **Solver warm start is disabled** (``mjDSBL_WARMSTART``). ``mujoco.rollout`` starts every call
  from a zero warm start, so a chunked rollout would otherwise differ (slightly) from an
  uninterrupted ``mj_step`` loop. Without warm start both paths are bit-identical, at a cost in
  solver iterations too small to measure on these two-body scenes.

Two simulation paths give bit-identical results:

* ``simulate`` -- batched with ``mujoco.rollout``: one compiled model per environment (repeated
  for its ``K`` actions), ``nthread`` threads, time chunks of ``chunk_steps`` steps. After every
  chunk the finished rows are dropped and pending rows take their place, so the thread pool stays
  busy and no row runs far past its end.
* ``simulate_loop`` -- the plain reference: one model at a time, a Python loop of ``mj_step``.

Shapes: ``params (E, dp)``, ``states (E, K, ds)``, ``actions (E, K, da)`` and
``next_states (E, K, ds)``; ``E`` environments with ``K`` actions each.
"""

from __future__ import annotations

import abc
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from iida_lite.checks import count, float_array
from iida_lite.envs.family import ParameterSpace
from iida_lite.envs.render import render_frame
from iida_lite.envs.scene import SpecTemplate, push_duration, trapezoid_speed
from iida_lite.progress import progress_bar

STATUS_OK = 0
"""The object came to rest after the push (or, for a fixed-time end, the push completed)."""
STATUS_NOT_STOPPED = 1
"""The step cap was reached with the object still moving; ``s'`` is the state at the cap."""
STATUS_OFF_TABLE = 2
"""The object left the table bound; ``s'`` is the first state beyond it."""
STATUS_START_OVERLAP = 3
"""The pusher's start overlaps the object (Push Box only): nothing simulated, ``s' = s``."""

STATUS_NAMES: dict[int, str] = {
    STATUS_OK: "ok",
    STATUS_NOT_STOPPED: "not_stopped",
    STATUS_OFF_TABLE: "off_table",
    STATUS_START_OVERLAP: "start_overlap",
}


@dataclass(frozen=True)
class SimResult:
    """Outcome of a batch of single-step simulations.

    Attributes:
        next_states: ``(E, K, ds)`` object observation at the end of every episode.
        status: ``(E, K)`` int8, one of ``STATUS_OK``, ``STATUS_NOT_STOPPED``,
            ``STATUS_OFF_TABLE``, ``STATUS_START_OVERLAP``.
        duration_s: ``(E, K)`` simulated seconds until the end state.
        end_qpos: ``(E, K, nq)`` joint positions at the end state (the batched path; None from
            ``simulate_loop``): what the observation leaves out, e.g. the object's orientation.
    """

    next_states: np.ndarray
    status: np.ndarray
    duration_s: np.ndarray
    end_qpos: np.ndarray | None = None

    def summary(self) -> dict[str, int]:
        """Counts per status name plus ``"total"``, e.g. ``{"ok": 11980, ..., "total": 12000}``."""
        counts = {name: int(np.sum(self.status == code)) for code, name in STATUS_NAMES.items()}
        counts["total"] = int(self.status.size)
        return counts


@dataclass(frozen=True)
class PushPlan:
    """Pusher kinematics of ``n`` episodes (rows), derived from states and actions.

    Attributes:
        direction: ``(n, 2)`` unit push directions in the table frame.
        speed: ``(n,)`` cruise speeds, m/s.
        push_steps: ``(n,)`` number of steps after which the pusher has stopped (the rest test
            starts there).
        cap_steps: ``(n,)`` maximal number of steps of the episode.
    """

    direction: np.ndarray
    speed: np.ndarray
    push_steps: np.ndarray
    cap_steps: np.ndarray


class SingleStepTask(abc.ABC):
    """A family of one-push MuJoCo tasks: ``(e, s, a) -> s'``.

    Subclasses set the class attributes below, build the scene in ``_build_template`` and map
    parameters, states and actions onto it. Everything else (validation, batching, the
    reference loop, trajectories, rendering) lives here.

    Attributes:
        name: registry name, e.g. ``"slide_puck"``.
        space: the varied parameters ``e`` (physical units).
        state_names: names and units of the observation ``s`` (length ``ds``).
        action_names: names and units of the action ``a`` (length ``da``).
        action_low, action_high: documented action bounds, shape ``(da,)``.
        state_low, state_high: bounds of valid observations, shape ``(ds,)``.
        dt: simulation timestep, s.
        push_accel: pusher acceleration and deceleration, m/s^2.
        push_distance: pusher travel per push, m.
        rest_speed: planar object speed (m/s) below which the object counts as at rest.
        rest_accel: planar acceleration (m/s^2) below which the object counts as at rest.
        rest_yaw_rate: yaw rate (rad/s) below which the object counts as at rest, or ``None``.
        table_half_extent: the table bound (m) on ``|x|`` and ``|y|``.
        chunk_steps: steps per ``rollout`` call in ``simulate``.
        max_active_rows: episodes simulated together in ``simulate``.
        camera_distance: distance (m) of the camera of ``render`` from the object's start.
        object_half_height: half-height (m) of the object (its centre height before settling).
        version: the task's simulation version. Part of every dataset's recipe
            (``DatasetConfig.recipe``), which is how shipped checkpoints are found: bump it with
            any change that changes simulated transitions -- the scene, the push, the end rule,
            the samplers of states and actions (a change of the parameter ranges changes the
            recipe by itself, through ``ParameterSpace.digest``).
    """

    name: str
    version: int = 1
    space: ParameterSpace
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    action_low: np.ndarray
    action_high: np.ndarray
    state_low: np.ndarray
    state_high: np.ndarray
    dt: float
    push_accel: float
    push_distance: float
    rest_speed: float
    rest_accel: float = 0.01
    rest_yaw_rate: float | None = None
    table_half_extent: float = 1.5
    chunk_steps: int = 100
    max_active_rows: int = 2048
    camera_distance: float = 1.0
    object_half_height: float

    def __init__(self) -> None:
        self._template: SpecTemplate | None = None
        self._rest_z: float | None = None

    # ----------------------------------------------------------------- sizes and sampling
    @property
    def state_dim(self) -> int:
        """``ds``, the length of an observation."""
        return len(self.state_names)

    @property
    def action_dim(self) -> int:
        """``da``, the length of an action."""
        return len(self.action_names)

    @abc.abstractmethod
    def sample_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` initial object observations, shape ``(n, ds)``."""

    @abc.abstractmethod
    def sample_actions(self, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The data-collection action distribution given states ``(n, ds)``; ``(n, da)``."""

    # ----------------------------------------------------------------- scene hooks
    @abc.abstractmethod
    def _build_template(self) -> SpecTemplate:
        """Build the scene spec once, at nominal values."""

    @abc.abstractmethod
    def _apply_params(self, template: SpecTemplate, params: np.ndarray) -> None:
        """Write one parameter vector ``(dp,)`` (physical units) into the template spec."""

    @abc.abstractmethod
    def _initial_qpos(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """``(n, nq)`` initial joint positions for states ``(n, ds)`` and actions ``(n, da)``:
        the object's free joint first (7), then the pusher's two slides."""

    @abc.abstractmethod
    def _push_geometry(self, states: np.ndarray, actions: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Push angle (rad, table frame) and cruise speed (m/s) per row; both ``(n,)``."""

    @abc.abstractmethod
    def _max_duration(self, push_end_s: np.ndarray) -> np.ndarray:
        """Simulated-time cap (s) per row, given the push end times ``(n,)``."""

    @abc.abstractmethod
    def observe_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Object observation from joint positions ``(..., nq)``; returns ``(..., ds)``."""

    def _start_overlap(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """``(n,)`` bool: rows whose pusher start overlaps the object (never, by default)."""
        return np.zeros(len(states), dtype=bool)

    def _validate_state_values(self, flat: np.ndarray) -> None:
        """Task-specific checks of valid states ``(n, ds)``; raise ``ValueError`` (none here)."""
        return None

    # ----------------------------------------------------------------- validation
    def validate_params(self, params: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Check a parameter batch; return float64 ``(E, dp)``.

        Raises ``ValueError`` for a wrong shape, NaN/inf, or a value outside its range (naming
        the parameter and its range).
        """
        arr = float_array(f"{self.name}: params", params)
        if arr.ndim != 2:
            raise ValueError(f"{self.name}: params must have shape (E, {self.space.dim}) with "
                             f"columns {list(self.space.names)}; got shape {arr.shape}")
        return self.space.validate(arr)

    def validate_states(self, states: np.ndarray | Sequence[Any]) -> np.ndarray:
        """Check observations of any leading shape ``(..., ds)``; return float64.

        Raises ``ValueError`` for a wrong last dimension, NaN/inf, or a value outside
        ``[state_low, state_high]`` (naming the coordinate and its bounds).
        """
        arr = float_array(f"{self.name}: states", states)
        if arr.ndim < 1 or arr.shape[-1] != self.state_dim:
            raise ValueError(f"{self.name}: states must have shape (..., {self.state_dim}) with "
                             f"coordinates {list(self.state_names)}; got shape {arr.shape}")
        flat = arr.reshape(-1, self.state_dim)
        self._check_box("state", flat, self.state_names, self.state_low, self.state_high, 1e-9)
        self._validate_state_values(flat)
        return arr

    def validate_actions(self, actions: np.ndarray | Sequence[Any]) -> np.ndarray:
        """Check actions of any leading shape ``(..., da)``; return a float64 copy.

        Values up to ``1e-6`` of the range outside the bounds (float32 rounding, e.g. from a
        Gymnasium ``Box``) are clipped; anything further out raises ``ValueError`` naming the
        action coordinate and its bounds, as do a wrong last dimension and NaN/inf.
        """
        arr = float_array(f"{self.name}: actions", actions).copy()  # clipped in place below
        if arr.ndim < 1 or arr.shape[-1] != self.action_dim:
            raise ValueError(f"{self.name}: actions must have shape (..., {self.action_dim}) with "
                             f"coordinates {list(self.action_names)}; got shape {arr.shape}")
        flat = arr.reshape(-1, self.action_dim)
        self._check_box("action", flat, self.action_names, self.action_low, self.action_high,
                        1e-6)
        np.clip(arr, self.action_low, self.action_high, out=arr)
        return arr

    def _check_box(self, what: str, flat: np.ndarray, names: Sequence[str], low: np.ndarray,
                   high: np.ndarray, rel_tol: float) -> None:
        if not np.all(np.isfinite(flat)):
            bad = [names[j] for j in range(flat.shape[1]) if not np.all(np.isfinite(flat[:, j]))]
            raise ValueError(f"{self.name}: {what} values must be finite; NaN or inf in {bad}")
        tol = rel_tol * (high - low)
        for j, nm in enumerate(names):
            col = flat[:, j]
            if col.size and (col.min() < low[j] - tol[j] or col.max() > high[j] + tol[j]):
                raise ValueError(f"{self.name}: {what} {nm!r} must lie in [{low[j]:.6g}, "
                                 f"{high[j]:.6g}]; got values in [{col.min():.6g}, "
                                 f"{col.max():.6g}]")

    def _validate_batch(self, params: Any, states: Any, actions: Any
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validate ``params (E, dp)``, ``states (E, K, ds)``, ``actions (E, K, da)`` together."""
        p = self.validate_params(params)
        s = self.validate_states(states)
        a = self.validate_actions(actions)
        e = p.shape[0]
        if s.ndim != 3 or s.shape[0] != e:
            raise ValueError(f"{self.name}: states must have shape (E, K, {self.state_dim}) with "
                             f"E={e} (one row per parameter vector); got shape {s.shape}")
        if a.ndim != 3 or a.shape[:2] != s.shape[:2]:
            raise ValueError(f"{self.name}: actions must have shape (E, K, {self.action_dim}) "
                             f"matching states (E, K) = {s.shape[:2]}; got shape {a.shape}")
        return p, s, a

    # ----------------------------------------------------------------- models
    def template(self) -> SpecTemplate:
        """The (lazily built) spec template all models are compiled from."""
        if self._template is None:
            self._template = self._build_template()
            opt = self._template.spec.option
            opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_WARMSTART
                                 | mujoco.mjtDisableBit.mjDSBL_ISLAND)
        return self._template

    def build_model(self, params: np.ndarray | Sequence[float]) -> mujoco.MjModel:
        """Compile the scene for one parameter vector ``(dp,)`` in physical units.

        The values are written into the spec template and compiled, so derived quantities
        (inertia from geom mass, body COMs, subtree masses) are all consistent.
        """
        vec = self.space.validate(params)
        if vec.ndim != 1:
            raise ValueError(f"{self.name}: build_model takes one parameter vector of shape "
                             f"({self.space.dim},); got shape {vec.shape}")
        template = self.template()
        self._apply_params(template, vec)
        return template.spec.compile()

    def rest_height(self) -> float:
        """Height (m) of the object's centre at rest on the nominal table: the object is dropped
        from ``object_half_height`` and settles into the soft contact (computed once)."""
        if self._rest_z is None:
            model = self.build_model(self.space.nominal())
            data = mujoco.MjData(model)
            data.qpos[:7] = [0.0, 0.0, self.object_half_height, 1.0, 0.0, 0.0, 0.0]
            data.qpos[7:9] = [-1.0, -1.0]  # pusher out of the way
            for _ in range(int(round(0.5 / model.opt.timestep))):
                mujoco.mj_step(model, data)
            self._rest_z = float(data.qpos[2])
        return self._rest_z

    # ----------------------------------------------------------------- planning
    def plan(self, states: np.ndarray, actions: np.ndarray) -> PushPlan:
        """Pusher kinematics for validated ``states (n, ds)`` and ``actions (n, da)``."""
        angle, speed = self._push_geometry(states, actions)
        direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        t_push = push_duration(speed, self.push_accel, self.push_distance)
        push_steps = np.ceil(t_push / self.dt - 1e-9).astype(np.int64)
        cap_steps = np.round(self._max_duration(t_push) / self.dt).astype(np.int64)
        return PushPlan(direction, speed, push_steps, np.maximum(cap_steps, push_steps + 1))

    def controls(self, plan: PushPlan, rows: np.ndarray, step0: np.ndarray, nstep: int
                 ) -> np.ndarray:
        """Actuator controls ``(len(rows), nstep, 2)`` for steps ``step0 .. step0 + nstep - 1``."""
        t = (step0[:, None] + np.arange(nstep)[None, :]) * self.dt
        speed = trapezoid_speed(t, plan.speed[rows], self.push_accel, self.push_distance)
        return speed[:, :, None] * plan.direction[rows][:, None, :]

    def _initial_states(self, model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
        """FULLPHYSICS states ``(n, nstate)`` at time 0, at rest, with joint positions ``qpos``."""
        nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        x0 = np.zeros((len(qpos), nstate))
        x0[:, 1:1 + model.nq] = qpos  # layout: time | qpos | qvel | ... (checked in tests)
        return x0

    def _events(self, qpos_xy: np.ndarray, qvel: np.ndarray, prev_vxy: np.ndarray,
                n_done: np.ndarray, push_steps: np.ndarray, cap_steps: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """End flags of states after ``n_done`` steps; arrays broadcast together.

        Args:
            qpos_xy: ``(..., 2)`` object x, y.
            qvel: ``(..., 6)`` object free-joint velocity (linear world, angular local).
            prev_vxy: ``(..., 2)`` object planar velocity one step earlier.
            n_done: steps taken, broadcastable to ``(...)``.
            push_steps, cap_steps: per-row step counts, broadcastable to ``(...)``.

        Returns:
            ``(ended, status)``: bool and int8 arrays of shape ``(...)``.
        """
        bound = self.table_half_extent
        off = (np.abs(qpos_xy[..., 0]) > bound) | (np.abs(qpos_xy[..., 1]) > bound)
        vx, vy = qvel[..., 0], qvel[..., 1]
        ax, ay = vx - prev_vxy[..., 0], vy - prev_vxy[..., 1]
        dv_max = self.rest_accel * self.dt
        rest = ((n_done >= push_steps) & (vx * vx + vy * vy < self.rest_speed * self.rest_speed)
                & (ax * ax + ay * ay < dv_max * dv_max))
        if self.rest_yaw_rate is not None:
            wz = qvel[..., 5]
            rest &= wz * wz < self.rest_yaw_rate * self.rest_yaw_rate
        capped = n_done >= cap_steps
        status = np.where(off, STATUS_OFF_TABLE,
                          np.where(rest, STATUS_OK, STATUS_NOT_STOPPED)).astype(np.int8)
        return off | rest | capped, status

    # ----------------------------------------------------------------- batched path
    def simulate(self, params: Any, states: Any, actions: Any, nthread: int | None = None,
                 progress: bool = False) -> SimResult:
        """Simulate ``E x K`` pushes with ``mujoco.rollout`` (see the module docstring).

        Args:
            params: ``(E, dp)`` parameter vectors, physical units.
            states: ``(E, K, ds)`` initial observations.
            actions: ``(E, K, da)`` actions.
            nthread: rollout threads (default ``os.cpu_count()``).
            progress: show a ``tqdm.auto`` bar over finished pushes.

        Returns:
            ``SimResult`` with ``next_states (E, K, ds)``, ``status`` and ``duration_s (E, K)``.
            Everything is validated before anything is simulated.
        """
        nthread = count("nthread", nthread, optional=True) or os.cpu_count() or 1
        p, s, a = self._validate_batch(params, states, actions)
        n_env, k = s.shape[:2]
        n = n_env * k
        flat_s = s.reshape(n, self.state_dim)
        flat_a = a.reshape(n, self.action_dim)
        plan = self.plan(flat_s, flat_a)
        overlap = self._start_overlap(flat_s, flat_a)
        models = [self.build_model(row) for row in p]
        env_of_row = np.repeat(np.arange(n_env), k)
        model0 = models[0] if models else None

        next_states = flat_s.copy()
        status = np.full(n, STATUS_START_OVERLAP, dtype=np.int8)
        duration = np.zeros(n)
        pending = np.flatnonzero(~overlap)
        qpos0 = self._initial_qpos(flat_s, flat_a)
        end_qpos = qpos0.copy()
        if len(pending) == 0:
            return self._result(next_states, status, duration, n_env, k, end_qpos)
        x0 = self._initial_states(model0, qpos0)
        nq = model0.nq
        qv = 1 + nq  # offset of qvel in the FULLPHYSICS state


        bar = progress_bar(total=n, desc=f"{self.name}: pushes", disable=not progress, leave=False)
        bar.update(int(overlap.sum()))
        datas = [mujoco.MjData(model0) for _ in range(nthread)]
        runner = mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0)
        try:
            rows = np.empty(0, dtype=np.int64)
            step0 = np.empty(0, dtype=np.int64)
            x = np.empty((0, x0.shape[1]))
            next_pending = 0
            while len(rows) or next_pending < len(pending):
                take = pending[next_pending:next_pending + self.max_active_rows - len(rows)]
                next_pending += len(take)
                rows = np.concatenate([rows, take])
                step0 = np.concatenate([step0, np.zeros(len(take), dtype=np.int64)])
                x = np.concatenate([x, x0[take]])
                nstep = int(min(self.chunk_steps, np.max(plan.cap_steps[rows] - step0)))
                ctrl = self.controls(plan, rows, step0, nstep)
                chunk_models = [models[e] for e in env_of_row[rows]]
                traj, _ = runner.rollout(chunk_models, datas, x, ctrl)
                n_done = step0[:, None] + np.arange(1, nstep + 1)[None, :]
                vel = traj[:, :, qv:qv + 2]
                prev = np.concatenate([x[:, None, qv:qv + 2], vel[:, :-1]], axis=1)
                ended, stat = self._events(traj[:, :, 1:3], traj[:, :, qv:qv + 6], prev, n_done,
                                           plan.push_steps[rows, None], plan.cap_steps[rows, None])
                any_end = ended.any(axis=1)
                first = np.argmax(ended, axis=1)
                fin = np.flatnonzero(any_end)
                if len(fin):
                    end_state = traj[fin, first[fin]]
                    r = rows[fin]
                    next_states[r] = self.observe_qpos(end_state[:, 1:1 + nq])
                    end_qpos[r] = end_state[:, 1:1 + nq]
                    status[r] = stat[fin, first[fin]]
                    duration[r] = n_done[fin, first[fin]] * self.dt
                    bar.update(len(fin))
                keep = np.flatnonzero(~any_end)
                rows, step0, x = rows[keep], step0[keep] + nstep, traj[keep, -1].copy()
        finally:
            runner.close()
            bar.close()
        return self._result(next_states, status, duration, n_env, k, end_qpos)

    def _result(self, next_states: np.ndarray, status: np.ndarray, duration: np.ndarray,
                n_env: int, k: int, end_qpos: np.ndarray) -> SimResult:
        return SimResult(next_states.reshape(n_env, k, self.state_dim),
                         status.reshape(n_env, k), duration.reshape(n_env, k),
                         end_qpos.reshape(n_env, k, -1))

    # ----------------------------------------------------------------- reference path
    def simulate_loop(self, params: Any, states: Any, actions: Any) -> SimResult:
        """The plain reference path: one model at a time, a Python loop of ``mj_step``.

        Same arguments, validation and result as ``simulate`` (bit-identical values).
        """
        p, s, a = self._validate_batch(params, states, actions)
        n_env, k = s.shape[:2]
        next_states = s.copy()
        status = np.full((n_env, k), STATUS_START_OVERLAP, dtype=np.int8)
        duration = np.zeros((n_env, k))
        for e in range(n_env):
            plan = self.plan(s[e], a[e])
            overlap = self._start_overlap(s[e], a[e])
            qpos0 = self._initial_qpos(s[e], a[e])
            model = self.build_model(p[e])
            data = mujoco.MjData(model)
            for j in np.flatnonzero(~overlap):
                end_qpos, stat, steps, _ = self._run_one(model, data, qpos0[j], plan, j)
                next_states[e, j] = self.observe_qpos(end_qpos)
                status[e, j] = stat
                duration[e, j] = steps * self.dt
        return SimResult(next_states, status, duration)

    def _run_one(self, model: mujoco.MjModel, data: mujoco.MjData, qpos0: np.ndarray,
                 plan: PushPlan, row: int, stride: int | None = None, max_steps: int | None = None
                 ) -> tuple[np.ndarray, int, int, list[np.ndarray]]:
        """Step one episode from rest at ``qpos0`` until its end (or ``max_steps``).

        Returns the end qpos ``(nq,)``, the status, the number of steps and, with ``stride``,
        the qpos every ``stride`` steps (including the start and the end).
        """
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos0
        cap = int(plan.cap_steps[row])
        push_steps = int(plan.push_steps[row])
        ctrl = self.controls(plan, np.array([row]), np.zeros(1, dtype=np.int64), cap)[0]
        rest2 = self.rest_speed * self.rest_speed
        dv_max = self.rest_accel * self.dt
        dv2 = dv_max * dv_max
        yaw2 = None if self.rest_yaw_rate is None else self.rest_yaw_rate * self.rest_yaw_rate
        bound = self.table_half_extent
        limit = cap if max_steps is None else min(cap, int(max_steps))
        frames = [data.qpos.copy()] if stride else []
        qpos, qvel = data.qpos, data.qvel
        stat, steps = STATUS_NOT_STOPPED, 0
        vx, vy = qvel[0], qvel[1]
        for step in range(limit):
            data.ctrl[:] = ctrl[step]
            mujoco.mj_step(model, data)
            steps = step + 1
            if stride and steps % stride == 0:
                frames.append(qpos.copy())
            if abs(qpos[0]) > bound or abs(qpos[1]) > bound:
                stat = STATUS_OFF_TABLE
                break
            prev_vx, prev_vy = vx, vy
            vx, vy = qvel[0], qvel[1]
            if steps >= push_steps and vx * vx + vy * vy < rest2:
                ax, ay = vx - prev_vx, vy - prev_vy
                if ax * ax + ay * ay < dv2 and (yaw2 is None or qvel[5] * qvel[5] < yaw2):
                    stat = STATUS_OK
                    break
        if stride and (not frames or steps % stride != 0):
            frames.append(qpos.copy())
        return qpos.copy(), stat, steps, frames

    # ----------------------------------------------------------------- one push, for plots
    def _one(self, params: Any, state: Any, action: Any
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, s, a = self._validate_batch(np.asarray(params, float)[None, :],
                                       np.asarray(state, float)[None, None, :],
                                       np.asarray(action, float)[None, None, :])
        return p[0], s[0], a[0]

    def trajectory(self, params: Any, state: Any, action: Any, stride: int = 10) -> np.ndarray:
        """Object observation over time of ONE push, for plotting paths on the table.

        Args:
            params: ``(dp,)`` parameter vector; state: ``(ds,)``; action: ``(da,)``.
            stride: keep every ``stride``-th step (``stride * dt`` seconds apart).

        Returns:
            ``(T, ds)``: the start, every ``stride``-th step, and the end state (``s'``).
        """
        stride = count("stride", stride)
        p, s, a = self._one(params, state, action)
        if self._start_overlap(s, a)[0]:
            return s.copy()
        model = self.build_model(p)
        _, _, _, frames = self._run_one(model, mujoco.MjData(model), self._initial_qpos(s, a)[0],
                                        self.plan(s, a), 0, stride=int(stride))
        return self.observe_qpos(np.asarray(frames))

    def render(self, params: Any, state: Any, action: Any, t: float | None = None,
               width: int = 480, height: int = 360) -> np.ndarray:
        """RGB frame ``(height, width, 3)`` uint8 of the scene at the start (``t=None``) or
        after ``t`` simulated seconds of the push (at most until the episode ends).

        Raises ``RenderUnavailableError`` when no OpenGL context can be made.
        """
        p, s, a = self._one(params, state, action)
        model = self.build_model(p)
        data = mujoco.MjData(model)
        qpos0 = self._initial_qpos(s, a)[0]
        if t is None or self._start_overlap(s, a)[0]:
            data.qpos[:] = qpos0
        else:
            if t < 0:
                raise ValueError(f"t must be >= 0 seconds, got {t}")
            self._run_one(model, data, qpos0, self.plan(s, a), 0,
                          max_steps=int(round(t / self.dt)))
        mujoco.mj_forward(model, data)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = [qpos0[0], qpos0[1], 0.0]
        camera.distance = self.camera_distance
        camera.azimuth = 90.0
        camera.elevation = -50.0
        return render_frame(model, data, width, height, camera=camera)
