"""The UR backend over hand-written fake ur_rtde modules (no hardware, no network)."""

import inspect
import math
import re

import numpy as np
import pytest

from iida_lite.robot.contract import (
    ActionOutOfBoundsError,
    DetectionError,
    IIDARobotError,
    NonFiniteActionError,
    ObjectInfo,
    RobotConnectionError,
    RobotFaultError,
    UnreachablePoseError,
    check_robot,
)
from tests.robot_fakes import CLEARING_CALLS, FakeWorld, fake_ur_robot, install_fake_ur

FLAT = ObjectInfo("flat_puck", "test", "table", 0.0)  # height 0: the drawn camera is ideal
UP = (math.pi / 2, 0.3)


@pytest.fixture
def world(monkeypatch):
    return install_fake_ur(monkeypatch, FakeWorld())


def test_check_robot_passes_on_the_ur_backend_over_fakes(world):
    robot = fake_ur_robot(world)
    passed = check_robot(robot, FLAT)
    assert "slide result inside the table" in passed
    assert not any(n in CLEARING_CALLS for n in world.names())


def test_slide_calls_in_order_with_the_commanded_push(world):
    with fake_ur_robot(world) as robot:
        robot.set_object(FLAT)
        res = robot.slide(UP)
    moves = [c for c in world.calls if c[0] == "moveL"]
    assert len(moves) == 4  # approach, down to the start, push, retract
    approach, start, push, retract = moves
    assert approach[1][0][2] == pytest.approx(0.12) and start[1][0][2] == pytest.approx(0.02)
    assert push[1][0][2] == pytest.approx(0.02) and retract[1][0][2] == pytest.approx(0.12)
    assert retract[1][0][:2] == pytest.approx(push[1][0][:2])
    assert push[1][1:] == (pytest.approx(0.3), pytest.approx(10.0), True)  # speed, accel, async
    names = world.names()
    first_move = names.index("moveL")
    for check in ("isProtectiveStopped", "isEmergencyStopped", "getSafetyMode",
                  "isPoseWithinSafetyLimits", "getInverseKinematicsHasSolution"):
        assert check in names[:first_move], f"{check} must come before the first motion"
    push_i = [i for i, c in enumerate(world.calls) if c[0] == "moveL" and c[1][3] is True][0]
    assert "isProtectiveStopped" in names[push_i + 1:]  # checked again after the push
    assert res.status == "ok" and res.commanded_speed == 0.3
    assert res.achieved_speed == pytest.approx(0.97 * 0.3)  # measured, logged beside commanded
    assert res.end_xy[1] > res.start_xy[1] + 0.1


def test_dry_run_creates_no_control_interface_and_moves_nothing(world):
    with fake_ur_robot(world, dry_run=True) as robot:
        robot.set_object(FLAT)
        robot.home()
        res = robot.slide(UP)
    assert res.status == "dry_run" and robot.motion_count == 0
    assert "RTDEControlInterface" not in world.names() and world.motion_calls() == []


@pytest.mark.parametrize("bad, exc", [((float("nan"), 0.3), NonFiniteActionError),
                                      ((0.1, 0.3), ActionOutOfBoundsError),
                                      ((1.5, 2.0), ActionOutOfBoundsError)])
def test_bad_actions_raise_before_the_first_motion_call(world, bad, exc):
    with fake_ur_robot(world) as robot:
        with pytest.raises(exc):
            robot.slide(bad)
        assert world.motion_calls() == []


@pytest.mark.parametrize("flag", ["ik_ok", "safety_ok"])
def test_unreachable_poses_raise_before_the_first_motion_call(world, flag):
    setattr(world, flag, False)
    with fake_ur_robot(world) as robot:
        with pytest.raises(UnreachablePoseError):
            robot.slide(UP)
        assert "moveL" not in world.names()


def test_ctrl_c_during_the_push_stops_and_reraises(world):
    world.interrupt_on_poll = 2
    robot = fake_ur_robot(world)
    with pytest.raises(KeyboardInterrupt), robot:
        robot.slide(UP)
    names = world.names()
    push_i = [i for i, c in enumerate(world.calls) if c[0] == "moveL" and c[1][3] is True][0]
    assert "stopL" in names[push_i:]
    assert names[-3:] == ["stopScript", "control.disconnect", "receive.disconnect"]
    assert not robot.is_connected


