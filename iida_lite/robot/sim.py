"""The simulated arm: Slide Puck's physics with catalogue objects, a top camera and ArUco markers.

``RobotSlideTask`` *is* Slide Puck (``iida_lite.envs.slide_puck.SlidePuck``: the same pusher,
contact pairs, friction rule ``mu = mean(surface, object)``, elliptic cones, integrator, rest
test and batched ``mujoco.rollout`` path) with four changes, each a small override:

* **Objects.** The parameter vector (``ROBOT_SPACE``) adds shape (0 = upright cylinder "puck",
  1 = box), size and height to Slide Puck's mass, frictions and damping (no wind, no tilt
  indoors); ``_apply_params`` maps it onto Slide Puck's vector and resizes the object's geom.
  The object's body origin is its *bottom* centre, so every object starts at the same height and
  the pusher's centre is moved to the object's centre-of-mass height.
* **Push geometry.** The slider tip starts ``CLEARANCE + STANDOFF`` behind the object's centre
  (the robot does not know the object's size: it places the slider where the largest object
  would still be clear) and travels ``PUSH_DISTANCE`` at ``PUSH_ACCEL``. Boxes are squared up to
  the push (yaw = push angle: the slider meets a face square on, as an operator lines up an
  object); the state has no yaw, as in Slide Puck.
* **Scenery.** A green sticker on the object's top face (the blob the camera detects), four
  DICT_4X4_50 ArUco markers just outside the workspace corners (textures from
  ``cv2.aruco.generateImageMarker``), and a camera ``"top"`` 1.6 m above the workspace centre.
* **Versions.** ``RobotSlideTask(version)`` takes its push, start region and limits from
  ``catalogue.TASKS`` (version 1: 16-26 cm slides; version 2: 18-60 cm slides).
* **The table's noise** (``catalogue.ExecNoise``, preset ``paper``): every slide's pair friction
  is scaled by a per-slide log-normal factor times a smooth field over the table, a box meets
  the slider ``contact_yaw_sd`` off square, the push lands off by the arm's fixed calibration
  error, and the table is tilted a little (``SlidePerturbation``, drawn per slide from the
  table stream of ``reseed``). ``probe`` sees none of it: the oracle knows the object, not
  the table.
* **Bounds.** Actions within the task's limits (plus room for execution noise).
* **Placement.** ``simulate_placed`` starts the slider where the arm's plan put it -- computed
  from the *detected* object position -- so detection errors move the push line off the
  object's centre (an off-centre push of a round object deflects it), as on a real arm.

``SimSliderRobot`` drives it through the robot contract. The object stays where it stopped
between slides (its true position is carried from slide to slide). With the camera on, positions
come from rendered frames through ``iida_lite.robot.vision`` -- the code a real camera uses;
``true_object_xy()`` is the ground truth, for tests and for the log's analysis columns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from iida_lite.checks import ArgumentError, UnknownNameError
from iida_lite.checks import count as check_count
from iida_lite.checks import seed as check_seed
from iida_lite.envs.family import Parameter, ParameterSpace
from iida_lite.envs.scene import SpecTemplate
from iida_lite.envs.slide_puck import SlidePuck
from iida_lite.envs.task import STATUS_NAMES
from iida_lite.robot import catalogue as cat
from iida_lite.robot import vision
from iida_lite.robot.contract import (
    DetectionError,
    ObjectInfo,
    SlideAction,
    SlideLimits,
    SlidePlan,
    SliderRobot,
    make_plan,
)
from iida_lite.robot.log import read_log

ROBOT_SPACE = ParameterSpace((
    Parameter("object_mass", 0.005, 0.6, "kg", "geom mass of the object via MjSpec", 0.1),
    Parameter("surface_friction", 0.1, 1.0, "-",
              "surface's share of the object-surface pair friction, mean(surface, object)", 0.2),
    Parameter("object_friction", 0.1, 1.0, "-",
              "object's share of the object-surface pair friction", 0.3),
    Parameter("damping", 1e-5, 0.075, "N s/m", "dof_damping of the object's free joint", 1e-4),
    Parameter("shape", 0.0, 1.0, "-", "0: upright cylinder (puck), 1: box", 0.0),
    Parameter("size_x", 0.015, 0.07, "m", "radius (puck) or half-length along the push (box)",
              0.04),
    Parameter("size_y", 0.015, 0.07, "m", "half-width across the push (box; = radius for a puck)",
              0.04),
    Parameter("half_height", 0.005, 0.1, "m", "half of the object's height", 0.03),
))
"""Parameters of a simulated object (``catalogue.PARAM_NAMES``, in that order)."""

STICKER_HALF_THICKNESS = 0.0005
"""The sticker is a 1 mm disc whose top sits 0.1 mm above the object's top face, m."""
HOME_XY = (0.0, -0.75)
"""Where the slider rests between slides (out of the camera's view), m."""


