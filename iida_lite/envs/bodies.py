"""The multi-step families: Gymnasium's Hopper, Swimmer and Humanoid with varied bodies.

Each family loads the standard model that ships with Gymnasium
(``gymnasium/envs/mujoco/assets/<body>.xml``) into one ``mujoco.MjSpec`` template, edits the
template for a parameter vector ``e`` and recompiles it (``build_model``). Compilation derives
masses, inertias, body COMs and subtree masses from the geoms (``inertiafromgeom``), so every
derived quantity is consistent -- unlike runtime edits of ``body_mass`` or ``geom_size``, whose
inertia goes stale (``iida_lite.envs.original_edits`` rebuilds those edits to measure them).
Edits only change values (mass, density, size, fromto, pos), never add or remove elements, so all
models of a family share one size signature and can share one ``mujoco.rollout`` batch.

**State.** ``s`` is the raw physical state ``qpos ⊕ qvel`` (``state_dim = nq + nv``; float64 in
simulation), never Gymnasium's observation, which clips (Hopper ``qvel`` to ±10) and drops the
horizontal position. ``state_names`` lists every coordinate with its unit:

* Hopper (12 = 6 + 6): ``rootx`` (m), ``rootz`` (m; torso height, 1.25 at reset, the joint has
  ``ref = 1.25``), ``rooty`` (rad, torso pitch), ``thigh_joint``, ``leg_joint``, ``foot_joint``
  (rad), then their six velocities (m/s, rad/s).
* Swimmer (10 = 5 + 5): ``slider1``, ``slider2`` (m, x and y of the torso frame),
  ``free_body_rot`` (rad), ``motor1_rot``, ``motor2_rot`` (rad), then their five velocities.
* Humanoid (47 = 24 + 23): the free root joint (x, y, z in m; quaternion w, x, y, z), 17 hinge
  angles (rad); then the root's linear velocity (m/s, world frame), angular velocity (rad/s, body
  frame) and 17 hinge velocities (rad/s).

``observation(states)`` maps states to the Gymnasium v5 observation (a pure function); the
behaviour policy reads it.

**Fixed changes to Gymnasium's models**, the same for every environment (documented deviations):

* Solver warm start is disabled (``mjDSBL_WARMSTART``): ``mujoco.rollout`` starts every call from
  a zero warm start, so without this a path collected one control step per call, a relabelled
  step and a plain ``mj_step`` loop would differ slightly. With it they are bit-identical.
* Humanoid uses MuJoCo's default Newton solver instead of Gymnasium's PGS (50 iterations): without
  a warm start PGS often runs all 50 iterations; Newton converges in 2-3 to the same (convex,
  soft-contact) solution and is faster.
* Humanoid: contacts between the left and the right leg (thigh, shin, foot) and between the two
  lower arms are excluded. At ``thigh_offset`` below about 0.085 m the two feet (spheres of radius
  0.075 m, 2 * offset - 0.02 m apart) overlap in the reset pose, and long forearms on short upper
  arms (``lower_arm_length - upper_arm_length > 0.13`` m) make the hands overlap; the exclusions
  keep every reset pose of the parameter box free of penetration (checked by ``reset_contacts``
  over all corners of the box in ``tests/test_bodies.py``).

**Parameters.** Masses are set as geom mass / density through the spec. The paper's "length"
parameters of Hopper and Swimmer have the ranges of the capsule **radii** (the original code
edited ``geom_size[:, 0]``), so they are implemented, and named, as radii (``torso_radius``...);
with the mass given separately, a radius changes the inertia tensor (the mass distribution), the
collision shape and, for the Swimmer, the fluid drag (the legacy fluid model sizes its box from
inertia and mass), not the total mass. Humanoid's arm lengths edit the capsules' ``fromto``, the
elbow (lower-arm body) and the hand, on **both** arms, and ``lower_arm_length`` edits the lower
arm (the original code rewrote the upper arm instead).
"""

from __future__ import annotations

import abc
import importlib.resources
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from iida_lite.checks import choice, float_array
from iida_lite.envs.family import Parameter, ParameterSpace

BODIES: tuple[str, ...] = ("hopper", "swimmer", "humanoid")
"""Names accepted by ``get_body``."""

FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS


