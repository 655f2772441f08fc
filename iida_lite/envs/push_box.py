"""Push Box: a spherical pusher shoves a box with an off-centre top mass across the floor.

Scene (built through ``MjSpec``; every varied value is edited in one template and recompiled):

* **Floor**: the world ``z = 0`` plane, half-size 1.5 m.
* **Box**: a cube of half-size ``BOX_HALF`` = 0.1 m on a free joint; its mass (``box_mass``) is
  the *geom* mass, so the inertia follows. A child body carries a point-mass sphere
  (radius 0.02 m, 0.5 kg, no contacts) on the top face at lateral offset ``com_offset`` along the
  box's y axis: it shifts the centre of mass, so the normal force and therefore the friction are
  distributed unevenly and a straight push turns the box. ``com_offset`` is written into the child
  body's position in the spec and recompiled (subtree COM and inertia follow).
* **Pusher**: sphere of radius 0.05 m, 2 kg, on two world slide joints with velocity actuators
  (``kv = 4000`` N s/m, stiff enough that a 2.5 kg box at friction 1.3 slows it by < 1 cm/s);
  its centre floats 0.055 m above the floor (5 mm clearance, no pusher--floor pair), i.e. below
  the box's centre, which keeps the box from tipping over its leading edge.
* **Contacts**, only through explicit pairs: box--floor with friction
  ``mean(box_friction, floor_friction)`` and pusher--box with friction
  ``mean(pusher_friction, box_friction)``, so every friction parameter acts on the contact it names
  (the original code's ``pusher_friction`` edited the top-mass sphere and did nothing). Elliptic
  friction cones (the default pyramidal cone makes sliding friction direction-dependent).
* **Integrator** ``implicitfast`` at ``dt = 4 ms`` (the stiff velocity servo needs the implicit
  actuator damping; explicit Euler is unstable at ``kv dt / m = 8``). Pushing a box is sensitive
  to details (which way the pusher slips off a face), so integrators only agree statistically.
  Measured: versus ``implicitfast`` at 2 ms (400 sampled pushes), end positions differ by 9.5 mm
  median and 29 mm at the 90th percentile (median box travel 22 cm); versus RK4 at 0.5 ms
  (24 pushes) by 19 mm median. RK4 itself is the rougher reference: at 1 ms it differs from
  RK4 at 0.5 ms by 3.9 mm median (40 mm at most), and a 1e-5 m/s change of the push speed moves
  its end points by 2 mm median (48 mm at most), against 0.03 mm median for ``implicitfast``
  at 4 ms. RK4 at 2 ms is unstable with this servo. The original used RK4, 1 ms x frame_skip 4.

State ``s`` = box (x, y, sin yaw, cos yaw) (``ds = 4``; m, m, -, -). Initial boxes: position
``U(-0.2, 0.2)^2`` m, yaw ``U(-pi, pi)``.

Action ``a`` = (start_x [m], start_y [m], angle [rad], velocity [m/s]) in the **world frame**
(the original code shifted every start by -0.2 m), bounds ``[-1, 1] x [-1, 1] x [-pi, pi] x
[0.05, 0.3]``. The pusher starts at rest at (start_x, start_y) and follows a trapezoidal speed
profile (10 m/s^2 up and down, cruise at the velocity) over ``PUSH_DISTANCE`` = 0.3 m along the
angle. A start whose pusher sphere overlaps the box's footprint (1 mm clearance) is not simulated:
``STATUS_START_OVERLAP``, ``s' = s``.

Data-collection actions (ours; the paper gives no values, only "a push ... for a fixed
distance"): a start on a circle of radius 0.2 m around the box centre (the original code: 0.15 m)
at angle theta1 ~ U(-pi, pi), pushing towards the point of that circle at
theta2 ~ N(theta1 + pi, 0.5) (the original code's spread), speed ``U(0.1, 0.25)`` m/s (the
original code's real speeds), for 0.3 m (the original code: 0.5 m). ``docs/differences.md``
(differences from the paper and the original code). The circle clears the box's corners
(0.1 sqrt 2 + 0.05 = 0.191 m), so sampled starts never overlap.

End: the first step after the push at which the box is at rest (planar speed < 1e-3 m/s and yaw
rate < 1e-2 rad/s), i.e. ``s'`` = box observation at the end of the push once it has come to rest
(with friction >= 0.7 the box stops within a few hundredths of a second of the pusher). The paper
says "run for 2000 timesteps"; the original code took ``s'`` at the push end. The cap is the push
end + 2 s (``STATUS_NOT_STOPPED``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from iida_lite.envs.family import Parameter, ParameterSpace
from iida_lite.envs.scene import (
    SpecTemplate,
    add_scene_dressing,
    add_velocity_pusher,
    new_spec,
    yaw_from_quat,
)
from iida_lite.envs.task import SingleStepTask

BOX_HALF = 0.1
"""Half-size of the cubic box, m."""
TOP_MASS = 0.5
"""Mass of the offset point mass on the box's top face, kg."""
TOP_RADIUS = 0.02
"""Radius of the (contact-free) sphere that carries the top mass, m."""
PUSHER_RADIUS = 0.05
"""Pusher sphere radius, m."""
PUSHER_MASS = 2.0
"""Pusher mass, kg."""
PUSHER_KV = 4000.0
"""Velocity-actuator gain, N s/m."""
PUSHER_HEIGHT = 0.055
"""Height of the pusher's centre above the floor, m."""
PUSH_DISTANCE = 0.3
"""Pusher travel per push, m."""
START_RADIUS = 0.2
"""Radius of the circle of sampled push starts around the box centre, m."""
START_CLEARANCE = 1e-3
"""Minimal distance between the pusher sphere and the box footprint at the start, m."""
STATE_BOX = 0.2
"""Initial box positions are drawn from ``U(-STATE_BOX, STATE_BOX)^2``, m."""
SETTLE_CAP = 2.0
"""Simulated seconds after the push end before a push counts as not stopped, s."""

