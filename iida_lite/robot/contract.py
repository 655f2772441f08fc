"""The robot contract: actions, limits, plans, results, errors and the arm base class (numpy only).

The robot sliding task of the paper: a UR10 places a slider behind the object on the line of the
push angle and translates it ``push_distance`` m at the chosen tool velocity; the object slides
and stops. Action ``a = (angle [rad], velocity [m/s])``, state ``s`` = the object's ``(x, y)`` on
the table (m, table frame) before the slide and ``s'`` at rest after it -- Slide Puck's state and
action exactly.

Everything here is a pure value or a pure check: no robot library, no camera, no torch. Every
backend (``iida_lite.robot.sim``, ``iida_lite.robot.ur`` or an arm of your own) subclasses
``SliderRobot`` and implements the few ``_``-prefixed hooks; the base class does the validation,
the dry run and the bookkeeping, so that *nothing moves before an action has been validated*.
``check_robot`` runs the contract against any arm.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

UR_RTDE_MAX_TOOL_SPEED = 3.0
"""ur_rtde refuses tool speeds above 3.0 m/s (``rtde_control_interface.h``)."""
UR_RTDE_MAX_TOOL_ACCEL = 150.0
"""ur_rtde refuses tool accelerations above 150 m/s^2 (``rtde_control_interface.h``)."""

STATUSES = ("ok", "not_stopped", "off_table", "dry_run", "speed_mismatch")
"""Allowed ``SlideResult.status`` values."""


# ======================================================================================= errors
class IIDARobotError(Exception):
    """Base class of every error of ``iida_lite.robot``."""


class ActionOutOfBoundsError(IIDARobotError, ValueError):
    """An action's angle or velocity lies outside the limits (the message gives the interval)."""


class NonFiniteActionError(IIDARobotError, ValueError):
    """An action contains NaN or inf."""


class UnreachablePoseError(IIDARobotError, ValueError):
    """A planned slider pose lies outside the workspace, or the arm cannot reach it."""


class NotConnectedError(IIDARobotError):
    """A call that needs the arm was made before ``connect()`` (or after ``disconnect()``)."""


class RobotConnectionError(IIDARobotError):
    """Connecting failed; ``fix`` says what to try."""

    def __init__(self, message: str, fix: str = "") -> None:
        self.fix = fix
        super().__init__(f"{message} -- to fix: {fix}" if fix else message)


class RobotFaultError(IIDARobotError):
    """The arm is in a non-normal safety state (protective or emergency stop, violation, ...).

    The code never clears it: clear it on the teach pendant after checking the cell.
    """

    def __init__(self, message: str, safety_mode: Any = None) -> None:
        self.safety_mode = safety_mode
        super().__init__(f"{message} (safety mode {safety_mode!r}); the code never clears a "
                         "stop: check the cell, then clear it on the teach pendant")


class RobotSetupError(IIDARobotError):
    """The cell is not set up as the plan assumes (pendant speed slider, TCP offset, payload):
    refused before any motion; the message names the setting and how to fix it."""


class DetectionError(IIDARobotError):
    """The camera pipeline could not locate the markers or the object (never a guessed position)."""


class CalibrationError(IIDARobotError):
    """The pixel -> table calibration is missing, inconsistent or too inaccurate."""


# ======================================================================================= values
def _finite_float(name: str, value: Any) -> float:
    if isinstance(value, bool | np.bool_ | str | bytes) or (
            isinstance(value, np.ndarray) and value.ndim != 0):
        raise NonFiniteActionError(f"{name} must be a real number (not a bool, a string or an "
                                   f"array), got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise NonFiniteActionError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise NonFiniteActionError(f"{name} must be finite, got {out}; allowed: a finite number "
                                   "inside the limits")
    return out