@dataclass(frozen=True)
class SlidePerturbation:
    """What one simulated slide changes of the object's nominal physics (``ExecNoise``).

    Attributes:
        mu_scale: factor on the pair friction (per-slide variation times the table's field).
        tilt_deg: the table's tilt (about x, about y), degrees.
        tip_dampratio: damping ratio of the tip-object contact (1: no restitution).
        yaw: the object's yaw at the start, rad (None: squared up to the push, task v1).
    """

    mu_scale: float = 1.0
    tilt_deg: tuple[float, float] = (0.0, 0.0)
    tip_dampratio: float = 1.0
    yaw: float | None = None


def friction_field(seed: int, sd: float, length: float, n_waves: int = 32
                   ) -> Callable[[np.ndarray], np.ndarray]:
    """A smooth random log-friction field over the table: ``f(xy (..., 2) m) -> (...)`` with
    standard deviation ``sd`` and a squared-exponential correlation of length ``length`` m
    (``n_waves`` random Fourier features; the same ``seed``, the same field)."""
    rng = np.random.default_rng([int(seed), 17])
    k = rng.normal(0.0, 1.0 / length, size=(n_waves, 2))
    phase = rng.uniform(0.0, 2 * np.pi, size=n_waves)
    amp = sd * math.sqrt(2.0 / n_waves)

    def field(xy: np.ndarray) -> np.ndarray:
        return amp * np.cos(np.asarray(xy, float) @ k.T + phase).sum(axis=-1)

    return field


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """``(n, 4)`` MuJoCo quaternions (w, x, y, z) of rotations by ``yaw (n,)`` about z."""
    return np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)],
                    axis=-1)