PUSH_BOX_SPACE = ParameterSpace((
    Parameter("com_offset", -0.14, 0.14, "m",
              "lateral (box y) offset of the 0.5 kg top mass; body pos via MjSpec", 0.0),
    Parameter("box_mass", 0.5, 2.5, "kg", "geom mass of the box via MjSpec (inertia follows)",
              1.5),
    Parameter("box_friction", 0.7, 1.3, "-",
              "box's share of box-floor and pusher-box pair frictions (means)", 1.0),
    Parameter("floor_friction", 0.7, 1.3, "-",
              "floor's share of the box-floor pair friction, mean(box, floor)", 1.0),
    Parameter("pusher_friction", 0.7, 1.3, "-",
              "pusher's share of the pusher-box pair friction, mean(pusher, box)", 1.0),
))


class PushBox(SingleStepTask):
    """The Push Box task (see the module docstring for every modelling choice)."""

    name = "push_box"
    space = PUSH_BOX_SPACE
    state_names = ("box_x [m]", "box_y [m]", "sin_yaw [-]", "cos_yaw [-]")
    action_names = ("start_x [m]", "start_y [m]", "angle [rad]", "velocity [m/s]")
    action_low = np.array([-1.0, -1.0, -np.pi, 0.05])
    action_high = np.array([1.0, 1.0, np.pi, 0.3])
    state_low = np.array([-1.5, -1.5, -1.0, -1.0])
    state_high = np.array([1.5, 1.5, 1.0, 1.0])
    dt = 0.004
    push_accel = 10.0
    push_distance = PUSH_DISTANCE
    rest_speed = 1e-3
    rest_yaw_rate = 1e-2
    table_half_extent = 1.5
    chunk_steps = 50
    camera_distance = 1.4
    object_half_height = BOX_HALF

    # ------------------------------------------------------------------ sampling
    def sample_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, 4)`` box poses: position ``U(-0.2, 0.2)^2`` m, yaw ``U(-pi, pi)``."""
        xy = rng.uniform(-STATE_BOX, STATE_BOX, size=(int(n), 2))
        yaw = rng.uniform(-np.pi, np.pi, size=int(n))
        return np.column_stack([xy, np.sin(yaw), np.cos(yaw)])

    def sample_actions(self, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``(n, 4)`` pushes (original-code style, our sizes): start on the 0.2 m circle at
        theta1, aimed at the
        circle point at theta2 ~ N(theta1 + pi, 0.5), speed ``U(0.1, 0.25)`` m/s."""
        s = self.validate_states(states).reshape(-1, self.state_dim)
        n = len(s)
        theta1 = rng.uniform(-np.pi, np.pi, size=n)
        theta2 = theta1 + np.pi + rng.normal(0.0, 0.5, size=n)
        start = s[:, :2] + START_RADIUS * np.column_stack([np.cos(theta1), np.sin(theta1)])
        target = s[:, :2] + START_RADIUS * np.column_stack([np.cos(theta2), np.sin(theta2)])
        angle = np.arctan2(target[:, 1] - start[:, 1], target[:, 0] - start[:, 0])
        speed = rng.uniform(0.1, 0.25, size=n)
        return np.column_stack([start, angle, speed])

    def _validate_state_values(self, flat: np.ndarray) -> None:
        norm = flat[:, 2] ** 2 + flat[:, 3] ** 2
        if flat.size and np.max(np.abs(norm - 1.0)) > 1e-6:
            raise ValueError(f"{self.name}: sin_yaw^2 + cos_yaw^2 must be 1 (within 1e-6); got "
                             f"values in [{norm.min():.6g}, {norm.max():.6g}]")

    # ------------------------------------------------------------------ scene
    def _build_template(self) -> SpecTemplate:
        spec = new_spec("push_box", self.dt, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
        add_scene_dressing(spec, self.table_half_extent)
        box_body = spec.worldbody.add_body(name="box", pos=[0, 0, BOX_HALF])
        box_body.add_freejoint(name="box_free")
        box = box_body.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BOX_HALF] * 3,
                                mass=1.5, rgba=[0.25, 0.45, 0.75, 1.0], contype=0,
                                conaffinity=0)
        top_body = box_body.add_body(name="top_mass", pos=[0, 0, BOX_HALF + TOP_RADIUS])
        top_body.add_geom(name="top_mass", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                          size=[TOP_RADIUS, 0, 0], mass=TOP_MASS, rgba=[0.95, 0.75, 0.1, 1.0],
                          contype=0, conaffinity=0)
        add_velocity_pusher(spec, PUSHER_HEIGHT, PUSHER_RADIUS, PUSHER_MASS, PUSHER_KV)
        floor_pair = spec.add_pair(name="box_floor", geomname1="box", geomname2="table",
                                   condim=3, friction=[1.0, 1.0, 0, 0, 0])
        pusher_pair = spec.add_pair(name="box_pusher", geomname1="box", geomname2="pusher",
                                    condim=3, friction=[1.0, 1.0, 0, 0, 0])
        return SpecTemplate(spec, {"box": box, "top_body": top_body, "floor_pair": floor_pair,
                                   "pusher_pair": pusher_pair})

    def _apply_params(self, template: SpecTemplate, params: np.ndarray) -> None:
        com_offset, box_mass, box_mu, floor_mu, pusher_mu = (float(v) for v in params)
        h = template.handles
        h["top_body"].pos = [0.0, com_offset, BOX_HALF + TOP_RADIUS]
        h["box"].mass = box_mass
        mu_floor = 0.5 * (box_mu + floor_mu)
        mu_pusher = 0.5 * (pusher_mu + box_mu)
        h["floor_pair"].friction = [mu_floor, mu_floor, 0.0, 0.0, 0.0]
        h["pusher_pair"].friction = [mu_pusher, mu_pusher, 0.0, 0.0, 0.0]

    def _push_geometry(self, states: np.ndarray, actions: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        return actions[:, 2], actions[:, 3]

    def _max_duration(self, push_end_s: np.ndarray) -> np.ndarray:
        return push_end_s + SETTLE_CAP

    def _start_overlap(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Rows whose pusher sphere comes closer than 1 mm to the box footprint at the start."""
        rel = actions[:, :2] - states[:, :2]
        sin, cos = states[:, 2], states[:, 3]
        local = np.column_stack([cos * rel[:, 0] + sin * rel[:, 1],
                                 -sin * rel[:, 0] + cos * rel[:, 1]])
        outside = np.maximum(np.abs(local) - BOX_HALF, 0.0)
        return np.hypot(outside[:, 0], outside[:, 1]) < PUSHER_RADIUS + START_CLEARANCE

    def _initial_qpos(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        n = len(states)
        yaw = np.arctan2(states[:, 2], states[:, 3])
        qpos = np.zeros((n, 9))
        qpos[:, :2] = states[:, :2]
        qpos[:, 2] = self.rest_height()
        qpos[:, 3] = np.cos(0.5 * yaw)
        qpos[:, 6] = np.sin(0.5 * yaw)
        qpos[:, 7:9] = actions[:, :2]
        return qpos

    def observe_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Box (x, y, sin yaw, cos yaw): ``(..., 9) -> (..., 4)``."""
        q = np.asarray(qpos)
        yaw = yaw_from_quat(q[..., 3:7])
        return np.stack([q[..., 0], q[..., 1], np.sin(yaw), np.cos(yaw)], axis=-1)