@dataclass(frozen=True)
class SlideAction:
    """The learnable action: push ``angle`` (rad, table frame, measured from +x) and tool
    ``velocity`` (m/s). ``as_array()`` gives Slide Puck's action vector ``(2,)``."""

    angle: float
    velocity: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "angle", _finite_float("angle", self.angle))
        object.__setattr__(self, "velocity", _finite_float("velocity", self.velocity))

    def as_array(self) -> np.ndarray:
        """``(2,)`` float64 ``[angle, velocity]``."""
        return np.array([self.angle, self.velocity])

    @classmethod
    def coerce(cls, action: SlideAction | Sequence[float] | np.ndarray) -> SlideAction:
        """A ``SlideAction`` from itself or from a length-2 sequence ``(angle, velocity)``."""
        if isinstance(action, SlideAction):
            return action
        if isinstance(action, str | bytes):
            raise NonFiniteActionError(f"an action is (angle [rad], velocity [m/s]) numbers; "
                                       f"got the string {action!r}")
        arr = np.asarray(action, dtype=object)
        if arr.shape != (2,):
            raise ValueError(f"an action is (angle [rad], velocity [m/s]): shape (2,); got "
                             f"{action!r} of shape {arr.shape}")
        return cls(arr[0], arr[1])


@dataclass(frozen=True)
class SlideLimits:
    """Everything that bounds a slide (SI units, table frame).

    Attributes:
        angle_min, angle_max: allowed push angles, rad; an interval inside ``[-pi, pi]`` that
            never wraps (``angle_min < angle_max``).
        v_min: lowest allowed tool velocity, m/s.
        v_max_angles, v_max_values: the highest allowed velocity as a function of the angle,
            linear between the knots ``(v_max_angles[i], v_max_values[i])`` (constant beyond the
            outer knots); one knot = a constant bound.
        push_distance: slider travel of the push, m.
        accel: slider acceleration and deceleration of the push, m/s^2.
        clearance: distance (m) from the object's centre to the slider tip's centre at which
            the slider would touch the largest object (largest half-diagonal + tip radius).
        standoff: extra gap (m) behind ``clearance`` where the push starts.
        table_bounds: ``(x_min, x_max, y_min, y_max)`` m: where an object may rest; a slide
            ending outside is ``off_table``.
        workspace_bounds: ``(x_min, x_max, y_min, y_max)`` m: where the slider may go.
    """

    angle_min: float
    angle_max: float
    v_min: float
    v_max_angles: tuple[float, ...]
    v_max_values: tuple[float, ...]
    push_distance: float
    accel: float
    clearance: float
    standoff: float
    table_bounds: tuple[float, float, float, float]
    workspace_bounds: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        for name in ("v_max_angles", "v_max_values", "table_bounds", "workspace_bounds"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        self.check()

    def check(self) -> None:
        """Raise ``ValueError`` for inconsistent limits (called on construction)."""
        vals = [self.angle_min, self.angle_max, self.v_min, self.push_distance, self.accel,
                self.clearance, self.standoff, *self.v_max_angles, *self.v_max_values,
                *self.table_bounds, *self.workspace_bounds]
        if not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"SlideLimits must be finite: {self}")
        if not -math.pi <= self.angle_min < self.angle_max <= math.pi:
            raise ValueError(f"angle interval [{self.angle_min}, {self.angle_max}] rad must "
                             "satisfy -pi <= angle_min < angle_max <= pi (an interval that never "
                             "wraps)")
        if len(self.v_max_angles) != len(self.v_max_values) or not self.v_max_angles:
            raise ValueError("v_max_angles and v_max_values need the same number (>= 1) of knots")
        if np.any(np.diff(self.v_max_angles) <= 0):
            raise ValueError(f"v_max_angles must increase strictly, got {self.v_max_angles}")
        if not 0 < self.v_min <= min(self.v_max_values):
            raise ValueError(f"need 0 < v_min <= every v_max knot; got v_min={self.v_min}, "
                             f"v_max={self.v_max_values}")
        if max(self.v_max_values) > UR_RTDE_MAX_TOOL_SPEED:
            raise ValueError(f"v_max {max(self.v_max_values)} m/s exceeds the ur_rtde cap of "
                             f"{UR_RTDE_MAX_TOOL_SPEED} m/s")
        if not 0 < self.accel <= UR_RTDE_MAX_TOOL_ACCEL:
            raise ValueError(f"accel must lie in (0, {UR_RTDE_MAX_TOOL_ACCEL}] m/s^2, got "
                             f"{self.accel}")
        if self.push_distance <= 0 or self.clearance <= 0 or self.standoff < 0:
            raise ValueError("push_distance and clearance must be > 0 and standoff >= 0 m")
        peak = math.sqrt(self.accel * self.push_distance)
        if max(self.v_max_values) > peak + 1e-9:
            raise ValueError(f"v_max {max(self.v_max_values)} m/s is never reached over a push of "
                             f"{self.push_distance} m at {self.accel} m/s^2 (peak sqrt(a d) = "
                             f"{peak:.3f} m/s): lower v_max or lengthen the push")
        for name in ("table_bounds", "workspace_bounds"):
            x0, x1, y0, y1 = getattr(self, name)
            if not (x0 < x1 and y0 < y1):
                raise ValueError(f"{name} must be (x_min, x_max, y_min, y_max) with min < max")

    # ------------------------------------------------------------------ velocity bounds
    def v_max(self, angle: float | np.ndarray) -> float | np.ndarray:
        """Highest allowed velocity (m/s) at ``angle`` (rad): linear between the knots."""
        out = np.interp(angle, self.v_max_angles, self.v_max_values)
        return float(out) if np.ndim(out) == 0 else out

    def with_velocity_bounds(self, v_min: float, angles: Sequence[float],
                             v_max: Sequence[float]) -> SlideLimits:
        """These limits with per-object velocity bounds (``v_max`` linear over ``angles``)."""
        return dataclasses.replace(self, v_min=float(v_min), v_max_angles=tuple(angles),
                                   v_max_values=tuple(v_max))

    # ------------------------------------------------------------------ validation
    def validate(self, action: SlideAction | Sequence[float]) -> SlideAction:
        """Return the action if it is finite and inside the limits, else raise.

        Raises ``NonFiniteActionError`` (NaN/inf) or ``ActionOutOfBoundsError`` naming the value
        and the allowed interval (for the velocity: ``[v_min, v_max(angle)]``).
        """
        act = SlideAction.coerce(action)
        if not self.angle_min <= act.angle <= self.angle_max:
            raise ActionOutOfBoundsError(
                f"push angle {act.angle:.4f} rad is outside the allowed interval "
                f"[{self.angle_min:.4f}, {self.angle_max:.4f}] rad (it never wraps: map your "
                "angle into it, or widen the limits)")
        hi = self.v_max(act.angle)
        if not self.v_min <= act.velocity <= hi:
            raise ActionOutOfBoundsError(
                f"velocity {act.velocity:.4f} m/s is outside the allowed interval "
                f"[{self.v_min:.4f}, {hi:.4f}] m/s at angle {act.angle:.4f} rad (v_max is linear "
                "over the angle so that the object stays on the table)")
        return act

    def clip(self, action: SlideAction | Sequence[float]) -> SlideAction:
        """The action clipped into the limits (only on request), with a warning if it changed.
        Non-finite actions still raise ``NonFiniteActionError``."""
        act = SlideAction.coerce(action)
        angle = min(max(act.angle, self.angle_min), self.angle_max)
        vel = min(max(act.velocity, self.v_min), self.v_max(angle))
        out = SlideAction(angle, vel)
        if out != act:
            warnings.warn(f"action {act} clipped to {out} (limits: angle "
                          f"[{self.angle_min:.4f}, {self.angle_max:.4f}] rad, velocity "
                          f"[{self.v_min:.4f}, {self.v_max(angle):.4f}] m/s)", stacklevel=2)
        return out

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, 2)`` actions uniform inside the limits: angle ``U(angle_min, angle_max)``, then
        velocity ``U(v_min, v_max(angle))``."""
        angle = rng.uniform(self.angle_min, self.angle_max, size=int(n))
        vel = self.v_min + rng.random(int(n)) * (self.v_max(angle) - self.v_min)
        return np.stack([angle, vel], axis=-1)

    def in_table(self, xy: Sequence[float] | np.ndarray) -> bool:
        """Whether ``xy`` (m) lies inside ``table_bounds``."""
        return _inside(self.table_bounds, xy)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready field dict (for the log)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SlideLimits:
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


def _inside(bounds: Sequence[float], xy: Sequence[float] | np.ndarray) -> bool:
    x0, x1, y0, y1 = bounds
    x, y = float(xy[0]), float(xy[1])
    return x0 <= x <= x1 and y0 <= y <= y1


@dataclass(frozen=True)
class SlidePlan:
    """Where the slider goes, derived from the object's position and the action (table frame).

    Attributes:
        action: the validated action.
        object_xy: ``(2,)`` object position the plan was made for, m.
        direction: ``(2,)`` unit push direction ``(cos angle, sin angle)``.
        start_xy: ``(2,)`` slider tip at the start of the push:
            ``object - (clearance + standoff) direction``, m.
        end_xy: ``(2,)`` slider tip at the end: ``start + push_distance direction``, m.
        velocity, accel: commanded tool speed (m/s) and acceleration (m/s^2).
        peak_speed: speed the trapezoid actually reaches, ``min(v, sqrt(accel d))``, m/s.
        push_duration_s: duration of the push, ``d / v + v / accel``, s.
    """

    action: SlideAction
    object_xy: np.ndarray
    direction: np.ndarray
    start_xy: np.ndarray
    end_xy: np.ndarray
    velocity: float
    accel: float
    peak_speed: float
    push_duration_s: float

    def to_dict(self) -> dict[str, Any]:
        return {"angle": self.action.angle, "velocity": self.velocity, "accel": self.accel,
                "object_xy": self.object_xy.tolist(), "start_xy": self.start_xy.tolist(),
                "end_xy": self.end_xy.tolist(), "peak_speed": self.peak_speed,
                "push_duration_s": self.push_duration_s}


def make_plan(limits: SlideLimits, object_xy: Sequence[float] | np.ndarray,
              action: SlideAction | Sequence[float], clip: bool = False) -> SlidePlan:
    """Validate ``action`` (or clip it, on request) and derive the slider path for an object at
    ``object_xy`` (m). Pure: nothing moves.

    Raises ``NonFiniteActionError``, ``ActionOutOfBoundsError``, or ``UnreachablePoseError`` when
    the object lies outside ``table_bounds`` or the start or end of the push outside
    ``workspace_bounds``.
    """
    act = limits.clip(action) if clip else limits.validate(action)
    obj = np.asarray(object_xy, dtype=np.float64).reshape(-1)
    if obj.shape != (2,) or not np.all(np.isfinite(obj)):
        raise UnreachablePoseError(f"object position must be finite (x, y) in m, got {object_xy}")
    if not limits.in_table(obj):
        raise UnreachablePoseError(f"object at {obj.round(4).tolist()} m lies outside the table "
                                   f"bounds {limits.table_bounds} (x_min, x_max, y_min, y_max)")
    d = np.array([math.cos(act.angle), math.sin(act.angle)])
    start = obj - (limits.clearance + limits.standoff) * d
    end = start + limits.push_distance * d
    for name, p in (("start", start), ("end", end)):
        if not _inside(limits.workspace_bounds, p):
            raise UnreachablePoseError(
                f"push {name} {p.round(4).tolist()} m lies outside the workspace "
                f"{limits.workspace_bounds} (x_min, x_max, y_min, y_max); object at "
                f"{obj.round(4).tolist()}, angle {act.angle:.4f} rad: move the object inward or "
                "choose another angle")
    v = act.velocity
    peak = min(v, math.sqrt(limits.accel * limits.push_distance))
    return SlidePlan(act, obj, d, start, end, v, limits.accel, peak,
                     limits.push_distance / v + v / limits.accel)


@dataclass(frozen=True, eq=False)
class SlideResult:
    """Outcome of one slide.

    Attributes:
        action: the action executed (after clipping, if requested).
        start_xy, end_xy: ``(2,)`` object position before and after (detected), m.
        status: ``"ok"`` (at rest inside the table), ``"not_stopped"`` (still moving at the
            time cap), ``"off_table"`` (left ``table_bounds``), ``"speed_mismatch"`` (at rest,
            but the measured peak tool speed missed the planned one by more than the backend's
            tolerance: not the planned slide, so not data) or ``"dry_run"`` (nothing moved,
            ``end_xy = start_xy``).
        commanded_speed: the commanded tool speed, m/s.
        achieved_speed: peak tool speed measured (UR) or simulated, m/s (0 in a dry run).
        duration_s: time from the start of the push until the object was at rest, s.
        frames: ``(start, end)`` RGB uint8 ``(H, W, 3)`` frames, or ``None`` without a camera.
        meta: anything else (object, true position in simulation, plan, ...).
    """

    action: SlideAction
    start_xy: np.ndarray
    end_xy: np.ndarray
    status: str
    commanded_speed: float
    achieved_speed: float
    duration_s: float
    frames: tuple[np.ndarray, np.ndarray] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")


@dataclass(frozen=True)
class ObjectInfo:
    """One object to slide.

    Attributes:
        name: identifier, e.g. ``"green_cup"`` (``cloth_`` / ``foam_`` prefixes name the surface).
        split: ``"train"``, ``"val"`` or ``"test"``.
        surface: ``"table"``, ``"cloth"`` or ``"foam"``.
        height: height of the object's top (where the detected marker sits) above the table, m
            (for the camera's parallax correction).
        params: the true physical parameters (simulated arm only; empty on a real arm),
            e.g. ``iida_lite.robot.catalogue.PARAM_NAMES`` plus descriptive entries.
    """

    name: str
    split: str
    surface: str
    height: float
    params: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "split": self.split, "surface": self.surface,
                "height": self.height, "params": dict(self.params)}


# ======================================================================================= arm
class SliderRobot(abc.ABC):
    """Base class of every arm. Subclasses implement ``_connect``, ``_disconnect``, ``_home``,
    ``_observe``, ``_execute``, ``_stop`` and ``_reset_object``.

    The base class guarantees: ``connect``/``disconnect`` are idempotent; the context manager
    always stops and disconnects; every call that needs the arm raises ``NotConnectedError``
    before ``connect``; ``plan`` validates before anything moves; a dry run (``dry_run=True``
    or inside ``with robot.dry_run_mode():``) plans, validates and reports with zero motion.
    ``motion_count`` counts the motions that were started (``_execute`` calls).

    Attributes:
        name: backend name (``"sim"``, ``"ur"``, ...).
        limits: the current ``SlideLimits`` (per object, after ``set_limits``).
        dry_run: no motion at all when true.
    """

    name: str = "abstract"

    def __init__(self, limits: SlideLimits, dry_run: bool = False) -> None:
        self.limits = limits
        self.base_limits = limits
        self.dry_run = bool(dry_run)
        self.motion_count = 0
        self.object: ObjectInfo | None = None
        self._connected = False

    # ------------------------------------------------------------------ connection
    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        """Connect (a no-op when connected already)."""
        if not self._connected:
            self._connect()
            self._connected = True

    def disconnect(self) -> None:
        """Stop (best effort) and disconnect (a no-op when not connected)."""
        if self._connected:
            try:
                self._stop()
            finally:
                self._connected = False
                self._disconnect()

    def __enter__(self) -> SliderRobot:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self._connected:
                self._stop()
        finally:
            self.disconnect()

    def _require_connected(self, what: str) -> None:
        if not self._connected:
            raise NotConnectedError(f"{self.name}: {what} needs a connected arm; call connect() "
                                    "first or use `with robot:`")

    @contextmanager
    def dry_run_mode(self) -> Iterator[SliderRobot]:
        """Within the block, slides plan, validate and report without moving."""
        before = self.dry_run
        self.dry_run = True
        try:
            yield self
        finally:
            self.dry_run = before

    # ------------------------------------------------------------------ objects and limits
    def set_object(self, obj: ObjectInfo | str) -> None:
        """Make ``obj`` the object on the table (sim: loads its physics; real: records it).
        A name is looked up in the arm's catalogue (``object_named``)."""
        if isinstance(obj, str):
            obj = self.object_named(obj)
        if not isinstance(obj, ObjectInfo):
            raise TypeError(f"set_object takes an ObjectInfo or a catalogue name; got "
                            f"{type(obj).__name__}")
        self.object = obj
        self.limits = self.base_limits
        self._set_object(obj)

    def object_named(self, name: str) -> ObjectInfo:
        """The catalogue object called ``name``; ``ValueError`` names the allowed ones. The
        base class has no catalogue (a backend with one overrides this)."""
        raise ValueError(f"{type(self).__name__} has no object catalogue: pass an ObjectInfo, "
                         f"not the name {name!r}")

    def default_object(self) -> ObjectInfo | None:
        """An object ``check_robot`` may slide when it is given none (None: the arm needs
        none, or has no catalogue)."""
        return None

    def _set_object(self, obj: ObjectInfo) -> None:  # noqa: B027 - optional hook
        """Backend hook of ``set_object``."""

    def set_limits(self, limits: SlideLimits) -> None:
        """Use ``limits`` (e.g. per-object velocity bounds) for the following slides."""
        self.limits = limits

    # ------------------------------------------------------------------ the interface
    def home(self) -> None:
        """Move to the safe pose above the table (no motion in a dry run)."""
        self._require_connected("home()")
        if not self.dry_run:
            self._home()

    def observe_object(self) -> np.ndarray:
        """The object's ``(x, y)`` on the table, m, shape ``(2,)``, from the camera.

        Raises ``DetectionError`` when the object (or the markers) cannot be found."""
        self._require_connected("observe_object()")
        return np.asarray(self._observe()[0], dtype=np.float64)

    def plan(self, action: SlideAction | Sequence[float],
             object_xy: Sequence[float] | None = None, clip: bool = False) -> SlidePlan:
        """Validate ``action`` and plan the slide for the object at ``object_xy`` (observed when
        ``None``). Raises before anything moves (see ``make_plan``)."""
        act = SlideAction.coerce(action)  # non-finite input raises before any observation
        if object_xy is None:
            object_xy = self.observe_object()
        plan = make_plan(self.limits, object_xy, act, clip=clip)
        self._check_reachable(plan)
        return plan

    def _check_reachable(self, plan: SlidePlan) -> None:  # noqa: B027 - optional hook
        """Backend hook: raise ``UnreachablePoseError`` if the arm cannot follow ``plan``."""

    def slide(self, action: SlideAction | Sequence[float], clip: bool = False) -> SlideResult:
        """Observe the start, plan (validating), push, wait until the object rests, observe the
        end. In a dry run: observe, plan and return status ``"dry_run"`` with zero motion."""
        self._require_connected("slide()")
        act = SlideAction.coerce(action)
        start_xy, start_frame = self._observe()
        plan = self.plan(act, object_xy=start_xy, clip=clip)
        if self.dry_run:
            frames = None if start_frame is None else (start_frame, start_frame)
            return SlideResult(plan.action, np.asarray(start_xy, float),
                               np.asarray(start_xy, float), "dry_run", plan.velocity, 0.0, 0.0,
                               frames, {"plan": plan.to_dict()})
        self.motion_count += 1
        out = self._execute(plan)
        status = out.get("status", "ok")
        meta = {"plan": plan.to_dict(), **out.get("meta", {})}
        try:
            end_xy, end_frame = self._observe()
        except DetectionError as exc:  # lost: it left the camera's view of the table
            end_xy, end_frame = np.full(2, np.nan), None
            status = "off_table"
            meta["detection_error"] = str(exc)
        if status == "ok" and not self.limits.in_table(end_xy):
            status = "off_table"
        frames = None if start_frame is None else (start_frame, end_frame)
        return SlideResult(plan.action, np.asarray(start_xy, float), np.asarray(end_xy, float),
                           status, plan.velocity, float(out["achieved_speed"]),
                           float(out["duration_s"]), frames, meta)

    def stop(self) -> None:
        """Best-effort stop of any motion (safe when idle or disconnected)."""
        if self._connected:
            self._stop()

    def reset_object(self, xy: Sequence[float] | None = None) -> None:
        """Put the object back at ``xy`` (m; a backend-chosen start when ``None``).
        Sim: places it; real: asks the operator through a callback."""
        self._require_connected("reset_object()")
        if xy is not None:
            xy = np.asarray(xy, dtype=np.float64).reshape(2)
            if not np.all(np.isfinite(xy)) or not self.limits.in_table(xy):
                raise UnreachablePoseError(f"reset position {xy} m lies outside the table "
                                           f"bounds {self.limits.table_bounds}")
        self._reset_object(xy)

    def probe(self, start_xy: Sequence[float], actions: np.ndarray) -> np.ndarray:
        """End positions ``(n, 2)`` of ``actions (n, 2)`` each slid from ``start_xy``: for
        measuring feasible velocities. The base class slides one at a time (resetting the
        object before each); simulated arms override it with one batched simulation.
        Rows that fail (off the table) are NaN."""
        self._require_connected("probe()")
        out = np.full((len(actions), 2), np.nan)
        for i, a in enumerate(np.asarray(actions, dtype=np.float64)):
            self.reset_object(start_xy)
            res = self.slide(SlideAction(*a))
            if res.status == "ok":
                out[i] = res.end_xy
        return out

    # ------------------------------------------------------------------ backend hooks
    @abc.abstractmethod
    def _connect(self) -> None: ...

    @abc.abstractmethod
    def _disconnect(self) -> None: ...

    @abc.abstractmethod
    def _home(self) -> None: ...

    @abc.abstractmethod
    def _observe(self) -> tuple[np.ndarray, np.ndarray | None]:
        """``((2,) object xy in m, frame or None)``; raise ``DetectionError`` on failure."""

    @abc.abstractmethod
    def _execute(self, plan: SlidePlan) -> dict[str, Any]:
        """Run a validated plan; return ``{"achieved_speed", "duration_s", "status"?, "meta"?}``."""

    @abc.abstractmethod
    def _stop(self) -> None: ...

    @abc.abstractmethod
    def _reset_object(self, xy: np.ndarray | None) -> None: ...

    # ------------------------------------------------------------------ description
    def describe(self) -> dict[str, Any]:
        """JSON-ready description for the log header."""
        d: dict[str, Any] = {"backend": self.name, "dry_run": self.dry_run,
                             "limits": self.base_limits.to_dict()}
        cal = getattr(self, "calibration", None)
        if cal is not None and hasattr(cal, "to_dict"):
            d["calibration"] = {k: v for k, v in cal.to_dict().items() if k != "layout"}
        return d


# ======================================================================================= factory


# ======================================================================================= contract
def check_robot(robot: SliderRobot, obj: ObjectInfo | None = None,
                say: Callable[[str], None] | None = None) -> list[str]:
    """Run the contract against a (not yet connected) arm; return the names of passed checks.

    An arm that needs an object (the simulated one) gets its ``default_object()`` when ``obj``
    is None, and ``say`` names it.

    Checks: ``NotConnectedError`` before ``connect``; idempotent ``connect``/``disconnect``;
    non-finite, out-of-bounds and unreachable actions refused with zero motion; a dry run with
    zero motion; one real slide whose result lies inside ``table_bounds`` (status ``ok``); a
    safe ``stop()`` when idle; ``NotConnectedError`` after ``disconnect``. Raises
    ``AssertionError`` naming the first failed check. The arm is left disconnected.
    """
    passed: list[str] = []

    def ok(name: str) -> None:
        passed.append(name)
        if say:
            say(f"ok: {name}")

    def expect(exc: type[BaseException], fn: Callable[[], Any], name: str) -> None:
        before = robot.motion_count
        try:
            fn()
        except exc:
            pass
        except Exception as other:  # noqa: BLE001 - report what was raised instead
            raise AssertionError(f"{name}: expected {exc.__name__}, got "
                                 f"{type(other).__name__}: {other}") from other
        else:
            raise AssertionError(f"{name}: expected {exc.__name__}, nothing was raised")
        if robot.motion_count != before:
            raise AssertionError(f"{name}: the arm moved before refusing")
        ok(name)

    if robot.is_connected:
        raise AssertionError("check_robot needs an arm that is not connected yet")
    if obj is None and robot.object is None:
        obj = robot.default_object()
        if obj is not None and say:
            say(f"no object given: sliding the catalogue's {obj.name!r}")
    lim = robot.limits
    good = SlideAction(0.5 * (lim.angle_min + lim.angle_max), lim.v_min)
    expect(NotConnectedError, robot.observe_object, "observe before connect")
    expect(NotConnectedError, lambda: robot.slide(good), "slide before connect")
    robot.connect()
    robot.connect()
    if not robot.is_connected:
        raise AssertionError("connect() did not connect")
    ok("idempotent connect")
    try:
        if obj is not None:
            robot.set_object(obj)
        lim = robot.limits
        good = SlideAction(0.5 * (lim.angle_min + lim.angle_max), lim.v_min)
        robot.home()
        expect(NonFiniteActionError, lambda: robot.slide((float("nan"), lim.v_min)),
               "non-finite angle refused")
        expect(NonFiniteActionError, lambda: robot.slide((good.angle, float("inf"))),
               "non-finite velocity refused")
        expect(ActionOutOfBoundsError, lambda: robot.slide((lim.angle_max + 0.1, lim.v_min)),
               "angle out of bounds refused")
        expect(ActionOutOfBoundsError,
               lambda: robot.slide((good.angle, lim.v_max(good.angle) * 1.5 + 0.1)),
               "velocity out of bounds refused")
        far = (lim.table_bounds[1] + 10.0, lim.table_bounds[3] + 10.0)
        expect(UnreachablePoseError, lambda: robot.plan(good, object_xy=far),
               "unreachable pose refused")
        before = robot.motion_count
        with robot.dry_run_mode():
            dry = robot.slide(good)
        if robot.motion_count != before or dry.status != "dry_run":
            raise AssertionError(f"dry run moved or reported {dry.status!r}")
        ok("dry run makes zero motion")
        res = robot.slide(good)
        if res.status != "ok" or not lim.in_table(res.end_xy) or not lim.in_table(res.start_xy):
            raise AssertionError(f"slide of {good} gave status {res.status!r}, start "
                                 f"{res.start_xy}, end {res.end_xy}: not inside the table "
                                 f"{lim.table_bounds}")
        if robot.motion_count != before + 1:
            raise AssertionError("a slide must count exactly one motion")
        ok("slide result inside the table")
        robot.stop()
        robot.stop()
        ok("stop when idle is safe")
    finally:
        robot.disconnect()
    robot.disconnect()
    ok("idempotent disconnect")
    expect(NotConnectedError, robot.observe_object, "observe after disconnect")
    return passed