def gym_asset(filename: str) -> Path:
    """Path of a model file shipped with Gymnasium, e.g. ``gym_asset("hopper.xml")``."""
    path = Path(str(importlib.resources.files("gymnasium") / "envs" / "mujoco" / "assets"
                    / filename))
    if not path.exists():
        raise FileNotFoundError(f"Gymnasium's model {filename!r} not found at {path}; install "
                                "gymnasium[mujoco]")
    return path


def capsule_volume(radius: float, length: float) -> float:
    """Volume (m^3) of a capsule: a cylinder of ``length`` (m) with two hemispherical caps."""
    return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3


def sphere_volume(radius: float) -> float:
    """Volume (m^3) of a sphere of ``radius`` (m)."""
    return 4.0 / 3.0 * math.pi * radius**3


def size_signature(model: mujoco.MjModel) -> tuple[int, ...]:
    """The sizes ``mujoco.rollout`` requires to match across a batch of models."""
    return (model.nq, model.nv, model.nu, model.na, model.nbody, model.ngeom, model.njnt,
            model.nsensordata, model.nmocap, model.nuserdata,
            mujoco.mj_stateSize(model, FULLPHYSICS))


@dataclass(frozen=True)
class ResetContacts:
    """Contacts of the reset pose (``qpos0``, zero velocity) of one model.

    Attributes:
        n_contacts: active contacts (distance below the geom margins).
        min_distance: smallest signed contact distance in m (``inf`` without contacts); negative
            means penetration.
        pairs: ``(geom1, geom2, distance)`` of every contact.
    """

    n_contacts: int
    min_distance: float
    pairs: tuple[tuple[str, str, float], ...]


