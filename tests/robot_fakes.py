"""Hand-written stateful fakes of ur_rtde's ``rtde_control`` and ``rtde_receive`` for the robot
tests: every call is recorded, the TCP pose follows ``moveL``, an asynchronous ``moveL`` runs for
a few polls, and faults can be injected (constructor errors, protective stop during the push, a
Ctrl-C while polling, a push that never finishes, failing safety-limit or IK checks). A drawn
top-view camera shows the object where the fake world has put it.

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
CLEARING_CALLS = ("unlockProtectiveStop", "closeSafetyPopup", "reconnect", "powerOn",
                  "brakeRelease", "triggerProtectiveStop")
"""Calls the code must never make by itself."""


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
    fault_on_push: bool = False
    interrupt_on_poll: int | None = None
    hang: bool = False
    object_hidden: bool = False
    _async: dict | None = None
    _polls: int = 0

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def motion_calls(self) -> list[str]:
        return [n for n in self.names() if n in MOTION_CALLS]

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

    class RTDEControlInterface:
        def __init__(self, hostname, frequency=-1.0, flags=0, ur_cap_port=50002,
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
                world._async = {"start": list(world.pose), "target": list(pose), "speed": speed,
                                "left": world.async_polls}
            else:
                world.pose = list(pose)
            return True

        def stopL(self, a=10.0, asynchronous=False):
            rec("stopL", a)
            world._async = None

        def getAsyncOperationProgress(self):
            rec("getAsyncOperationProgress")
            if world._async is None:
                return -1
            if world.hang:
                return 0
            world._async["left"] -= 1
            if world._async["left"] <= 0:
                world._finish_push()
                return -1
            return world.async_polls - world._async["left"]

        def isPoseWithinSafetyLimits(self, pose):
            rec("isPoseWithinSafetyLimits", list(pose))
            return world.safety_ok

        def getInverseKinematicsHasSolution(self, pose, qnear=()):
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
        def __init__(self, hostname, frequency=-1.0, variables=(), *args):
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
            v = 0.0 if world._async is None else 0.97 * world._async["speed"]
            return [v, 0.0, 0.0, 0.0, 0.0, 0.0]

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
            return 7

        def disconnect(self):
            rec("receive.disconnect")

    control = types.ModuleType("rtde_control")
    control.RTDEControlInterface = RTDEControlInterface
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
    kw.setdefault("confirm", None)
    kw.setdefault("operator", lambda xy, obj: setattr(
        world, "object_xy", np.array([0.0, -0.2]) if xy is None else np.asarray(xy, float)))
    return URSliderRobot(camera=FakeTableCamera(world), dry_run=dry_run, sleep=clock.sleep,
                         clock=clock.clock, **kw)
