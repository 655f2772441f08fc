"""Hand-written stateful fakes of ur_rtde's ``rtde_control`` and ``rtde_receive`` for the robot
tests, behaving as ur-rtde 1.6.5 does: every call is recorded, the TCP pose follows ``moveL``; an
asynchronous ``moveL`` first spends ``start_delay_s`` (simulated time) *not started* --
``getAsyncOperationProgressEx().isAsyncOperationRunning()`` False, the deprecated
``getAsyncOperationProgress()`` negative, as after the end -- then runs for ``async_polls``
polls with progress counted from 0. Faults can be injected: constructor errors, a protective
stop mid-push (the controller aborts the move), one after the push, a Ctrl-C while polling, a
push that never finishes, failing safety-limit or IK checks, the pendant's speed slider, another
TCP offset or payload, a disconnected receive interface. Constructor defaults are the real ones
(``tests/test_robot_ur.py`` compares every signature with the real wheel where it is
installed). A drawn top-view camera shows the object where the fake world has put it.

Install with ``install_fake_ur(monkeypatch)``, which puts the fake modules into ``sys.modules``.
"""

from __future__ import annotations

import sys
import types
from dataclasses import dataclass, field

import numpy as np

from iida_lite.robot import vision

MOTION_CALLS = ("moveL", "moveJ", "speedL", "servoL", "stopL", "speedStop", "servoStop")
"""Calls that move (or stop) the arm."""
CONTROL_NEVER = ("reconnect", "reuploadScript", "triggerProtectiveStop", "setTcp", "setPayload")
"""``RTDEControlInterface`` calls the code must never make by itself: it does not reconnect,
re-upload the control script, stop the arm on purpose through the safety system, or change the
tool settings the operator set on the pendant (it refuses to start instead)."""
DASHBOARD_ONLY = ("unlockProtectiveStop", "closeSafetyPopup", "powerOn", "brakeRelease")
"""``dashboard_client.DashboardClient`` calls (not on the RTDE interfaces): the backend never
imports the dashboard, so a fault is always cleared by the operator on the pendant."""
CLEARING_CALLS = CONTROL_NEVER + DASHBOARD_ONLY
"""Every call the code must never make by itself."""


@dataclass
class FakeWorld:
    """The state shared by the fake interfaces, the fake camera and the test."""

    calls: list[tuple[str, tuple]] = field(default_factory=list)
    pose: list[float] = field(default_factory=lambda: [0.0, 0.3, 0.4, np.pi, 0.0, 0.0])
    object_xy: np.ndarray = field(default_factory=lambda: np.array([0.0, -0.2]))
    table_offset: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.8, 0.0]))
    protective: bool = False
    estop: bool = False
    safety_mode: int = 1
    ctor_errors: dict[str, list[str]] = field(default_factory=lambda: {"control": [],
                                                                        "receive": []})
    safety_ok: bool = True
    ik_ok: bool = True
    async_polls: int = 5
    start_delay_s: float = 0.0
    fault_on_push: bool = False
    fault_mid_push: bool = False
    speed_fraction: float = 1.0
    tcp: list[float] = field(default_factory=lambda: [0.0] * 6)
    payload: float = 0.0
    receive_connected: bool = True
    robot_mode: int = 7
    track: float = 0.97
    clock: object = None
    operations: int = 0
    interrupt_on_poll: int | None = None
    hang: bool = False
    object_hidden: bool = False
    _async: dict | None = None
    _polls: int = 0

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def motion_calls(self) -> list[str]:
        return [n for n in self.names() if n in MOTION_CALLS]

    def now(self) -> float:
        return 0.0 if self.clock is None else float(self.clock())

    def _async_running(self) -> bool:
        """Advance the asynchronous move by one poll; whether it is running now."""
        a = self._async
        if a is None:
            return False
        if not a["started"]:
            if self.now() - a["t0"] < self.start_delay_s:
                return False
            a["started"] = True
        if self.hang:
            return True
        if self.fault_mid_push and a["left"] <= self.async_polls // 2:
            self.protective, self.safety_mode, self.robot_mode = True, 3, 7
            self._async = None  # the controller aborts the move
            return False
        a["left"] -= 1
        if a["left"] <= 0:
            self._finish_push()
            return False
        return True

    def _finish_push(self) -> None:
        start, target, speed = self._async["start"], self._async["target"], self._async["speed"]
        self.pose = list(target)
        d = np.asarray(target[:2]) - np.asarray(start[:2])
        d /= np.linalg.norm(d)
        self.object_xy = self.object_xy + d * (0.05 + 0.3 * speed)  # a crude slide
        self._async = None
        if self.fault_on_push:
            self.protective, self.safety_mode = True, 3