class BodyFamily(abc.ABC):
    """A family of one Gymnasium body with varied masses and geometry.

    Attributes (class level):
        name: registry name (``"hopper"``...).
        xml: Gymnasium's model file.
        frame_skip: physics steps per control step, as Gymnasium v5.
        reset_noise_scale: half-width of the uniform reset noise on ``qpos`` and ``qvel``, as v5.
        max_path_steps: path cap in control steps (Gymnasium's ``max_episode_steps``).
        terminates: whether paths stop at the first unhealthy state (Hopper, Humanoid).
        policy_body: the family whose policy and dataset sizes an extension borrows.
        version: the body's simulation version, part of every dataset's recipe
            (``MultiStepConfig.recipe``), which is how shipped checkpoints are found: bump it
            with any change to the model edits, the stepping or the reset that changes paths or
            relabelled transitions (``revision`` names variants such as the Humanoid's foot
            axis; a changed parameter range changes the recipe through
            ``ParameterSpace.digest``).
        space: the varied parameters (built in ``__init__``).

    All arrays of states have shape ``(..., state_dim)`` with ``state_dim = nq + nv``; actions
    ``(..., action_dim)`` with ``action_dim = nu``, in the actuators' control units (Gymnasium's
    ``[-1, 1]`` for Hopper and Swimmer, ``[-0.4, 0.4]`` for Humanoid).

    The template spec is edited in place by ``build_model``: do not call it from several threads.
    """

    name: str
    xml: str
    frame_skip: int
    reset_noise_scale: float
    max_path_steps: int = 1000
    terminates: bool = False
    #: family whose behaviour policy and dataset sizes this one borrows (None: its own name)
    policy_body: str | None = None
    version: int = 1

    def __init__(self) -> None:
        self._spec = mujoco.MjSpec.from_file(str(gym_asset(self.xml)))
        self._spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART
        self._prepare(self._spec)
        self._nominal_model = self._spec.compile()  # before any edit: Gymnasium's values
        self.space = self._make_space(self._nominal_model)
        self._nominal_model = self.build_model(self.space.nominal())
        m = self._nominal_model
        self.nq, self.nv, self.nu = int(m.nq), int(m.nv), int(m.nu)
        self.nstate = int(mujoco.mj_stateSize(m, FULLPHYSICS))
        if self.nstate != 1 + self.nq + self.nv:  # time | qpos | qvel, nothing else
            raise RuntimeError(f"{self.name}: unexpected FULLPHYSICS layout of size "
                               f"{self.nstate} (nq={self.nq}, nv={self.nv})")
        self.state_names = _state_names(m)
        self.action_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
                                  or m.joint(int(m.actuator_trnid[i, 0])).name
                                  for i in range(self.nu))
        self.action_low = m.actuator_ctrlrange[:, 0].copy()
        self.action_high = m.actuator_ctrlrange[:, 1].copy()
        self.qpos0 = m.qpos0.copy()

    @property
    def revision(self) -> str:
        """What this family's data depends on beyond its parameters and Gymnasium's XML, for
        cache keys ("" when nothing: the keys of data made before the property existed)."""
        return ""

    # ----------------------------------------------------------------- hooks
    def _prepare(self, spec: mujoco.MjSpec) -> None:  # noqa: B027 - optional hook
        """Fixed, parameter-independent edits of the template (none by default)."""

    @abc.abstractmethod
    def _make_space(self, model: mujoco.MjModel) -> ParameterSpace:
        """The parameter space; defaults are read from Gymnasium's compiled ``model``."""

    @abc.abstractmethod
    def _apply(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        """Write every parameter of ``p`` (physical units) into the template spec."""

    @abc.abstractmethod
    def observation(self, states: np.ndarray) -> np.ndarray:
        """Gymnasium v5 observation of raw states ``(..., state_dim)``."""

    def healthy(self, states: np.ndarray) -> np.ndarray:
        """Gymnasium v5 health of states ``(..., state_dim)``: bool ``(...)`` (always True)."""
        return np.ones(np.shape(states)[:-1], dtype=bool)

    def forward_position(self, states: np.ndarray) -> np.ndarray:
        """Forward (world x) position in m of the root, ``(...)``."""
        return np.asarray(states)[..., 0]

    # ----------------------------------------------------------------- sizes
    @property
    def state_dim(self) -> int:
        return self.nq + self.nv

    @property
    def action_dim(self) -> int:
        return self.nu

    @property
    def dt(self) -> float:
        """Duration (s) of one control step: ``timestep * frame_skip``."""
        return float(self._nominal_model.opt.timestep) * self.frame_skip

    @property
    def nominal_model(self) -> mujoco.MjModel:
        """The model at the nominal parameters (shared; do not edit)."""
        return self._nominal_model

    # ----------------------------------------------------------------- models
    def build_model(self, params: np.ndarray | Sequence[float]) -> mujoco.MjModel:
        """Compile the body for one parameter vector ``(dp,)`` in physical units.

        Raises ``ValueError`` (shape, NaN, range) before touching the template.
        """
        vec = self.space.validate(params)
        if vec.ndim != 1:
            raise ValueError(f"{self.name}: build_model takes one parameter vector of shape "
                             f"({self.space.dim},); got shape {vec.shape}")
        self._apply(self._spec, self.space.to_dict(vec))
        return self._spec.compile()

    def build_models(self, params: np.ndarray) -> list[mujoco.MjModel]:
        """One model per row of ``params (E, dp)``; all share one size signature."""
        arr = self.space.validate(params)
        if arr.ndim != 2:
            raise ValueError(f"{self.name}: params must have shape (E, {self.space.dim}); got "
                             f"{arr.shape}")
        return [self.build_model(row) for row in arr]

    # ----------------------------------------------------------------- states
    def validate_states(self, states: Any) -> np.ndarray:
        """Check raw states ``(..., state_dim)``: shape and finiteness; return float64."""
        return self._finite_rows(float_array(f"{self.name}: states", states), self.state_dim,
                                 "states", f"qpos {self.nq} + qvel {self.nv}")

    def _finite_rows(self, arr: np.ndarray, width: int, what: str, layout: str) -> np.ndarray:
        """``arr`` of shape ``(..., width)`` with finite values, else ``ValueError``."""
        if arr.ndim < 1 or arr.shape[-1] != width:
            raise ValueError(f"{self.name}: {what} must have shape (..., {width}) ({layout}); "
                             f"got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{self.name}: {what} contain NaN or inf")
        return arr

    def validate_actions(self, actions: Any) -> np.ndarray:
        """Check actions ``(..., action_dim)``: shape, finiteness and the control range.

        Values up to 1e-6 of the range outside it (float32 rounding) are clipped; anything further
        raises ``ValueError`` naming the actuator and its range.
        """
        arr = self._finite_rows(float_array(f"{self.name}: actions", actions), self.action_dim,
                                "actions", str(list(self.action_names)))
        flat = arr.reshape(-1, self.action_dim)
        tol = 1e-6 * (self.action_high - self.action_low)
        for j, nm in enumerate(self.action_names):
            col = flat[:, j]
            if col.size and (col.min() < self.action_low[j] - tol[j]
                             or col.max() > self.action_high[j] + tol[j]):
                raise ValueError(f"{self.name}: action {nm!r} must lie in "
                                 f"[{self.action_low[j]:.4g}, {self.action_high[j]:.4g}]; got "
                                 f"values in [{col.min():.4g}, {col.max():.4g}]")
        return np.clip(arr, self.action_low, self.action_high)

    def initial_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` reset states ``(n, state_dim)`` as Gymnasium v5: ``qpos0`` and zero velocity plus
        uniform noise of half-width ``reset_noise_scale`` on every coordinate (a free joint's
        quaternion is renormalised)."""
        c = self.reset_noise_scale
        qpos = self.qpos0[None, :] + rng.uniform(-c, c, size=(n, self.nq))
        qvel = rng.uniform(-c, c, size=(n, self.nv))
        self._normalise_quaternions(qpos)
        return np.concatenate([qpos, qvel], axis=1)

    def _normalise_quaternions(self, qpos: np.ndarray) -> None:
        m = self._nominal_model
        for j in range(m.njnt):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                a = int(m.jnt_qposadr[j]) + 3
                qpos[:, a:a + 4] /= np.linalg.norm(qpos[:, a:a + 4], axis=1, keepdims=True)

    def to_fullphysics(self, states: np.ndarray) -> np.ndarray:
        """FULLPHYSICS states ``(n, 1 + nq + nv)`` (time 0 | qpos | qvel) of ``(n, state_dim)``
        raw states."""
        states = np.asarray(states, dtype=np.float64)
        x0 = np.zeros((states.shape[0], self.nstate))
        x0[:, 1:] = states
        return x0

    @staticmethod
    def from_fullphysics(x: np.ndarray) -> np.ndarray:
        """Raw states ``(..., nq + nv)`` from FULLPHYSICS states ``(..., 1 + nq + nv)``."""
        return np.asarray(x)[..., 1:]

    # ----------------------------------------------------------------- one step, reference
    def step_loop(self, model: mujoco.MjModel, state: np.ndarray, action: np.ndarray,
                  data: mujoco.MjData | None = None) -> np.ndarray:
        """The plain reference of one control step: reset, set ``qpos, qvel`` from ``state``
        ``(state_dim,)``, hold ``action`` ``(action_dim,)`` for ``frame_skip`` ``mj_step`` calls;
        returns the next state ``(state_dim,)``."""
        data = mujoco.MjData(model) if data is None else data
        mujoco.mj_resetData(model, data)
        data.qpos[:] = state[:self.nq]
        data.qvel[:] = state[self.nq:]
        data.ctrl[:] = action
        for _ in range(self.frame_skip):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel])

    # ----------------------------------------------------------------- checks
    def reset_contacts(self, params: np.ndarray | Sequence[float]) -> ResetContacts:
        """Contacts of the reset pose (``qpos0``, zero velocity) under ``params (dp,)``."""
        model = self.build_model(params)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        pairs = []
        for i in range(data.ncon):
            c = data.contact[i]
            pairs.append((model.geom(int(c.geom[0])).name or f"geom{int(c.geom[0])}",
                          model.geom(int(c.geom[1])).name or f"geom{int(c.geom[1])}",
                          float(c.dist)))
        dmin = min((p[2] for p in pairs), default=math.inf)
        return ResetContacts(len(pairs), dmin, tuple(pairs))

    def describe(self) -> str:
        """Parameter table plus the state and action layout."""
        return (f"{self.name}: frame_skip {self.frame_skip}, dt {self.dt:g} s, state "
                f"{self.state_dim} (qpos {self.nq} + qvel {self.nv}), action {self.action_dim}\n"
                + self.space.describe())


def _state_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """Names with units of ``qpos ⊕ qvel``, joint by joint."""
    pos: list[str] = []
    vel: list[str] = []
    for j in range(model.njnt):
        nm = model.joint(j).name
        t = model.jnt_type[j]
        if t == mujoco.mjtJoint.mjJNT_FREE:
            pos += [f"{nm}_{c} (m)" for c in "xyz"] + [f"{nm}_q{c} (-)" for c in "wxyz"]
            vel += [f"{nm}_v{c} (m/s)" for c in "xyz"] + [f"{nm}_w{c} (rad/s)" for c in "xyz"]
        elif t == mujoco.mjtJoint.mjJNT_SLIDE:
            pos.append(f"{nm} (m)")
            vel.append(f"{nm}_vel (m/s)")
        elif t == mujoco.mjtJoint.mjJNT_HINGE:
            pos.append(f"{nm} (rad)")
            vel.append(f"{nm}_vel (rad/s)")
        else:  # ball joints do not occur in these models
            raise ValueError(f"unsupported joint type {t} of joint {nm!r}")
    return tuple(pos + vel)


# ===================================================================== Hopper
class HopperFamily(BodyFamily):
    """Gymnasium's Hopper (v5 XML) with varied link masses and capsule radii.

    Masses set the geom mass of each link (one capsule per link). The paper's torso/thigh/leg
    "length" has the range of the capsule radius (Gymnasium: 0.05 / 0.05 / 0.04 m; the foot's
    0.06 m stays fixed), so it is varied as the radius: it changes the link's inertia tensor and
    its collision shape. True link lengths are not varied.
    """

    name = "hopper"
    xml = "hopper.xml"
    frame_skip = 4
    reset_noise_scale = 5e-3
    terminates = True
    links = ("torso", "thigh", "leg", "foot")

    def _make_space(self, model: mujoco.MjModel) -> ParameterSpace:
        mass_range = {"torso": (2.0, 4.5), "thigh": (2.5, 4.5), "leg": (1.5, 3.5),
                      "foot": (4.0, 6.0)}
        radius_range = {"torso": (0.04, 0.06), "thigh": (0.04, 0.05), "leg": (0.03, 0.05)}
        params = [Parameter(f"{k}_mass", *mass_range[k], "kg",
                            f"geom mass of the {k} capsule (inertia follows at compile)",
                            float(model.body(k).mass[0])) for k in self.links]
        params += [Parameter(f"{k}_radius", *radius_range[k], "m",
                             f"radius of the {k} capsule (the paper's {k}_length)",
                             float(model.geom(f"{k}_geom").size[0])) for k in radius_range]
        return ParameterSpace(tuple(params))

    def _apply(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        for k in self.links:
            spec.geom(f"{k}_geom").mass = p[f"{k}_mass"]
        for k in ("torso", "thigh", "leg"):
            g = spec.geom(f"{k}_geom")
            g.size = [p[f"{k}_radius"], g.size[1], g.size[2]]

    def observation(self, states: np.ndarray) -> np.ndarray:
        """Hopper-v5 observation (11): ``qpos[1:] ⊕ clip(qvel, -10, 10)``."""
        s = np.asarray(states)
        return np.concatenate([s[..., 1:self.nq], np.clip(s[..., self.nq:], -10.0, 10.0)], -1)

    def healthy(self, states: np.ndarray) -> np.ndarray:
        """Hopper-v5 health: ``rootz > 0.7``, ``|rooty| < 0.2`` and every element of
        ``qpos[2:] ⊕ qvel`` inside ``(-100, 100)``."""
        s = np.asarray(states)
        finite = np.all(np.abs(s[..., 2:]) < 100.0, axis=-1)
        return finite & (s[..., 1] > 0.7) & (np.abs(s[..., 2]) < 0.2)


# ===================================================================== Swimmer
class SwimmerFamily(BodyFamily):
    """Gymnasium's Swimmer (v5 XML) with varied segment masses and capsule radii.

    Three capsules (``torso``, ``mid``, ``back``; length 1 m, radius 0.1 m, 35.6 kg each) in a
    viscous fluid (legacy fluid model: ``density 4000``, ``viscosity 0.1``), no contacts. Masses set
    the geom mass; the paper's "length" (range 0.08-0.12) is the capsule radius. The legacy fluid
    model sizes its equivalent box from each body's inertia and mass, so the radius changes the
    drag only because the spec recompiles the inertia (a runtime ``geom_size`` edit does nothing).
    """

    name = "swimmer"
    xml = "swimmer.xml"
    frame_skip = 4
    reset_noise_scale = 0.1
    segments = ("torso", "mid", "back")

    def _make_space(self, model: mujoco.MjModel) -> ParameterSpace:
        params = [Parameter(f"{k}_mass", 25.0, 45.0, "kg",
                            f"geom mass of the {k} capsule (inertia follows at compile)",
                            float(model.body(k).mass[0])) for k in self.segments]
        params += [Parameter(f"{k}_radius", 0.08, 0.12, "m",
                             f"radius of the {k} capsule (the paper's {k}_length)",
                             float(model.geom_size[model.body(k).geomadr[0], 0]))
                   for k in self.segments]
        return ParameterSpace(tuple(params))

    def _apply(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        for k in self.segments:
            g = spec.body(k).geoms[0]
            g.mass = p[f"{k}_mass"]
            g.size = [p[f"{k}_radius"], g.size[1], g.size[2]]

    def observation(self, states: np.ndarray) -> np.ndarray:
        """Swimmer-v5 observation (8): ``qpos[2:] ⊕ qvel``."""
        s = np.asarray(states)
        return s[..., 2:]


# ===================================================================== Humanoid
_LEG_BODIES = ("thigh", "shin", "foot")


class HumanoidFamily(BodyFamily):
    """Gymnasium's Humanoid (v5 XML) with varied leg offsets and, symmetrically, arm geometry.

    * ``thigh_offset`` (m): lateral offset of the hips: left thigh body at ``y = +v``, right at
      ``-v`` (Gymnasium 0.1).
    * ``foot_offset`` (m), range -0.5..-0.4 as the paper's table, which calls it a *horizontal*
      offset of the feet. ``foot_axis="horizontal"`` (the default since issue 14): both feet
      move sideways in their shin frames, outward by ``-0.45 - foot_offset`` (so -0.5 puts each
      foot 0.05 m outward, -0.4 0.05 m inward; the nominal -0.45 is Gymnasium's pose), their
      height staying at Gymnasium's z = -0.45. ``foot_axis="vertical"``: the original code's
      edit, z of both foot bodies = ``foot_offset`` (more negative = longer legs); the shipped
      Humanoid results files before issue 14 were made this way (``docs/differences.md``).
    * ``upper_arm_length`` L (m): per-axis extent of the upper-arm capsule, which runs from the
      shoulder to ``L (1, ∓1, -1)`` (so its length is ``sqrt(3) L``); the elbow (lower-arm body)
      sits at ``(L + 0.02) (1, ∓1, -1)``, as in Gymnasium's 0.16.
    * ``lower_arm_length`` L' (m): the forearm capsule runs from ``0.01 (1, ±1, 1)`` to
      ``(L' + 0.01) (1, ±1, 1)`` in the lower-arm frame and the hand sits at
      ``(L' + 0.02) (1, ±1, 1)`` (Gymnasium 0.16).
    * ``upper_arm_mass`` (kg): geom mass of each upper-arm capsule (Gymnasium 1.661).
    * ``lower_arm_mass`` (kg): mass of each lower arm, capsule plus hand sphere, shared in
      proportion to their volumes (one density for both, as Gymnasium's 1000; Gymnasium 1.2295).

    Both arms are edited identically (mirrored in y).
    """

    name = "humanoid"
    xml = "humanoid.xml"
    frame_skip = 5
    reset_noise_scale = 1e-2
    terminates = True
    sides = (("right", -1.0), ("left", 1.0))
    #: The ways ``foot_offset`` can move the feet (see the class docstring).
    FOOT_AXES = ("horizontal", "vertical")
    #: Gymnasium's foot height in the shin frame, m (the nominal ``foot_offset``).
    FOOT_Z0 = -0.45

    def __init__(self, foot_axis: str = "horizontal") -> None:
        if foot_axis not in self.FOOT_AXES:
            raise ValueError(f"foot_axis must be one of {list(self.FOOT_AXES)}; got "
                             f"{foot_axis!r}")
        self.foot_axis = foot_axis
        super().__init__()

    @property
    def revision(self) -> str:
        """What the data of this family depends on beyond its parameters (cache keys)."""
        return f"feet-{self.foot_axis}"

    def _prepare(self, spec: mujoco.MjSpec) -> None:
        spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
        for a in _LEG_BODIES:
            for b in _LEG_BODIES:
                spec.add_exclude(bodyname1=f"left_{a}", bodyname2=f"right_{b}")
        spec.add_exclude(bodyname1="left_lower_arm", bodyname2="right_lower_arm")

    def _make_space(self, model: mujoco.MjModel) -> ParameterSpace:
        return ParameterSpace((
            Parameter("thigh_offset", 0.05, 0.2, "m", "hip y offset: left thigh +v, right -v",
                      float(model.body("left_thigh").pos[1])),
            Parameter("foot_offset", -0.5, -0.4, "m",
                      "feet offset: outward by -0.45 - v in the shin frames (horizontal) or "
                      "their z (vertical, the original code)",
                      float(model.body("left_foot").pos[2])),
            Parameter("upper_arm_length", 0.1, 0.28, "m",
                      "per-axis extent L of both upper arms (capsule length sqrt(3) L)",
                      float(model.body("left_lower_arm").pos[0]) - 0.02),
            Parameter("lower_arm_length", 0.1, 0.28, "m",
                      "per-axis extent of both forearms (capsule, hand moves with it)",
                      float(model.geom("left_hand").pos[0]) - 0.02),
            Parameter("upper_arm_mass", 0.5, 3.0, "kg", "mass of each upper arm (geom mass)",
                      float(model.body("left_upper_arm").mass[0])),
            Parameter("lower_arm_mass", 0.75, 4.0, "kg",
                      "mass of each lower arm incl. hand (geom densities)",
                      float(model.body("left_lower_arm").mass[0])),
        ))

    def _apply(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        v, L, Lf = p["thigh_offset"], p["upper_arm_length"], p["lower_arm_length"]
        for side, sy in self.sides:  # sy: -1 right, +1 left
            thigh = spec.body(f"{side}_thigh")
            thigh.pos = [thigh.pos[0], sy * v, thigh.pos[2]]
            foot = spec.body(f"{side}_foot")
            if self.foot_axis == "vertical":
                foot.pos = [foot.pos[0], foot.pos[1], p["foot_offset"]]
            else:
                foot.pos = [foot.pos[0], sy * (self.FOOT_Z0 - p["foot_offset"]), self.FOOT_Z0]
            uarm = spec.geom(f"{side}_uarm1")
            uarm.fromto = [0.0, 0.0, 0.0, L, sy * L, -L]
            uarm.mass = p["upper_arm_mass"]
            e = L + 0.02
            spec.body(f"{side}_lower_arm").pos = [e, sy * e, -e]
            # the forearm points along (1, -sy, 1) in its own frame (Gymnasium's geometry)
            larm = spec.geom(f"{side}_larm")
            a, b = 0.01, Lf + 0.01
            larm.fromto = [a, -sy * a, a, b, -sy * b, b]
            hand = spec.geom(f"{side}_hand")
            h = Lf + 0.02
            hand.pos = [h, -sy * h, h]
            volume = (capsule_volume(larm.size[0], math.sqrt(3.0) * Lf)
                      + sphere_volume(hand.size[0]))
            density = p["lower_arm_mass"] / volume
            larm.density = density
            hand.density = density

    def observation(self, states: np.ndarray) -> np.ndarray:
        """Humanoid-v5 observation without the ``cinert/cvel/qfrc_actuator/cfrc_ext`` blocks
        (45): ``qpos[2:] ⊕ qvel``."""
        return np.asarray(states)[..., 2:]

    def healthy(self, states: np.ndarray) -> np.ndarray:
        """Humanoid-v5 health: torso height ``qpos[2]`` inside ``(1.0, 2.0)`` m."""
        z = np.asarray(states)[..., 2]
        return (z > 1.0) & (z < 2.0)


# ===================================================================== registry
_CLASSES: dict[str, type[BodyFamily]] = {"hopper": HopperFamily, "swimmer": SwimmerFamily,
                                         "humanoid": HumanoidFamily}
_INSTANCES: dict[str, BodyFamily] = {}


def get_body(name: str) -> BodyFamily:
    """The family called ``name`` (one shared instance); ``KeyError`` lists the allowed names."""
    choice("body", name, BODIES)  # a list or other non-name: ArgumentError, not unhashable
    if name not in _INSTANCES:
        _INSTANCES[name] = _CLASSES[name]()
    return _INSTANCES[name]
