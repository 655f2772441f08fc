"""Slide Puck: a pusher launches a puck that slides across a table and stops.

Scene (built through ``MjSpec``; every varied value is edited in one template and recompiled):

* **Table**: the world ``z = 0`` plane, half-size 1.5 m (its edge is the off-table bound).
* **Puck**: cylinder, radius 0.025 m, half-height 0.02 m, free joint. Its mass is the *geom* mass,
  so the compiler derives a consistent inertia (the runtime ``body_mass`` edit keeps a stale
  inertia, which also corrupts wind drag).
* **Pusher**: sphere of radius 0.01 m, 1 kg, on two world slide joints (x, y) with velocity
  actuators (``kv = 500`` N s/m; ``ctrl`` = desired tool velocity, m/s). Its centre sits at the
  puck's centre height, so the push acts through the puck's centre of mass, and it never touches
  the table (there is no pusher--table pair). A sphere rather than a capsule: its contact point
  with the puck's side is always at the sphere's height.
* **Contacts**, only through explicit pairs (all geoms ``contype = conaffinity = 0``):
  puck--table with sliding friction ``mean(floor_friction, puck_friction)`` (so *both* parameters
  act; MuJoCo's own rule would take the maximum of the two), and puck--pusher **frictionless**
  (``condim = 1``). Measured: with friction 0.3 on the pusher face, end points jitter by about 1 mm
  for speed changes of 1e-4 m/s (stick-slip at the face); frictionless, the jitter is at the
  level of the true effect.
* **Elliptic friction cones.** MuJoCo's default pyramidal cone makes sliding friction anisotropic:
  a slide at 40 degrees to the x axis went 1.41 times as far as v^2 / (2 mu g) (measured). With
  ``cone = elliptic`` slides match v^2 / (2 mu g) within 2% in every direction.
* **Air**: ``opt.density = 1.2`` kg/m^3, so ``opt.wind`` acts (legacy inertia-box drag).
* **Tilt**: the table frame stays the world frame; tilt rotates gravity,
  ``g = R^T (0, 0, -9.81)`` with ``R = Rx(table_tilt_x) Ry(table_tilt_y)`` (degrees). Observed
  x, y are table coordinates. No constant base tilt.
* **Integrator** semi-implicit Euler at ``dt = 2 ms`` (joint damping implicit; the pusher's
  ``kv dt / m = 1`` is well inside Euler's stability limit of 2). Checked once against RK4 on 100
  random slides (parameters uniform over the box, sampled states and actions): versus RK4 at
  1 ms, end points differ by 0.20 mm median, 0.44 mm at the 90th percentile and 1.1 mm at most
  (0.9% of the slide); ``implicitfast`` at 2 ms was both slower (about 20%) and further off
  (0.31 / 0.69 / 4.5 mm); RK4 at 0.5 ms versus 1 ms: 0.06 mm median. With the frictionless pusher
  contact and elliptic cones, slide lengths after the push match v^2 / (2 mu g) within 2%.

State ``s`` = puck (x, y) on the table, m (``ds = 2``; the original code: an 18-d state of puck
pose and velocities and pusher). Initial states: ``U(-0.3, 0.3)^2`` (the original: +-0.5 m).

Action ``a`` = (angle [rad, -pi..pi], velocity [m/s, 0.1..0.4]): the push direction in the table
frame and the tool speed, exactly the robot's learnable action. The push start is derived: the
pusher starts just behind the puck on the push line, at
``puck - (0.025 + 0.01 + 1e-4) (cos a, sin a)`` (0.1 mm gap). It follows a trapezoidal speed
profile (20 m/s^2 up, cruise at v, 20 m/s^2 down) over 0.05 m; the puck separates as the pusher
decelerates and slides on. (The paper gives none of these values; the original code pushed
0.2 m from a start 0.21 m from the puck, at 0.1-0.3 m/s.)

Nominal parameters (``space.nominal()``): 0.2 kg, both frictions 0.05, no wind, no tilt,
damping 0.0375 N s/m (mid-range, so that the nominal point lies inside every range and mass acts
through b/m).

End: planar puck speed < 1e-3 m/s (with a speed change below 0.01 m/s^2 x dt over the last
step) after the push (``STATUS_OK``), a 10 s cap (``STATUS_NOT_STOPPED``), or ``|x|``, ``|y|``
> 1.5 m (``STATUS_OFF_TABLE``). ``s'`` = puck (x, y) at the end. Every transition keeps its
status (``ContextDataset.status``).

Why some slides never stop (measured, ``analysis.stops``, ``data/results/stops-slide_puck.json``):
not tilt beyond the friction angle alone -- tan(tilt)/mu stays below 1 in every environment
where it happens -- but wind drag *plus* the tilted gravity against static friction: their
environments have a rest-force ratio (wind drag + m g sin(tilt), over mu m g) near or above 1,
where MuJoCo's soft friction lets the puck creep. Re-simulated with the tilt off, every one of
them stops; with the wind off, nearly all. They are a small tail of the paper's ranges (kept
unchanged: ``docs/differences.md``); Table I reports the MSE over all slides and over those at
rest, and selects checkpoints on the at-rest validation MSE.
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
    tilted_gravity,
)
from iida_lite.envs.task import SingleStepTask

PUCK_RADIUS = 0.025
"""Puck radius, m."""
PUCK_HALF_HEIGHT = 0.02
"""Puck half-height, m."""
PUSHER_RADIUS = 0.01
"""Radius of the spherical pusher tip, m."""
PUSHER_MASS = 1.0
"""Pusher mass, kg."""
PUSHER_KV = 500.0
"""Velocity-actuator gain, N s/m."""
START_GAP = 1e-4
"""Gap between pusher and puck at the start, m."""
STATE_BOX = 0.3
"""Initial puck positions are drawn from ``U(-STATE_BOX, STATE_BOX)^2``, m."""
MAX_DURATION = 10.0
"""Simulated-time cap of a slide, s."""
AIR_DENSITY = 1.2
"""Air density, kg/m^3 (makes ``opt.wind`` act)."""

SLIDE_PUCK_SPACE = ParameterSpace((
    Parameter("puck_mass", 0.15, 0.4, "kg",
              "geom mass of the puck via MjSpec (inertia follows)", 0.2),
    Parameter("floor_friction", 0.02, 0.1, "-",
              "table's share of the puck-table pair friction, mean(floor, puck)", 0.05),
    Parameter("puck_friction", 0.02, 0.1, "-",
              "puck's share of the puck-table pair friction, mean(floor, puck)", 0.05),
    Parameter("wind_x", -5.0, 5.0, "m/s", "opt.wind x (air density 1.2)", 0.0),
    Parameter("wind_y", -5.0, 5.0, "m/s", "opt.wind y (air density 1.2)", 0.0),
    Parameter("table_tilt_x", -1.0, 1.0, "deg", "table roll about x, as rotated gravity", 0.0),
    Parameter("table_tilt_y", -1.0, 1.0, "deg", "table pitch about y, as rotated gravity", 0.0),
    Parameter("damping", 0.0001, 0.075, "N s/m",
              "dof_damping of all 6 dofs of the puck's free joint", 0.0375),
))


class SlidePuck(SingleStepTask):
    """The Slide Puck task (see the module docstring for every modelling choice)."""

    name = "slide_puck"
    space = SLIDE_PUCK_SPACE
    state_names = ("puck_x [m]", "puck_y [m]")
    action_names = ("angle [rad]", "velocity [m/s]")
    action_low = np.array([-np.pi, 0.1])
    action_high = np.array([np.pi, 0.4])
    state_low = np.array([-1.5, -1.5])
    state_high = np.array([1.5, 1.5])
    dt = 0.002
    push_accel = 20.0
    push_distance = 0.05
    rest_speed = 1e-3
    rest_yaw_rate = None
    table_half_extent = 1.5
    chunk_steps = 50
    camera_distance = 0.6
    object_half_height = PUCK_HALF_HEIGHT

    # ------------------------------------------------------------------ sampling
    def sample_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, 2)`` puck positions uniform in ``[-0.3, 0.3]^2`` m."""
        return rng.uniform(-STATE_BOX, STATE_BOX, size=(int(n), 2))

    def sample_actions(self, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``(n, 2)``: angle ``U(-pi, pi)`` rad, velocity ``U(0.1, 0.4)`` m/s (any state)."""
        n = len(self.validate_states(states).reshape(-1, self.state_dim))
        return rng.uniform(self.action_low, self.action_high, size=(n, 2))

    # ------------------------------------------------------------------ scene
    def _build_template(self) -> SpecTemplate:
        spec = new_spec("slide_puck", self.dt, mujoco.mjtIntegrator.mjINT_EULER)
        spec.option.density = AIR_DENSITY
        table = add_scene_dressing(spec, self.table_half_extent)
        table.name = "table"
        puck_body = spec.worldbody.add_body(name="puck", pos=[0, 0, PUCK_HALF_HEIGHT])
        free = puck_body.add_freejoint(name="puck_free")
        puck = puck_body.add_geom(name="puck", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                  size=[PUCK_RADIUS, PUCK_HALF_HEIGHT, 0], mass=0.2,
                                  rgba=[0.85, 0.25, 0.15, 1.0], contype=0, conaffinity=0)
        add_velocity_pusher(spec, PUCK_HALF_HEIGHT, PUSHER_RADIUS, PUSHER_MASS, PUSHER_KV)
        floor_pair = spec.add_pair(name="puck_table", geomname1="puck", geomname2="table",
                                   condim=3, friction=[0.05, 0.05, 0, 0, 0])
        spec.add_pair(name="puck_pusher", geomname1="puck", geomname2="pusher", condim=1,
                      friction=[0, 0, 0, 0, 0])
        return SpecTemplate(spec, {"puck": puck, "free": free, "floor_pair": floor_pair})

    def _apply_params(self, template: SpecTemplate, params: np.ndarray) -> None:
        mass, floor_mu, puck_mu, wind_x, wind_y, tilt_x, tilt_y, damping = (float(v)
                                                                            for v in params)
        h = template.handles
        h["puck"].mass = mass
        mu = 0.5 * (floor_mu + puck_mu)
        h["floor_pair"].friction = [mu, mu, 0.0, 0.0, 0.0]
        h["free"].damping = [damping, 0.0, 0.0]
        opt = template.spec.option
        opt.wind = [wind_x, wind_y, 0.0]
        opt.gravity = tilted_gravity(tilt_x, tilt_y)

    def _push_geometry(self, states: np.ndarray, actions: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        return actions[:, 0], actions[:, 1]

    def _max_duration(self, push_end_s: np.ndarray) -> np.ndarray:
        return np.full_like(push_end_s, MAX_DURATION)

    def _initial_qpos(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        n = len(states)
        qpos = np.zeros((n, 9))
        qpos[:, :2] = states
        qpos[:, 2] = self.rest_height()
        qpos[:, 3] = 1.0
        back = PUCK_RADIUS + PUSHER_RADIUS + START_GAP
        qpos[:, 7] = states[:, 0] - back * np.cos(actions[:, 0])
        qpos[:, 8] = states[:, 1] - back * np.sin(actions[:, 0])
        return qpos

    def observe_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Puck (x, y), m: ``(..., 9) -> (..., 2)``."""
        return np.asarray(qpos)[..., :2].copy()