def make_modules(world: FakeWorld) -> tuple[types.ModuleType, types.ModuleType]:
    """Fake ``rtde_control`` and ``rtde_receive`` modules bound to ``world``."""

    def rec(name: str, *args: object) -> None:
        world.calls.append((name, args))

    class AsyncOperationStatus:
        """As ur_rtde's: every field is a method."""

        def __init__(self, running: bool, progress: int, operation: int) -> None:
            self._running, self._progress, self._operation = running, progress, operation

        def isAsyncOperationRunning(self):
            return self._running

        def progress(self):
            return self._progress

        def operationId(self):
            return self._operation

        def changeCount(self):
            return 0

        def value(self):
            return self._progress

        def equals(self, other):
            return (self._running, self._progress, self._operation) == (
                other._running, other._progress, other._operation)

    class RTDEControlInterface:
        def __init__(self, hostname, frequency=-1.0, flags=1, ur_cap_port=50002,
                     rt_priority=0):
            rec("RTDEControlInterface", hostname)
            if world.ctor_errors["control"]:
                raise RuntimeError(world.ctor_errors["control"].pop(0))
            self._connected = True

        def moveL(self, pose, speed=0.25, acceleration=1.2, asynchronous=False):
            rec("moveL", list(pose), speed, acceleration, asynchronous)
            if world.protective or world.estop:
                return False
            if asynchronous:
                world.operations += 1
                world._async = {"start": list(world.pose), "target": list(pose), "speed": speed,
                                "left": world.async_polls, "started": False, "t0": world.now()}
            else:
                world.pose = list(pose)
            return True

        def stopL(self, a=10.0, asynchronous=False):
            rec("stopL", a)
            world._async = None

        def getAsyncOperationProgress(self):
            """Deprecated in ur_rtde: negative before the move starts *and* after it ends."""
            rec("getAsyncOperationProgress")
            if not world._async_running():
                return -1
            return world.async_polls - world._async["left"] - 1 if not world.hang else 0

        def getAsyncOperationProgressEx(self):
            rec("getAsyncOperationProgressEx")
            running = world._async_running()
            done = 0 if world._async is None else world.async_polls - world._async["left"] - 1
            started = world._async is None or world._async["started"]
            # the operation id changes once the controller has started the move (ur_rtde)
            return AsyncOperationStatus(running, max(done, 0) if running else -1,
                                        world.operations if started else world.operations - 1)

        def getTCPOffset(self):
            rec("getTCPOffset")
            return list(world.tcp)

        def reuploadScript(self):
            rec("reuploadScript")
            return True

        def isProgramRunning(self):
            return self._connected

        def isPoseWithinSafetyLimits(self, arg0):
            pose = arg0
            rec("isPoseWithinSafetyLimits", list(pose))
            return world.safety_ok

        def getInverseKinematicsHasSolution(self, x, qnear=(), max_position_error=1e-10,
                                            max_orientation_error=1e-10):
            pose = x
            rec("getInverseKinematicsHasSolution", list(pose))
            return world.ik_ok

        def isConnected(self):
            rec("isConnected")
            return self._connected

        def isSteady(self):
            return world._async is None

        def stopScript(self):
            rec("stopScript")

        def disconnect(self):
            rec("control.disconnect")
            self._connected = False

    class RTDEReceiveInterface:
        def __init__(self, hostname, frequency=-1.0, variables=(), verbose=False,
                     use_upper_range_registers=False, rt_priority=0):
            rec("RTDEReceiveInterface", hostname)
            if world.ctor_errors["receive"]:
                raise RuntimeError(world.ctor_errors["receive"].pop(0))

        def getActualTCPPose(self):
            rec("getActualTCPPose")
            return list(world.pose)

        def getActualTCPSpeed(self):
            rec("getActualTCPSpeed")
            world._polls += 1
            if world.interrupt_on_poll is not None and world._polls >= world.interrupt_on_poll:
                world.interrupt_on_poll = None
                raise KeyboardInterrupt
            running = world._async is not None and world._async["started"]
            v = world.track * world._async["speed"] if running else 0.0
            return [v, 0.0, 0.0, 0.0, 0.0, 0.0]

        def getTargetSpeedFraction(self):
            rec("getTargetSpeedFraction")
            return world.speed_fraction

        def getPayload(self):
            rec("getPayload")
            return world.payload

        def isConnected(self):
            rec("receive.isConnected")
            return world.receive_connected

        def isProtectiveStopped(self):
            rec("isProtectiveStopped")
            return world.protective

        def isEmergencyStopped(self):
            rec("isEmergencyStopped")
            return world.estop

        def getSafetyMode(self):
            rec("getSafetyMode")
            return world.safety_mode

        def getRobotMode(self):
            rec("getRobotMode")
            return world.robot_mode

        def disconnect(self):
            rec("receive.disconnect")

    control = types.ModuleType("rtde_control")
    control.RTDEControlInterface = RTDEControlInterface
    control.AsyncOperationStatus = AsyncOperationStatus
    receive = types.ModuleType("rtde_receive")
    receive.RTDEReceiveInterface = RTDEReceiveInterface
    return control, receive