class RobotSlideTask(SlidePuck):
    """Slide Puck with catalogue objects, the robot's push geometry and the camera scenery, for
    one task version (``catalogue.TASKS``; default ``catalogue.TASK_VERSION``)."""

    name = "robot_slide"
    space = ROBOT_SPACE
    action_low = np.array([cat.ANGLE_MIN - 0.2, 0.5 * cat.V_FLOOR])
    object_half_height = 0.002  # body origin (the object's bottom) starts 2 mm up and settles

    def __init__(self, version: int | cat.TaskSpec | None = None) -> None:
        t = cat.task_spec(version)
        self.spec = t
        self.version = t.version
        self.action_high = np.array([cat.ANGLE_MAX + 0.2, 1.1 * t.v_ceil])
        self.push_accel = t.push_accel
        self.push_distance = t.push_distance
        self.start_back = t.start_back
        super().__init__()
        self._start_offsets: np.ndarray | None = None
        self._perturb: SlidePerturbation | None = None

    def _build_template(self) -> SpecTemplate:
        template = super()._build_template()
        spec = template.spec
        spec.modelname = "robot_slide"
        body = spec.body("puck")
        r, g, b = cat.STICKER_RGB
        sticker = body.add_geom(name="sticker", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                size=[0.02, STICKER_HALF_THICKNESS, 0], rgba=[r, g, b, 1.0],
                                contype=0, conaffinity=0, density=0.0, mass=0.0)
        self._add_markers(spec)
        spec.worldbody.add_camera(name="top", pos=[0.0, 0.0, cat.CAMERA_HEIGHT],
                                  quat=[1.0, 0.0, 0.0, 0.0], fovy=cat.CAMERA_FOVY)
        spec.visual.global_.offwidth = cat.IMAGE_SIZE[0]
        spec.visual.global_.offheight = cat.IMAGE_SIZE[1]
        template.handles.update(sticker=sticker, pusher=spec.body("pusher"),
                                tip_pair=spec.pair("puck_pusher"))
        return template

    @staticmethod
    def _add_markers(spec: mujoco.MjSpec) -> None:
        cell = 8  # 64 px textures: small textures keep compiles fast (see envs.base)
        half = 0.5 * cat.MARKER_SIDE * 8 / 6  # marker plus its one-cell white quiet zone
        for mid, (cx, cy) in zip(cat.MARKER_IDS, cat.MARKER_CENTERS, strict=True):
            img = vision.marker_image(mid, cell_px=cell)
            tex = spec.add_texture(name=f"aruco{mid}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                   width=img.shape[1], height=img.shape[0], nchannel=3)
            tex.data = np.repeat(img[:, :, None], 3, axis=2).tobytes()
            mat = spec.add_material(name=f"aruco{mid}", texrepeat=[1, 1], texuniform=False)
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"aruco{mid}"
            spec.worldbody.add_geom(name=f"aruco{mid}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[half, half, 0.0005], pos=[cx, cy, 0.0005],
                                    material=f"aruco{mid}", contype=0, conaffinity=0)

    def _apply_params(self, template: SpecTemplate, params: np.ndarray) -> None:
        mass, mu_s, mu_o, damping, shape, sx, sy, hh = (float(v) for v in params)
        q = self._perturb or SlidePerturbation()
        # the pair friction is mean(surface, object): scaling both scales the pair's mu
        super()._apply_params(template, np.array([mass, q.mu_scale * mu_s, q.mu_scale * mu_o,
                                                  0, 0, q.tilt_deg[0], q.tilt_deg[1],
                                                  damping]))
        template.handles["tip_pair"].solref = [0.02, q.tip_dampratio]
        h = template.handles
        geom = h["puck"]
        if shape >= 0.5:
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = [sx, sy, hh]
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [sx, hh, 0.0]
        geom.pos = [0.0, 0.0, hh]
        h["sticker"].size = [0.6 * min(sx, sy), STICKER_HALF_THICKNESS, 0.0]
        h["sticker"].pos = [0.0, 0.0, 2 * hh + 1e-4 - STICKER_HALF_THICKNESS]
        h["pusher"].pos = [0.0, 0.0, hh]

    def _initial_qpos(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        qpos = super()._initial_qpos(states, actions)
        angle = actions[:, 0]
        yaw = angle if self._perturb is None or self._perturb.yaw is None else np.broadcast_to(
            np.asarray(self._perturb.yaw, float), angle.shape)
        qpos[:, 3:7] = _yaw_quat(yaw)
        qpos[:, 7] = states[:, 0] - self.start_back * np.cos(angle)
        qpos[:, 8] = states[:, 1] - self.start_back * np.sin(angle)
        if self._start_offsets is not None:
            qpos[:, 7:9] += self._start_offsets
        return qpos

    def rest_height(self) -> float:
        """``SlidePuck.rest_height`` on the nominal, unperturbed table, whatever slide asks first:
        computed inside a perturbed ``simulate_placed`` it would settle under that slide's tilt
        and friction, and every later slide of the process would start from that height
        (slides would then differ by ~1e-12 m with what the process simulated first)."""
        saved, self._perturb = self._perturb, None
        try:
            return super().rest_height()
        finally:
            self._perturb = saved

    def simulate_placed(self, params: np.ndarray, states: np.ndarray, actions: np.ndarray,
                        slider_starts: np.ndarray | None, nthread: int | None = None,
                        perturb: SlidePerturbation | None = None) -> Any:
        """``simulate`` with the slider tip starting at ``slider_starts (E, K, 2)`` (m) instead
        of exactly ``start_back`` behind the object: a real arm places the slider from the
        *detected* position, so a detection error shifts the push line off the object's
        centre (None: exactly there). ``perturb``: this call's friction scale, tilt, tip
        restitution and object yaw (one for the whole batch). Same arguments and result as
        ``simulate`` otherwise."""
        if slider_starts is not None:
            s = np.asarray(states, dtype=np.float64)
            a = np.asarray(actions, dtype=np.float64)
            d = np.stack([np.cos(a[..., 0]), np.sin(a[..., 0])], axis=-1)
            nominal = s - self.start_back * d
            self._start_offsets = (np.asarray(slider_starts, float) - nominal).reshape(-1, 2)
        self._perturb = perturb
        try:
            return self.simulate(params, states, actions, nthread=nthread)
        finally:
            self._start_offsets = None
            self._perturb = None


def object_params(obj: ObjectInfo) -> np.ndarray:
    """``(dp,)`` ``ROBOT_SPACE`` vector of a catalogue object (``KeyError`` names what is
    missing: real objects have no simulator parameters)."""
    missing = [n for n in ROBOT_SPACE.names if n not in obj.params]
    if missing:
        raise UnknownNameError(f"object {obj.name!r} lacks simulator parameters {missing}; use a "
                               "catalogue object (iida_lite.robot.catalogue.build_catalogue)")
    return ROBOT_SPACE.validate([float(obj.params[n]) for n in ROBOT_SPACE.names])


_TASKS: dict[cat.TaskSpec, RobotSlideTask] = {}


def get_robot_task(version: int | cat.TaskSpec | None = None) -> RobotSlideTask:
    """The shared ``RobotSlideTask`` of a task version (default ``catalogue.TASK_VERSION``, or a
    ``TaskSpec``; its spec template is built once)."""
    spec = cat.task_spec(version)
    if spec not in _TASKS:
        _TASKS[spec] = RobotSlideTask(spec)
    return _TASKS[spec]


class SimCamera:
    """The top camera of the simulated scene: renders the current model and object pose.

    A frame is rendered only when the scene changed since the last one (the object did not move,
    so the picture is the same), which halves the rendering of a collection."""

    def __init__(self, width: int = cat.IMAGE_SIZE[0], height: int = cat.IMAGE_SIZE[1]) -> None:
        self.size = (int(width), int(height))
        self._renderer: Any = None
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None
        self._key: tuple | None = None
        self._frame: np.ndarray | None = None
        self.renders = 0

    def show(self, model: mujoco.MjModel, object_xy: np.ndarray | None, yaw: float) -> None:
        """Set the scene: ``model`` with the object at ``object_xy`` (m; None = out of view)."""
        # lazy: rendering needs an OpenGL context, only when the camera is on
        from iida_lite.envs.render import OffscreenRenderer, RenderUnavailableError

        if model is not self._model:
            self.close()
            try:
                self._renderer = OffscreenRenderer(model, *self.size)
            except RenderUnavailableError as exc:
                raise DetectionError(f"the simulated camera cannot render: {exc} (or run "
                                     "without the camera: use_camera=False, --no-camera)"
                                     ) from None
            self._model, self._data = model, mujoco.MjData(model)
        xy = (50.0, 50.0) if object_xy is None else tuple(float(v) for v in object_xy)
        key = (id(model), xy, float(yaw))
        if key != self._key:
            q = self._data.qpos
            q[:] = 0.0
            q[0:2] = xy
            q[3:7] = _yaw_quat(np.array([yaw]))[0]
            q[7:9] = HOME_XY
            mujoco.mj_forward(model, self._data)
            self._key, self._frame = key, None

    def grab(self) -> np.ndarray:
        """RGB uint8 ``(H, W, 3)`` frame of the current scene."""
        if self._model is None:
            raise DetectionError("SimCamera.grab() before show(): no scene")
        if self._frame is None:
            self._frame = self._renderer.frame(self._data, camera="top")
            self.renders += 1
        return self._frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer, self._model, self._key, self._frame = None, None, None, None


class SimSliderRobot(SliderRobot):
    """The simulated arm (see the module docstring).

    Args:
        limits: slide limits (default ``catalogue.default_limits(task_version)``).
        seed: seeds execution, placement, detection and table noise (same seed, same slides).
        cell_seed: seeds the cell's fixed errors (calibration, tilt, friction field), drawn
            once: the same physical arm and table (default: ``seed``). An experiment on the
            cell a log was collected on passes the log's robot seed here and its own ``seed``.
        preset: a noise preset (``catalogue.NOISE_PRESETS``: ``"clean"``, ``"realistic"``,
            ``"paper"``; default: the task version's ``default_preset``), or give ``noise``.
        noise: an explicit ``catalogue.ExecNoise``.
        use_camera: locate the object in rendered frames (True) or read the simulator (False;
            detection noise still applies).
        keep_frames: return the start and end frames in every result.
        catalogue_seed: seed of ``self.catalogue``.
        dry_run: plan and validate without simulating.
        nthread: rollout threads of ``probe`` (default all cores).
        task_version: the task (``catalogue.TASKS``; default ``catalogue.TASK_VERSION``), or a
            ``catalogue.TaskSpec`` (a variant for a study).
    """

    name = "sim"

    def __init__(self, limits: SlideLimits | None = None, seed: int = 0,
                 preset: str | None = None, noise: cat.ExecNoise | None = None,
                 use_camera: bool = True, keep_frames: bool = False, catalogue_seed: int = 0,
                 dry_run: bool = False, nthread: int | None = None,
                 task_version: int | cat.TaskSpec | None = None,
                 cell_seed: int | None = None) -> None:
        # every argument is checked before anything is built (a float seed is not truncated)
        seed = check_seed("seed", seed)
        catalogue_seed = check_seed("catalogue_seed", catalogue_seed)
        cell_seed = None if cell_seed is None else check_seed("cell_seed", cell_seed)
        nthread = check_count("nthread", nthread, optional=True)
        if limits is not None and not isinstance(limits, SlideLimits):
            raise ArgumentError(f"limits must be a SlideLimits or None; got {limits!r}")
        if noise is not None and not isinstance(noise, cat.ExecNoise):
            raise ArgumentError(f"noise must be a catalogue.ExecNoise or None; got {noise!r}")
        spec = cat.task_spec(task_version)
        if preset is None:
            preset = spec.default_preset
        if noise is None:
            if preset not in cat.NOISE_PRESETS:
                raise ValueError(f"preset must be one of {sorted(cat.NOISE_PRESETS)}, got "
                                 f"{preset!r}")
            noise = cat.NOISE_PRESETS[preset]
        super().__init__(limits or cat.default_limits(spec), dry_run=dry_run)
        self.seed = seed
        self.preset = preset if noise == cat.NOISE_PRESETS.get(preset) else "custom"
        self.noise = noise
        self.use_camera = bool(use_camera)
        self.keep_frames = bool(keep_frames)
        self.nthread = nthread
        self.task = get_robot_task(spec)
        self.spec = spec
        self.catalogue = cat.build_catalogue(catalogue_seed)
        self.cell_seed = self.seed if cell_seed is None else cell_seed
        arm = np.random.default_rng([self.cell_seed, 11])  # the cell's fixed errors, once
        self.calibration_offset = arm.normal(0.0, 1.0, 2) * noise.calibration_offset_sd
        self.calibration_yaw = float(arm.normal(0.0, 1.0)) * noise.calibration_yaw_sd
        self.tilt_deg = tuple(float(v) for v in arm.normal(0.0, 1.0, 2) * noise.tilt_sd_deg)
        self._field = friction_field(self.cell_seed, noise.friction_field_sd,
                                     noise.friction_field_length)
        self.reseed()
        self.camera: SimCamera | None = None
        self.calibration: vision.Calibration | None = None
        self._params: np.ndarray | None = None
        self._model: mujoco.MjModel | None = None
        self._true_xy: np.ndarray | None = None
        self._yaw = 0.0
        self.motion_log: list[str] = []

    def reseed(self, *key: int) -> None:
        """Restart the execution, placement, detection and table noise streams from
        ``(seed, *key)``: experiments that compare methods trial by trial call ``reseed(trial
        ids...)`` before each trial, so every method meets the same noise whatever happened
        before. (The arm's fixed errors do not change.)"""
        streams = np.random.SeedSequence([self.seed, 7, *map(int, key)]).spawn(4)
        self._rng_exec, self._rng_place, self._rng_detect, self._rng_table = (
            np.random.default_rng(s) for s in streams)

    # ------------------------------------------------------------------ connection
    def _connect(self) -> None:
        if self.use_camera:
            self.camera = SimCamera()
            model = self._model or self.task.build_model(self.task.space.nominal())
            self.camera.show(model, None, 0.0)
            self.calibration = self.calibrate()

    def calibrate(self) -> vision.Calibration:
        """Calibrate the top camera from a rendered frame, exactly as a real camera is."""
        if self.camera is None:
            raise DetectionError("calibrate() needs use_camera=True and a connected arm")
        k = vision.camera_matrix_from_fovy(cat.CAMERA_FOVY, *cat.IMAGE_SIZE)
        return vision.calibrate(self.camera.grab(), vision.task_layout(), camera_matrix=k)

    def _disconnect(self) -> None:
        if self.camera is not None:
            self.camera.close()
            self.camera = None

    def _home(self) -> None:
        self.motion_log.append("home")

    def _stop(self) -> None:
        self.motion_log.append("stop")

    # ------------------------------------------------------------------ objects
    def object_named(self, name: str) -> ObjectInfo:
        """The catalogue's object ``name`` (its physics included)."""
        try:
            return self.catalogue.get(name)
        except KeyError as err:
            raise ValueError(str(err).strip("\"'")) from None

    def default_object(self) -> ObjectInfo:
        """The catalogue's first object (the simulated arm needs one to slide)."""
        return self.catalogue.objects[0]

    def _set_object(self, obj: ObjectInfo) -> None:
        self._params = object_params(obj)
        self._model = self.task.build_model(self._params)
        rgb = obj.params.get("rgb")
        if rgb is not None:  # a purely visual runtime edit
            self._model.geom_rgba[self._model.geom("puck").id, :3] = rgb
        x0, x1, y0, y1 = self.spec.start_region
        self._true_xy = None
        self._place(np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]))

    def _place(self, xy: np.ndarray) -> None:
        sd = self.noise.placement_sd
        self._true_xy = np.asarray(xy, float) + (self._rng_place.normal(0, sd, 2) if sd else 0)
        # put back square to the robot (a straight push meets a face), give or take the
        # operator's yaw; drawn after the position, so the position stream is the same as v1's
        if self.spec.carry_yaw:
            ysd = self.noise.placement_yaw_sd
            self._yaw = 0.5 * math.pi + (float(self._rng_place.normal(0, ysd)) if ysd else 0.0)
        else:
            self._yaw = 0.0

    def _reset_object(self, xy: np.ndarray | None) -> None:
        self._require_object()
        if xy is None:
            x0, x1, y0, y1 = self.spec.start_region
            xy = self._rng_place.uniform([x0, y0], [x1, y1])
        self._place(xy)

    def place_exactly(self, xy: Sequence[float]) -> None:
        """Put the object at ``xy`` (m) with no placement noise (tests, detection studies)."""
        self._require_object()
        self._true_xy = np.asarray(xy, dtype=np.float64).reshape(2).copy()

    def _require_object(self) -> None:
        if self._params is None:
            raise ValueError("no object on the table: call set_object(obj) first (objects: "
                             "robot.catalogue)")

    def true_object_xy(self) -> np.ndarray:
        """The simulator's object position ``(2,)``, m (ground truth)."""
        self._require_object()
        return self._true_xy.copy()

    # ------------------------------------------------------------------ sensing
    def _observe(self) -> tuple[np.ndarray, np.ndarray | None]:
        self._require_object()
        sd = self.noise.detection_sd
        frame = None
        if self.use_camera:
            assert self.camera is not None and self.calibration is not None
            self.camera.show(self._model, self._true_xy, self._yaw)
            frame = self.camera.grab()
            xy = vision.detect_object(frame, self.calibration, self.object.height)
        else:
            xy = self._true_xy.copy()
            if not self.limits.in_table(xy):  # as the camera: lost, not a wrong position
                raise DetectionError(f"object at {xy.round(3).tolist()} left the table "
                                     f"{self.limits.table_bounds}")
        if sd:
            xy = xy + self._rng_detect.normal(0.0, sd, 2)
        return xy, (frame if self.keep_frames else None)

    # ------------------------------------------------------------------ motion
    def _executed(self, angle: float, velocity: float) -> tuple[float, float]:
        n = self.noise
        if n.angle_sd:
            angle += float(self._rng_exec.normal(0.0, n.angle_sd))
        if n.speed_sd:
            velocity *= 1.0 + float(self._rng_exec.normal(0.0, n.speed_sd))
        return angle + self.calibration_yaw, velocity

    def _is_box(self) -> bool:
        return self._params is not None and self._params[4] >= 0.5  # ROBOT_SPACE "shape"

    def _yaw_at_start(self) -> float | None:
        """The object's yaw a push meets: kept from its last slide or placement (boxes, when
        the task carries yaw), else None (squared up to the push)."""
        return self._yaw if self.spec.carry_yaw and self._is_box() else None

    def _slide_yaw(self, angle: float) -> float | None:
        """``_yaw_at_start``, or for a squared-up box with ``contact_yaw_sd`` the push angle
        plus this slide's error (from the table stream)."""
        yaw = self._yaw_at_start()
        sd = self.noise.contact_yaw_sd
        if yaw is None and sd and self._is_box():
            return angle + float(self._rng_table.normal(0.0, sd))
        return yaw

    def perturbation(self, start_xy: np.ndarray, angle: float) -> SlidePerturbation:
        """This slide's physics: friction (per slide times the table's field at ``FIELD_PROBE``
        along the push from ``start_xy``), the arm's tilt, the tip's restitution, the yaw.
        Draws from the table stream (call once per slide)."""
        n = self.noise
        d = np.array([math.cos(angle), math.sin(angle)])
        log_mu = float(self._field(np.asarray(start_xy, float) + cat.FIELD_PROBE * d))
        if n.friction_sd:
            log_mu += float(self._rng_table.normal(0.0, n.friction_sd))
        damp = (float(self._rng_table.uniform(n.tip_dampratio_min, 1.0))
                if n.tip_dampratio_min < 1.0 else 1.0)
        return SlidePerturbation(mu_scale=math.exp(log_mu), tilt_deg=self.tilt_deg,
                                 tip_dampratio=damp, yaw=self._slide_yaw(angle))

    def _execute(self, plan: SlidePlan) -> dict[str, Any]:
        self._require_object()
        angle, vel = self._executed(plan.action.angle, plan.velocity)
        start = self._true_xy
        q = self.perturbation(start, angle)
        slider = np.asarray(plan.start_xy, float) + self.calibration_offset
        res = self.task.simulate_placed(self._params[None], start[None, None],
                                        np.array([[[angle, vel]]]), slider[None, None],
                                        nthread=1, perturb=q)
        self.motion_log.append("push")
        status = STATUS_NAMES[int(res.status[0, 0])]
        self._true_xy = res.next_states[0, 0].copy()
        quat = res.end_qpos[0, 0, 3:7]
        self._yaw = (float(2.0 * math.atan2(quat[3], quat[0])) if self.spec.carry_yaw
                     else angle)
        peak = min(vel, math.sqrt(plan.accel * self.limits.push_distance))
        return {"achieved_speed": peak, "duration_s": float(res.duration_s[0, 0]),
                "status": status,
                "meta": {"true_start_xy": start.tolist(), "true_end_xy": self._true_xy.tolist(),
                         "executed_angle": angle, "executed_velocity": vel,
                         **({"mu_scale": q.mu_scale, "tip_dampratio": q.tip_dampratio,
                             "start_yaw": q.yaw} if self.noise.table_noise else {})}}

    def probe(self, start_xy: Sequence[float], actions: np.ndarray) -> np.ndarray:
        """End positions ``(n, 2)`` of ``actions (n, 2)`` all slid from ``start_xy`` (m), in one
        batched simulation without noise or camera (independent slides; the object's present
        yaw when the task carries it, the table's nominal friction, the middle of the tip's
        restitution range, no tilt, no calibration error); rows whose slide did not end at rest
        inside the table are NaN. The object is not moved."""
        self._require_connected("probe()")
        self._require_object()
        acts = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
        starts = np.broadcast_to(np.asarray(start_xy, float), acts.shape)
        nominal = SlidePerturbation(yaw=self._yaw_at_start(),
                                    tip_dampratio=0.5 * (self.noise.tip_dampratio_min + 1.0))
        res = self.task.simulate_placed(self._params[None], starts[None], acts[None], None,
                                        nthread=self.nthread, perturb=nominal)
        out = res.next_states[0].copy()
        ok = (res.status[0] == 0) & np.array([self.limits.in_table(p) for p in out])
        out[~ok] = np.nan
        return out

    def fresh_start(self, goal: Sequence[float], rng: np.random.Generator, tol: float = 0.02,
                    tries: int = 100) -> np.ndarray:
        """A start ``(2,)`` m drawn uniformly from the task's start region from which ``goal``
        is reachable: some feasible action at the bearing to the goal (or 3 degrees either
        side) ends within ``tol`` m of it in the nominal simulator (``probe``, 3 x 16 slides
        per candidate). Candidates whose bearing is outside the angle range, or whose distance
        to the goal is outside the object's slide lengths (measured once, at the slowest and
        fastest speed straight ahead, with 20 % to spare) are skipped without simulating.
        Raises ``ValueError`` if none of ``tries`` candidates reaches it. Uses only ``rng``;
        the object stays where it was."""
        self._require_object()
        goal = np.asarray(goal, dtype=np.float64).reshape(2)
        x0, x1, y0, y1 = self.spec.start_region
        lim = self.limits
        centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
        ahead = 0.5 * (lim.angle_min + lim.angle_max)
        ends = self.probe(centre, np.array([[ahead, lim.v_min], [ahead, lim.v_max(ahead)]]))
        lengths = np.linalg.norm(ends - centre, axis=1)
        short = 0.8 * lengths[0] if np.isfinite(lengths[0]) else 0.0
        long = 1.2 * lengths[1] if np.isfinite(lengths[1]) else np.inf
        frac = np.linspace(0.0, 1.0, 16)
        for _ in range(int(tries)):
            start = rng.uniform([x0, y0], [x1, y1])
            d = goal - start
            bearing = math.atan2(d[1], d[0])
            if not (lim.angle_min <= bearing <= lim.angle_max
                    and short <= float(np.hypot(*d)) <= long):
                continue
            angles = np.clip(bearing + np.radians([-3.0, 0.0, 3.0]), lim.angle_min,
                             lim.angle_max)
            acts = np.array([[a, lim.v_min + f * (float(lim.v_max(a)) - lim.v_min)]
                             for a in angles for f in frac])
            miss = np.linalg.norm(self.probe(start, acts) - goal, axis=1)
            if np.any(np.isfinite(miss)) and np.nanmin(miss) <= tol:
                return start
        raise ValueError(f"no start in {self.spec.start_region} reaches goal "
                         f"{goal.round(3).tolist()} within {tol} m ({tries} tries)")

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        if self.cell_seed != self.seed:
            d["cell_seed"] = self.cell_seed
        d.update({"seed": self.seed, "preset": self.preset, "noise": self.noise.describe(),
                  "use_camera": self.use_camera, "catalogue_seed": self.catalogue.seed,
                  "task_version": self.spec.version})
        return d