def test_protective_stop_raises_and_is_never_cleared(world):
    world.fault_on_push = True
    with fake_ur_robot(world) as robot:
        with pytest.raises(RobotFaultError) as info:
            robot.slide(UP)
        assert info.value.safety_mode == 3
        assert "retract" not in str(info.value)
        moves_after_fault = len([n for n in world.names() if n == "moveL"])
        with pytest.raises(RobotFaultError):  # still stopped: refused before any motion
            robot.slide(UP)
        assert len([n for n in world.names() if n == "moveL"]) == moves_after_fault
    assert world.protective and not any(n in CLEARING_CALLS for n in world.names())


def test_push_timeout_stops_the_arm(world):
    world.hang = True
    with fake_ur_robot(world) as robot:
        with pytest.raises(RobotFaultError, match="did not finish"):
            robot.slide(UP)
    assert "stopL" in world.names()


def test_connect_retries_then_maps_the_error_to_the_fix(world):
    msg = "Error: Could not connect to: 192.168.1.10 at 30004, verify the IP"
    world.ctor_errors["receive"] = [msg] * 3
    robot = fake_ur_robot(world)
    with pytest.raises(RobotConnectionError, match="network cable") as info:
        robot.connect()
    assert "IP address" in info.value.fix
    assert world.names().count("RTDEReceiveInterface") == 3 and not robot.is_connected


def test_connect_succeeds_after_transient_failures(world):
    world.ctor_errors["control"] = ["ur_rtde: Failed to start control script, before timeout "
                                    "of 5 seconds"] * 2
    with fake_ur_robot(world) as robot:
        assert robot.is_connected
    assert world.names().count("RTDEControlInterface") == 3


def test_remote_control_error_names_its_fix(world):
    world.ctor_errors["control"] = ["ur_rtde: Please enable remote control on the robot!"] * 3
    with pytest.raises(RobotConnectionError, match="Remote Control"):
        fake_ur_robot(world).connect()


def test_a_fault_present_at_connect_refuses_to_connect(world):
    world.estop, world.safety_mode = True, 7
    with pytest.raises(RobotFaultError, match="emergency"):
        fake_ur_robot(world).connect()
    assert world.motion_calls() == []


def test_first_motion_needs_the_operators_confirmation(world):
    robot = fake_ur_robot(world, confirm=lambda q: False)
    with robot:
        with pytest.raises(IIDARobotError, match="did not confirm"):
            robot.slide(UP)
    assert "moveL" not in world.names()


def test_lost_object_raises_detection_error_not_a_position(world):
    with fake_ur_robot(world) as robot:
        world.object_hidden = True
        with pytest.raises(DetectionError):
            robot.observe_object()
        world.object_hidden = False
        robot.reset_object((0.0, -0.2))
        assert np.allclose(robot.observe_object(), [0.0, -0.2], atol=0.005)


def test_tall_object_without_camera_position_is_a_calibration_error(world):
    from iida_lite.robot.contract import CalibrationError

    with fake_ur_robot(world) as robot:
        robot.set_object(ObjectInfo("green_cup", "test", "table", 0.1))
        with pytest.raises(CalibrationError, match="camera position"):
            robot.slide(UP)
    assert "moveL" not in world.names()  # only the exit's stopL


def test_the_backend_only_makes_calls_the_real_ur_rtde_has():
    """Where ur-rtde is installed (``pip install iida-lite[ur]``): every method the backend
    calls on an interface exists on the real class (the fakes could hide a misspelt name)."""
    control = pytest.importorskip("rtde_control")
    receive = pytest.importorskip("rtde_receive")
    import iida_lite.robot.ur as ur

    src = inspect.getsource(ur)
    for cls, handle in ((control.RTDEControlInterface, r"(?:self\.rtde_c|\bc)"),
                        (receive.RTDEReceiveInterface, r"(?:self\.rtde_r|\br)")):
        used = set(re.findall(handle + r"\.(\w+)\(", src))
        assert len(used) >= 5, f"too few calls of {cls.__name__} found: {used}"
        missing = sorted(n for n in used if not hasattr(cls, n))
        assert not missing, f"{cls.__name__} has no {missing}"


def test_real_ur_rtde_refused_connection_becomes_the_fix():
    pytest.importorskip("rtde_receive")
    from iida_lite.robot.ur import URConfig, URSliderRobot

    robot = URSliderRobot(URConfig(host="127.0.0.1", retry_wait_s=0.0), dry_run=True)
    with pytest.raises(RobotConnectionError, match="IP address") as info:
        robot.connect()
    assert "Could not connect" in str(info.value) and not robot.is_connected