class FakeTableCamera:
    """Draws the fake world from above (``vision.synthetic_frame``)."""

    def __init__(self, world: FakeWorld, layout: vision.MarkerLayout | None = None) -> None:
        self.world = world
        self.layout = layout or vision.task_layout()
        self.closed = False

    def grab(self) -> np.ndarray:
        xy = None if self.world.object_hidden else self.world.object_xy
        return vision.synthetic_frame(self.layout, xy)

    def close(self) -> None:
        self.closed = True


class FakeClock:
    """``clock()`` and ``sleep(dt)`` of simulated time."""

    def __init__(self) -> None:
        self.t = 0.0

    def clock(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += float(dt)


def install_fake_ur(monkeypatch, world: FakeWorld | None = None) -> FakeWorld:
    """Put fake ``rtde_control`` / ``rtde_receive`` into ``sys.modules``; return the world."""
    world = world or FakeWorld()
    control, receive = make_modules(world)
    monkeypatch.setitem(sys.modules, "rtde_control", control)
    monkeypatch.setitem(sys.modules, "rtde_receive", receive)
    return world


def fake_ur_robot(world: FakeWorld, dry_run: bool = False, **kw):
    """A ``URSliderRobot`` on the fakes: drawn camera, simulated clock, no prompts."""
    from iida_lite.robot.ur import URSliderRobot

    clock = FakeClock()
    world.clock = clock.clock
    kw.setdefault("confirm", None)
    kw.setdefault("operator", lambda xy, obj: setattr(
        world, "object_xy", np.array([0.0, -0.2]) if xy is None else np.asarray(xy, float)))
    return URSliderRobot(camera=FakeTableCamera(world), dry_run=dry_run, sleep=clock.sleep,
                         clock=clock.clock, **kw)