def measure_detection_error(n: int = 60, seed: int = 0, obj_names: Sequence[str] = (
        "green_cup", "red_bottle_square_up", "first_aid", "sponge")) -> dict[str, Any]:
    """Detection error of the rendered pipeline (clean preset) at ``n`` positions uniform over
    the table rectangle, cycling through ``obj_names`` (tall and flat objects).

    Returns ``{"errors_m": (n,), "median_m", "p95_m", "max_m"}``."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = cat.TABLE_BOUNDS
    errs = []
    robot = SimSliderRobot(seed=seed, preset="clean", use_camera=True)
    counts = np.bincount(np.arange(int(n)) % len(obj_names), minlength=len(obj_names))
    with robot:
        for name, count in zip(obj_names, counts, strict=True):  # one renderer per object
            robot.set_object(robot.catalogue.get(name))
            for _ in range(int(count)):
                xy = rng.uniform([x0 + 0.05, y0 + 0.05], [x1 - 0.05, y1 - 0.05])
                robot.place_exactly(xy)
                errs.append(float(np.linalg.norm(robot.observe_object() - xy)))
    e = np.asarray(errs)
    return {"errors_m": e, "median_m": float(np.median(e)), "p95_m": float(np.percentile(e, 95)),
            "max_m": float(e.max())}




def replay_slides(path: str | Path, params: np.ndarray, split: str | None = None,
                  nthread: int | None = None) -> dict[str, np.ndarray]:
    """Re-simulate the ``ok`` slides of a simulated arm's log with other objects' parameters,
    each slide under its own logged nuisance: the true start, the executed angle and speed, the
    slider's start (the plan's plus the cell's calibration offset), the cell's tilt, this slide's
    friction scale, tip restitution and yaw -- "what would object ``e`` have done in this very
    slide". Camera detection is not replayed (the ends are true positions).

    The slider's start is re-planned from the start detected at slide time (the result's
    ``start_xy``): the intent's plan was made from an earlier look at the object, with its own
    detection error.

    Args:
        path: a log written by ``SimSliderRobot`` (its header names the cell: robot seed,
            noise preset, task version).
        params: ``(E, 8)`` ``ROBOT_SPACE`` vectors to replay with.
        split: only the slides of objects of this split (the order of ``log_to_dataset``).

    Returns:
        ``{"ends" (E, M, 2) m, "true_ends" (M, 2) m (logged), "own_ends" (M, 2) m (the slides
        replayed with their own object's parameters: equal to ``true_ends`` when the replay is
        faithful), "starts" (M, 2) m (the detected starts: the data set's states)}``.
    """
    contents = read_log(path)
    hdr = contents.header.get("robot", {})
    if hdr.get("backend") != "sim":
        raise ValueError(f"{path}: only a simulated arm's log can be replayed; its backend is "
                         f"{hdr.get('backend')!r}")
    p = ROBOT_SPACE.validate(np.asarray(params, dtype=np.float64))
    if p.ndim != 2:
        raise ValueError(f"params must be (E, {ROBOT_SPACE.dim}); got shape {p.shape}")
    cell = SimSliderRobot(seed=int(hdr["seed"]), preset=hdr.get("preset"),
                          task_version=int(hdr["task_version"]), use_camera=False,
                          cell_seed=hdr.get("cell_seed"))
    objs = contents.objects()
    task = cell.task
    ends, true_ends, own, starts = [], [], [], []
    for s in contents.completed_slides():
        obj = objs[s["intent"]["object"]]
        if split is not None and obj["split"] != split:
            continue
        meta = s["result"]["meta"]
        start = np.asarray(meta["true_start_xy"], float)
        act = np.array([meta["executed_angle"], meta["executed_velocity"]])
        # the executed plan starts from the start detected at slide time (the result's), not
        # from the intent's earlier look at the object
        a = s["intent"]["action"]
        plan = make_plan(cell.limits, np.asarray(s["result"]["start_xy"], float),
                         SlideAction(a["angle"], a["velocity"]))
        slider = np.asarray(plan.start_xy, float) + cell.calibration_offset
        q = SlidePerturbation(mu_scale=float(meta.get("mu_scale", 1.0)),
                              tilt_deg=cell.tilt_deg,
                              tip_dampratio=float(meta.get("tip_dampratio", 1.0)),
                              yaw=meta.get("start_yaw"))
        batch = np.concatenate([p, [[float(obj["params"][n]) for n in ROBOT_SPACE.names]]])
        n = batch.shape[0]
        res = task.simulate_placed(batch, np.broadcast_to(start, (n, 1, 2)).copy(),
                                   np.broadcast_to(act, (n, 1, 2)).copy(),
                                   np.broadcast_to(slider, (n, 1, 2)).copy(),
                                   nthread=nthread, perturb=q)
        ends.append(res.next_states[:-1, 0])
        own.append(res.next_states[-1, 0])
        true_ends.append(meta["true_end_xy"])
        starts.append(s["result"]["start_xy"])
    if not ends:
        raise ValueError(f"{path}: no ok slides" + (f" of split {split!r}" if split else ""))
    return {"ends": np.stack(ends, axis=1), "true_ends": np.asarray(true_ends, float),
            "own_ends": np.asarray(own), "starts": np.asarray(starts, float)}


__all__ = ["ROBOT_SPACE", "RobotSlideTask", "SimCamera", "SimSliderRobot", "SlideAction",
           "SlidePerturbation", "friction_field", "get_robot_task", "measure_detection_error",
           "object_params", "replay_slides"]
