"""The UR backend: a UR arm through ur_rtde (``pip install iida-lite[ur]``), imported lazily.

Follows the course's reference sheet (robot.md sections 1, 4 and 6):

* ``connect``: ``rtde_receive.RTDEReceiveInterface(host)`` and, unless in a dry run,
  ``rtde_control.RTDEControlInterface(host)``, each tried up to ``URConfig.connect_retries``
  times (airo-mono retries after e-stops); a constructor ``RuntimeError`` becomes a
  ``RobotConnectionError`` carrying the fix to try. A dry run never creates a control interface.
* ``plan`` (before anything moves): every slider pose (approach, start, end, retract) in the
  base frame must lie inside ``URConfig.workspace_box`` and pass ``isPoseWithinSafetyLimits``
  and ``getInverseKinematicsHasSolution``, else ``UnreachablePoseError``.
* ``connect`` then refuses to start (``RobotSetupError``) unless the receive interface is
  connected, the pendant's speed slider is at 100% (``getTargetSpeedFraction``), and, with a
  control interface, the TCP offset (``getTCPOffset``) and the payload (``getPayload``) are the
  configured ones (``URConfig.tcp_offset``, ``payload_kg``): a slide at another speed, with
  another tool point or another payload, is not the slide the plan describes.
* ``slide``: safety state (``isProtectiveStopped``, ``isEmergencyStopped``, ``getSafetyMode``)
  checked before and after every motion, and every ``moveL``'s return checked; ``moveL`` to
  the approach and down to the start; the push is an asynchronous ``moveL(end, v, a, True)``
  followed to its end: first wait until it has started --
  ``getAsyncOperationProgressEx().isAsyncOperationRunning()``, or a new ``operationId()`` (a
  push that started and ended between two polls) -- at most ``URConfig.push_start_timeout_s``,
  then until it is no longer running (ur_rtde's asynchronous-path example waits the same two
  phases), polling the safety mode and
  the robot mode every ``poll_s`` and calling ``stopL`` on any change (a protective stop
  mid-push raises at once, not at the timeout), on the timeout or on ``KeyboardInterrupt``
  (re-raised). The deprecated ``getAsyncOperationProgress`` is never used: it is negative both
  before the move starts and after it ends, so a first poll before the start looked like the
  end, the retract cut the push short and a truncated push was logged as ``ok``. The achieved
  peak tool speed (``getActualTCPSpeed``) is compared with the planned peak: beyond
  ``URConfig.speed_tolerance`` the slide's status is ``speed_mismatch`` (kept in the log, not
  used as data); then retract, wait until the object is still, observe.
* The code never unlocks a protective stop and never calls the dashboard: a fault raises
  ``RobotFaultError`` with the safety mode, and the operator clears it on the pendant.
* The first real motion asks the operator to confirm; ``reset_object`` asks the operator to put
  the object back (both through callbacks, default: the terminal).

The camera is any ``vision.Camera`` (default ``vision.OpenCVCamera``), with the same
calibration and detection as the simulated arm.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from iida_lite.robot import vision
from iida_lite.robot.catalogue import build_catalogue, default_limits
from iida_lite.robot.contract import (
    DetectionError,
    IIDARobotError,
    ObjectInfo,
    RobotConnectionError,
    RobotFaultError,
    RobotSetupError,
    SlideLimits,
    SlidePlan,
    SliderRobot,
    UnreachablePoseError,
)
from iida_lite.robot.intrinsics import Intrinsics, UndistortedCamera

SAFETY_NORMAL = 1
"""``getSafetyMode()`` value of normal operation (UR RTDE: 1 NORMAL, 2 REDUCED, 3 PROTECTIVE_STOP,
4 RECOVERY, 5 SAFEGUARD_STOP, 6 SYSTEM_EMERGENCY_STOP, 7 ROBOT_EMERGENCY_STOP, 8 VIOLATION,
9 FAULT). Anything else stops the slide."""

CONNECTION_FIXES: tuple[tuple[str, str], ...] = (
    ("Could not connect", "check the robot's IP address, the network cable and that the robot "
     "is powered on"),
    ("Failed to start control script", "power the robot on, release the brakes and clear any "
     "protective stop on the teach pendant"),
    ("enable remote control", "switch the e-Series teach pendant to Remote Control mode"),
    ("Timeout connecting to UR dashboard", "check the network and that the dashboard server "
     "(port 29999) is enabled"),
)
"""ur_rtde constructor messages (prefixes) and the fix to print for each (robot.md section 1)."""


def connection_fix(message: str) -> str:
    """The fix for a ur_rtde constructor error message."""
    for needle, fix in CONNECTION_FIXES:
        if needle.lower() in message.lower():
            return fix
    return "check that the robot is on, reachable and in Remote Control; then retry"


@dataclass(frozen=True)
class URConfig:
    """Cell configuration of a UR arm (metres, radians, base frame unless said otherwise).

    Attributes:
        host: the robot's IP address.
        base_from_table: 4x4 row-major transform (16 numbers) of table-frame points into the
            robot's base frame.
        slider_z: height of the slider tip above the table during the push, m (table frame).
        approach_height: height above the table for travel moves, m (table frame).
        tool_rotvec: tool orientation (axis-angle) for every pose, base frame.
        home_pose: the safe pose ``[x, y, z, rx, ry, rz]`` above the table, base frame.
        workspace_box: ``(x_min, x_max, y_min, y_max, z_min, z_max)`` every pose must lie in.
        travel_speed, travel_accel: moveL speed (m/s) and acceleration (m/s^2) of travel moves.
        push_timeout_margin_s: the push is stopped this long after its planned duration.
        poll_s: polling period of the push, s.
        connect_retries: constructor attempts per interface.
        retry_wait_s: pause between attempts, s.
        still_tol_m, still_window_s, still_timeout_s: the object is at rest once two detections
            ``still_window_s`` apart agree within ``still_tol_m``; ``not_stopped`` after
            ``still_timeout_s``.
        push_start_timeout_s: the asynchronous push must report running within this long
            (assumed: ur_rtde hands a command to the controller within a few 2 ms control
            cycles; its example polls every 10 ms).
        tcp_offset: the tool centre point the slider tip is, ``[x, y, z, rx, ry, rz]`` (m, rad,
            flange frame), as set on the pendant; ``connect`` refuses another.
        tcp_tolerance: largest difference allowed per TCP component (m or rad; assumed: well
            below the 5 cm success radius and the 2 mm rest test).
        payload_kg, payload_tolerance_kg: the tool's mass as set on the pendant, and the largest
            difference allowed (assumed: a slider tool of a few hundred grams).
        speed_tolerance: relative difference between the achieved and the planned peak tool
            speed beyond which a slide is marked ``speed_mismatch`` (assumed 10%: the fakes'
            tracking error is 3%; the push is short, so the controller may not reach its
            cruise speed when the acceleration limit binds).
    """

    host: str = "192.168.1.10"
    base_from_table: tuple[float, ...] = (1, 0, 0, 0,
                                          0, 1, 0, 0.8,
                                          0, 0, 1, 0.0,
                                          0, 0, 0, 1)
    slider_z: float = 0.02
    approach_height: float = 0.12
    tool_rotvec: tuple[float, float, float] = (math.pi, 0.0, 0.0)
    home_pose: tuple[float, ...] = (0.0, 0.3, 0.4, math.pi, 0.0, 0.0)
    workspace_box: tuple[float, ...] = (-0.8, 0.8, 0.15, 1.45, 0.0, 0.6)
    travel_speed: float = 0.25
    travel_accel: float = 1.2
    push_timeout_margin_s: float = 2.0
    poll_s: float = 0.002
    connect_retries: int = 3
    retry_wait_s: float = 1.0
    still_tol_m: float = 0.002
    still_window_s: float = 0.5
    still_timeout_s: float = 10.0
    push_start_timeout_s: float = 0.5
    tcp_offset: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    tcp_tolerance: float = 1e-3
    payload_kg: float = 0.0
    payload_tolerance_kg: float = 0.05
    speed_tolerance: float = 0.10

    def __post_init__(self) -> None:
        if len(self.base_from_table) != 16:
            raise ValueError("base_from_table needs 16 numbers (a row-major 4x4 transform)")
        if len(self.home_pose) != 6 or len(self.workspace_box) != 6:
            raise ValueError("home_pose and workspace_box need 6 numbers each")
        if self.connect_retries < 1:
            raise ValueError("connect_retries must be >= 1")
        if len(self.tcp_offset) != 6:
            raise ValueError("tcp_offset needs 6 numbers [x, y, z, rx, ry, rz] (m, rad)")
        for name in ("push_start_timeout_s", "tcp_tolerance", "payload_tolerance_kg",
                     "speed_tolerance", "poll_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"URConfig.{name} must be > 0; got {getattr(self, name)!r}")

    def to_base(self, xy: Sequence[float], z: float) -> list[float]:
        """Pose ``[x, y, z, rx, ry, rz]`` in the base frame of table point ``(x, y, z)``."""
        t = np.asarray(self.base_from_table, dtype=np.float64).reshape(4, 4)
        p = t @ np.array([float(xy[0]), float(xy[1]), float(z), 1.0])
        return [float(p[0]), float(p[1]), float(p[2]), *map(float, self.tool_rotvec)]


def _ask_terminal(question: str) -> bool:
    return input(f"{question} [y/N] ").strip().lower() in ("y", "yes")


def _place_by_terminal(xy: np.ndarray | None, obj: ObjectInfo | None) -> None:
    where = "anywhere in the start region" if xy is None else f"at {np.round(xy, 3).tolist()} m"
    name = obj.name if obj is not None else "the object"
    input(f"Put {name} {where}, then press Enter ")


class URSliderRobot(SliderRobot):
    """A UR arm through ur_rtde (see the module docstring).

    Args:
        config: the cell (``URConfig``).
        host: the robot's address, replacing ``config.host`` (``make_robot("ur", host=...)``).
        limits: slide limits in the table frame (default ``catalogue.default_limits()``).
        camera: a ``vision.Camera`` (default: ``vision.OpenCVCamera(camera_index)`` at connect).
        calibration: a ``vision.Calibration`` (default: calibrated at connect from a frame).
        camera_matrix: intrinsics for the parallax correction when calibrating at connect.
        camera_xyz: or the measured camera centre in the table frame, m.
        camera_index: OpenCV camera index for the default camera.
        intrinsics: the camera's measured intrinsics and distortion
            (``intrinsics.Intrinsics``, ``robot calibrate-camera``): every frame is undistorted
            with them before detection, and their camera matrix serves the parallax correction
            unless ``camera_matrix`` is given.
        dry_run: plan, validate and report with zero motion; never creates a control interface.
        confirm: ``confirm(question) -> bool`` before the first real motion (``None``: never ask).
        operator: ``operator(xy, object)`` puts the object back (default: a terminal prompt).
        sleep, clock: injectable time functions (tests).
    """

    name = "ur"

    def __init__(self, config: URConfig | None = None, host: str | None = None,
                 limits: SlideLimits | None = None,
                 camera: vision.Camera | None = None,
                 calibration: vision.Calibration | None = None,
                 camera_matrix: np.ndarray | None = None,
                 camera_xyz: Sequence[float] | None = None, camera_index: int = 0,
                 intrinsics: Intrinsics | None = None,
                 layout: vision.MarkerLayout | None = None, dry_run: bool = False,
                 confirm: Callable[[str], bool] | None = _ask_terminal,
                 operator: Callable[[np.ndarray | None, ObjectInfo | None], None] = (
                     _place_by_terminal),
                 sleep: Callable[[float], None] = time.sleep,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(limits or default_limits(), dry_run=dry_run)
        self.config = config or URConfig()
        if host is not None:
            if not isinstance(host, str) or not host.strip():
                raise ValueError(f"host must be the robot's address, e.g. '192.168.1.10'; got "
                                 f"{host!r}")
            self.config = dataclasses.replace(self.config, host=host)
        self.camera = camera
        self.calibration = calibration
        self.camera_matrix = camera_matrix
        self.camera_xyz = camera_xyz
        self.camera_index = camera_index
        self.intrinsics = intrinsics
        if intrinsics is not None and camera_matrix is None:
            self.camera_matrix = intrinsics.k
        self.layout = layout
        self.confirm = confirm
        self.operator = operator
        self.sleep = sleep
        self.clock = clock
        self.rtde_c: Any = None
        self.rtde_r: Any = None
        self._confirmed = confirm is None
        self._own_camera = False

    # ------------------------------------------------------------------ connection
    def _construct(self, factory: Callable[[str], Any], what: str) -> Any:
        last = ""
        for attempt in range(self.config.connect_retries):
            try:
                return factory(self.config.host)
            except RuntimeError as exc:
                last = str(exc)
                if attempt + 1 < self.config.connect_retries:
                    self.sleep(self.config.retry_wait_s)
        raise RobotConnectionError(f"{what} to {self.config.host} failed "
                                   f"{self.config.connect_retries} times: {last}",
                                   connection_fix(last))

    def _connect(self) -> None:
        try:
            import rtde_receive
        except ImportError:
            raise RobotConnectionError("ur_rtde is not installed",
                                       "pip install 'iida-lite[ur]'") from None
        self.rtde_r = self._construct(rtde_receive.RTDEReceiveInterface, "RTDE receive")
        try:
            if not self.dry_run:
                import rtde_control

                self.rtde_c = self._construct(rtde_control.RTDEControlInterface,
                                              "RTDE control")
            self.check_safety("connect")
            self.check_setup()
            if self.camera is None:
                self.camera = vision.OpenCVCamera(self.camera_index)
                self._own_camera = True
            if self.intrinsics is not None and not isinstance(self.camera, UndistortedCamera):
                self.camera = UndistortedCamera(self.camera, self.intrinsics)
            if self.calibration is None:
                self.calibration = self.calibrate()
        except BaseException:
            self._close_interfaces()
            raise

    def calibrate(self) -> vision.Calibration:
        """Calibrate the camera from one frame (markers of ``layout``)."""
        if self.camera is None:
            raise DetectionError("no camera")
        return vision.calibrate(self.camera.grab(), self.layout or vision.task_layout(),
                                camera_matrix=self.camera_matrix, camera_xyz=self.camera_xyz)

    def _close_interfaces(self) -> None:
        if self.rtde_c is not None:
            try:
                self.rtde_c.stopScript()
            finally:
                self.rtde_c.disconnect()
                self.rtde_c = None
        if self.rtde_r is not None:
            self.rtde_r.disconnect()
            self.rtde_r = None
        if self._own_camera and self.camera is not None:
            self.camera.close()
            self.camera, self._own_camera = None, False

    def _disconnect(self) -> None:
        self._close_interfaces()

    # ------------------------------------------------------------------ safety
    def check_safety(self, when: str) -> None:
        """Raise ``RobotFaultError`` unless the arm is connected and in normal safety mode.
        Never clears anything."""
        r = self.rtde_r
        if self.rtde_c is not None and not self.rtde_c.isConnected():
            raise RobotConnectionError(f"{when}: the RTDE control interface lost its connection",
                                       "check the network, then reconnect")
        mode = r.getSafetyMode()
        if r.isEmergencyStopped():
            raise RobotFaultError(f"{when}: emergency stop is engaged", mode)
        if r.isProtectiveStopped():
            raise RobotFaultError(f"{when}: the robot is protective-stopped", mode)
        if mode != SAFETY_NORMAL:
            raise RobotFaultError(f"{when}: safety mode is not normal", mode)

    def check_setup(self) -> None:
        """Refuse (``RobotSetupError``, before anything moves) a cell that would not run the
        slide the plan describes: the receive interface disconnected, the pendant's speed
        slider below 100%, or (with a control interface) a TCP offset or payload other than
        ``URConfig.tcp_offset`` / ``payload_kg``."""
        r, cfg = self.rtde_r, self.config
        if not r.isConnected():
            raise RobotConnectionError("the RTDE receive interface is not connected",
                                       "check the network, then reconnect")
        fraction = float(r.getTargetSpeedFraction())
        if fraction < 0.999:
            raise RobotSetupError(f"the speed slider on the teach pendant is at "
                                  f"{100 * fraction:.0f}%: every slide would run slower than "
                                  "planned; set it to 100%")
        if self.rtde_c is None:
            return  # a dry run reads no control state
        tcp = [float(v) for v in self.rtde_c.getTCPOffset()]
        if len(tcp) != 6 or max(abs(a - b) for a, b in zip(tcp, cfg.tcp_offset,
                                                           strict=True)) > cfg.tcp_tolerance:
            raise RobotSetupError(f"the robot's TCP offset is {np.round(tcp, 4).tolist()}, the "
                                  f"cell's is {list(cfg.tcp_offset)} (URConfig.tcp_offset): set "
                                  "the slider's TCP on the pendant or in the configuration")
        payload = float(r.getPayload())
        if abs(payload - cfg.payload_kg) > cfg.payload_tolerance_kg:
            raise RobotSetupError(f"the robot's payload is {payload:.3f} kg, the cell's is "
                                  f"{cfg.payload_kg:.3f} kg (URConfig.payload_kg): set the "
                                  "slider tool's mass on the pendant or in the configuration")

    def _poses(self, plan: SlidePlan) -> dict[str, list[float]]:
        cfg = self.config
        return {"approach": cfg.to_base(plan.start_xy, cfg.approach_height),
                "start": cfg.to_base(plan.start_xy, cfg.slider_z),
                "end": cfg.to_base(plan.end_xy, cfg.slider_z),
                "retract": cfg.to_base(plan.end_xy, cfg.approach_height)}

    def _check_reachable(self, plan: SlidePlan) -> None:
        x0, x1, y0, y1, z0, z1 = self.config.workspace_box
        for label, pose in self._poses(plan).items():
            x, y, z = pose[:3]
            if not (x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1):
                raise UnreachablePoseError(
                    f"{label} pose {np.round(pose[:3], 4).tolist()} (base frame) lies outside "
                    f"the workspace box {self.config.workspace_box}")
            if self.rtde_c is None:
                continue  # dry run: no control interface to ask
            if not self.rtde_c.isPoseWithinSafetyLimits(pose):
                raise UnreachablePoseError(f"{label} pose {np.round(pose, 4).tolist()} violates "
                                           "the robot's safety limits (isPoseWithinSafetyLimits)")
            if not self.rtde_c.getInverseKinematicsHasSolution(pose):
                raise UnreachablePoseError(f"{label} pose {np.round(pose, 4).tolist()} has no "
                                           "inverse-kinematics solution")

    # ------------------------------------------------------------------ motion
    def _move(self, pose: Sequence[float], speed: float, accel: float, label: str) -> None:
        if not self.rtde_c.moveL(list(pose), speed, accel):
            self.check_safety(f"after {label}")
            raise RobotFaultError(f"moveL to the {label} pose failed", self.rtde_r.getSafetyMode())

    def _confirm_first(self) -> None:
        if not self._confirmed:
            if not self.confirm(f"First real motion of the UR at {self.config.host}: is the "
                                "cell clear and the emergency stop at hand?"):
                raise IIDARobotError("the operator did not confirm the first motion")
            self._confirmed = True

    def _home(self) -> None:
        self.check_safety("before home")
        self._confirm_first()
        self._move(self.config.home_pose, self.config.travel_speed, self.config.travel_accel,
                   "home")
        self.check_safety("after home")

    def _push(self, end: list[float], plan: SlidePlan) -> float:
        """The asynchronous push, followed to its end (see the module docstring); returns the
        peak measured tool speed (m/s). Raises ``RobotFaultError`` (after ``stopL``) when the
        push is refused, does not start, changes safety or robot mode, or overruns."""
        c, r, cfg = self.rtde_c, self.rtde_r, self.config
        timeout = plan.push_duration_s + cfg.push_timeout_margin_s
        peak = 0.0
        safety, mode = r.getSafetyMode(), r.getRobotMode()

        def watch(phase: str) -> None:
            nonlocal peak
            now_safety, now_mode = r.getSafetyMode(), r.getRobotMode()
            if now_safety != safety or now_mode != mode:
                c.stopL(10.0)
                raise RobotFaultError(f"{phase}: the safety mode went {safety} -> {now_safety} "
                                      f"and the robot mode {mode} -> {now_mode}; the push was "
                                      "stopped", now_safety)
            speed = r.getActualTCPSpeed()
            peak = max(peak, float(np.linalg.norm(np.asarray(speed[:3], dtype=float))))

        try:
            before = c.getAsyncOperationProgressEx().operationId()
            if not c.moveL(end, plan.velocity, plan.accel, True):
                self.check_safety("the push was refused")
                raise RobotFaultError("the asynchronous push (moveL) was refused by the "
                                      "controller", r.getSafetyMode())
            t0 = self.clock()
            while True:  # started: running, or already over under a new operation id
                status = c.getAsyncOperationProgressEx()
                if status.isAsyncOperationRunning() or status.operationId() != before:
                    break
                watch("waiting for the push to start")
                if self.clock() - t0 > cfg.push_start_timeout_s:
                    c.stopL(10.0)
                    raise RobotFaultError(f"the push did not start within "
                                          f"{cfg.push_start_timeout_s:.2f} s and was stopped",
                                          r.getSafetyMode())
                self.sleep(cfg.poll_s)
            while c.getAsyncOperationProgressEx().isAsyncOperationRunning():
                watch("during the push")
                if self.clock() - t0 > timeout:
                    c.stopL(10.0)
                    raise RobotFaultError(f"the push did not finish within {timeout:.2f} s and "
                                          "was stopped", r.getSafetyMode())
                self.sleep(cfg.poll_s)
            watch("at the end of the push")
        except KeyboardInterrupt:
            c.stopL(10.0)
            raise
        except RuntimeError as err:  # ur_rtde's own errors (a lost connection, say)
            self._stop()
            raise RobotConnectionError(f"ur_rtde failed during the push: {err}",
                                       "check the network and the pendant, then reconnect"
                                       ) from err
        return peak

    def _wait_until_still(self) -> tuple[str, float]:
        """Detections until the object rests: ``(status, seconds waited)``."""
        cfg = self.config
        t0 = self.clock()
        prev = self._observe()[0]
        while self.clock() - t0 < cfg.still_timeout_s:
            self.sleep(cfg.still_window_s)
            now = self._observe()[0]
            if float(np.linalg.norm(now - prev)) < cfg.still_tol_m:
                return "ok", self.clock() - t0
            prev = now
        return "not_stopped", self.clock() - t0

    def _execute(self, plan: SlidePlan) -> dict[str, Any]:
        cfg = self.config
        self.check_safety("before the slide")
        self._confirm_first()
        poses = self._poses(plan)
        self._move(poses["approach"], cfg.travel_speed, cfg.travel_accel, "approach")
        self._move(poses["start"], 0.05, 0.5, "start")
        self.check_safety("before the push")
        t0 = self.clock()
        peak = self._push(poses["end"], plan)
        self.check_safety("after the push")
        self._move(poses["retract"], cfg.travel_speed, cfg.travel_accel, "retract")
        self.check_safety("after the retract")
        status, _ = self._wait_until_still()
        mismatch = abs(peak - plan.peak_speed) > cfg.speed_tolerance * plan.peak_speed
        if mismatch and status == "ok":
            status = "speed_mismatch"
        return {"achieved_speed": peak, "duration_s": self.clock() - t0, "status": status,
                "meta": {"poses": poses, "planned_peak_speed": plan.peak_speed,
                         "speed_tolerance": cfg.speed_tolerance}}

    def _stop(self) -> None:
        if self.rtde_c is not None:
            try:
                self.rtde_c.stopL(10.0)
            except RuntimeError:
                pass  # best effort: the connection may be gone already

    def object_named(self, name: str) -> ObjectInfo:
        """The catalogue's object ``name`` as a real object: name, split, surface and height
        (a real arm has no simulated physics)."""
        try:
            o = build_catalogue(0).get(name)
        except KeyError as err:
            raise ValueError(str(err).strip("\"'")) from None
        return ObjectInfo(o.name, o.split, o.surface, o.height)

    # ------------------------------------------------------------------ sensing and objects
    def _observe(self) -> tuple[np.ndarray, np.ndarray | None]:
        if self.camera is None or self.calibration is None:
            raise DetectionError("no calibrated camera: connect() first")
        frame = self.camera.grab()
        height = self.object.height if self.object is not None else 0.0
        return vision.detect_object(frame, self.calibration, height), frame

    def _reset_object(self, xy: np.ndarray | None) -> None:
        self.operator(xy, self.object)

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        d.update({"host": self.config.host, "config": self.config.__dict__,
                  "intrinsics": None if self.intrinsics is None else self.intrinsics.__dict__})
        return d
