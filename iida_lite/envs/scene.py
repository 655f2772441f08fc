"""iida_lite.envs.scene."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

GRAVITY = 9.81
"""Magnitude of gravity, m/s^2."""


@dataclass
class SpecTemplate:
    """One ``MjSpec`` whose values are edited per environment, plus handles to the edited parts.

    All models compiled from it share one size signature, as ``mujoco.rollout`` requires.
    """

    spec: mujoco.MjSpec
    handles: dict[str, Any] = field(default_factory=dict)


def trapezoid_speed(t: np.ndarray, speed: np.ndarray, accel: float, distance: float) -> np.ndarray:
    """Pusher speed (m/s) of the trapezoidal profile at times ``t`` (s).

    Args:
        t: times, shape ``(n, L)`` (or broadcastable against ``speed[:, None]``).
        speed: ``(n,)`` cruise speeds, m/s; ``distance >= speed**2 / accel`` is assumed.
        accel: acceleration and deceleration, m/s^2.
        distance: total travel of the pusher, m.

    Returns:
        ``(n, L)`` speeds: ``min(accel t, v, accel (T - t))`` clipped at 0, with
        ``T = distance / v + v / accel`` the end of the push.
    """
    v = speed[:, None]
    t_end = distance / v + v / accel
    return np.maximum(np.minimum(np.minimum(accel * t, v), accel * (t_end - t)), 0.0)


def push_duration(speed: np.ndarray, accel: float, distance: float) -> np.ndarray:
    """End time (s) of the trapezoidal push: ``distance / v + v / accel``; shape of ``speed``."""
    return distance / speed + speed / accel


def tilted_gravity(tilt_x_deg: float, tilt_y_deg: float, g: float = GRAVITY) -> np.ndarray:
    """Gravity in the table frame for a table rolled by ``tilt_x`` about x, then pitched by
    ``tilt_y`` about y (degrees): ``R^T (0, 0, -g)`` with ``R = Rx(tilt_x) Ry(tilt_y)``.

    For small angles the in-plane pull is ``+g sin(tilt_y)`` along x and ``-g sin(tilt_x)``
    along y. Returns shape ``(3,)`` in m/s^2.
    """
    a, b = np.deg2rad(tilt_x_deg), np.deg2rad(tilt_y_deg)
    return np.array([g * np.sin(b) * np.cos(a), -g * np.sin(a), -g * np.cos(a) * np.cos(b)])


def yaw_from_quat(quat: np.ndarray) -> np.ndarray:
    """Yaw angle (rad, in (-pi, pi]) of unit quaternions ``(..., 4)`` in MuJoCo's (w, x, y, z)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def look_at_quat(pos: Sequence[float], target: Sequence[float]) -> np.ndarray:
    """Quaternion (w, x, y, z) of a camera at ``pos`` looking at ``target`` with world z up.

    MuJoCo cameras look along their local -z with local +y up.
    """
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    x_axis = np.cross(forward, [0.0, 0.0, 1.0])
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(x_axis, forward)
    mat = np.column_stack([x_axis, y_axis, -forward])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return quat


def add_velocity_pusher(spec: mujoco.MjSpec, height: float, radius: float, mass: float,
                        kv: float) -> mujoco.MjsBody:
    """Add the shared pusher: a sphere (``radius`` m, ``mass`` kg) at ``height`` m on two world
    slide joints (x, y) driven by velocity actuators of gain ``kv`` (N s/m); ``ctrl`` is the
    desired pusher velocity in m/s. Contacts come only from explicit pairs (contype 0)."""
    body = spec.worldbody.add_body(name="pusher", pos=[0, 0, height])
    for axis_name, axis in (("x", [1, 0, 0]), ("y", [0, 1, 0])):
        body.add_joint(name=f"pusher_{axis_name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        act = spec.add_actuator(name=f"pusher_v{axis_name}", target=f"pusher_{axis_name}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_velocity(kv=kv)
    body.add_geom(name="pusher", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                  mass=mass, rgba=[0.6, 0.62, 0.66, 1.0], contype=0, conaffinity=0)
    return body


def add_scene_dressing(spec: mujoco.MjSpec, table_half_extent: float) -> mujoco.MjsGeom:
    """Add the visual scenery shared by the tasks and return the (collision-free) table geom.

    A checkered table plane of half-size ``table_half_extent`` m (its edge is the off-table
    bound), a gradient sky, a key light and a fill light, and a fixed camera ``"overview"``
    looking down at the table centre at about 50 degrees.
    """
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.68, 0.80], rgb2=[0.08, 0.10, 0.14], width=64, height=64)
    spec.add_texture(name="table_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.80, 0.76, 0.68], rgb2=[0.70, 0.66, 0.58],
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.45, 0.42, 0.38],
                     width=64, height=64)
    table_mat = spec.add_material(name="table_mat", texrepeat=[2 * table_half_extent * 5] * 2,
                                  reflectance=0.0, texuniform=False)
    table_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.quality.shadowsize = 2048
    world = spec.worldbody
    world.add_light(name="key", pos=[0.6, -0.8, 2.5], dir=[-0.25, 0.3, -1.0],
                    diffuse=[0.7, 0.7, 0.7], castshadow=True)
    world.add_light(name="fill", pos=[-1.0, 1.0, 2.0], dir=[0.4, -0.4, -1.0],
                    diffuse=[0.25, 0.25, 0.3], castshadow=False)
    cam_pos = [0.0, -1.6, 1.9]
    world.add_camera(name="overview", pos=cam_pos, quat=look_at_quat(cam_pos, [0, 0, 0]),
                     fovy=45.0)
    return world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE,
                          size=[table_half_extent, table_half_extent, 0.05],
                          material="table_mat", contype=0, conaffinity=0)


def new_spec(name: str, dt: float, integrator: mujoco.mjtIntegrator) -> mujoco.MjSpec:
    """An empty scene: model ``name``, time step ``dt`` (s), ``integrator`` and elliptic friction
    cones (isotropic sliding friction, see ``iida_lite.envs.slide_puck``)."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.option.timestep = dt
    spec.option.integrator = integrator
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    return spec
