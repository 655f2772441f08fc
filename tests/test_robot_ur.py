"""The UR backend over hand-written fake ur_rtde modules (no hardware, no network)."""

import ast
import inspect
import math
import os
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
from tests.robot_fakes import (
    CLEARING_CALLS,
    DASHBOARD_ONLY,
    FakeWorld,
    fake_ur_robot,
    install_fake_ur,
)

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


def _real_ur_rtde():
    """The real ur_rtde modules; under ``CI=true`` (``.ci/run`` installs ur-rtde) a missing
    wheel is a failure, not a skip."""
    try:
        import rtde_control
        import rtde_receive
    except ImportError:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("ur-rtde is not installed, though .ci/run installs it")
        pytest.skip("ur-rtde is not installed (pip install 'iida-lite[ur]')")
    return rtde_control, rtde_receive


PYBIND_SIG = re.compile(r"^(?:\d+\. )?(\w+)\((.*)\)(?: -> .*)?$")


def pybind_signatures(method) -> list[list[tuple[str, str | None]]]:
    """Every overload of a pybind11 method as ``[(parameter, default or None), ...]`` (without
    ``self``), read from the signature lines of its docstring."""
    out = []
    for line in (method.__doc__ or "").splitlines():
        m = PYBIND_SIG.match(line.strip())
        if not m or m.group(1) != method.__name__ or "*args" in m.group(2):
            continue
        params, depth, cur = [], 0, ""
        for ch in m.group(2) + ",":
            if ch in "[(<":
                depth += 1
            elif ch in "])>":
                depth -= 1
            if ch == "," and depth == 0:
                params.append(cur.strip())
                cur = ""
            else:
                cur += ch
        sig = []
        for part in params:
            if not part or part.startswith("self"):
                continue
            name, _, rest = part.partition(":")
            default = rest.partition("=")[2].strip() or None
            sig.append((name.strip(), default))
        out.append(sig)
    return out


def _same_default(real: str | None, fake: object) -> bool:
    if real is None:
        return fake is inspect.Parameter.empty
    if fake is inspect.Parameter.empty:
        return False
    enum = re.fullmatch(r"<[\w.]+: (-?\d+)>", real)  # <Flags.FLAG_UPLOAD_SCRIPT: 1>
    value = int(enum.group(1)) if enum else ast.literal_eval(real)
    if isinstance(value, list) and isinstance(fake, tuple | list):
        return list(value) == list(fake)
    return value == fake and type(value) is type(fake)


def conformance_problems(real_cls, fake_cls, used: set[str], constructor: bool = True
                         ) -> list[str]:
    """Names the backend or the fake uses that the real class lacks, and fake signatures
    (parameter names, order, defaults; the constructor's too unless ``constructor=False``)
    that match none of the real overloads."""
    problems = [f"{real_cls.__name__}.{n} does not exist" for n in sorted(used)
                if not hasattr(real_cls, n)]
    for name, fn in vars(fake_cls).items():
        if name.startswith("_") and not (constructor and name == "__init__") or not callable(fn):
            continue
        if not hasattr(real_cls, name):
            problems.append(f"the fake's {fake_cls.__name__}.{name} is not on the real class")
            continue
        fake = [(p.name, p.default) for p in list(inspect.signature(fn).parameters.values())[1:]]
        real = pybind_signatures(getattr(real_cls, name))
        if not any(len(r) == len(fake) and all(a == b[0] and _same_default(d, b[1])
                                               for (a, d), b in zip(r, fake, strict=True))
                   for r in real):
            problems.append(f"{fake_cls.__name__}.{name}{[p for p, _ in fake]} matches none "
                            f"of the real signatures {real}")
    return problems


def _used_calls() -> dict[str, set[str]]:
    import iida_lite.robot.ur as ur

    src = inspect.getsource(ur)
    return {"control": set(re.findall(r"(?:self\.rtde_c|\bc)\.(\w+)\(", src)),
            "receive": set(re.findall(r"(?:self\.rtde_r|\br)\.(\w+)\(", src))}


def test_the_backend_and_the_fakes_conform_to_the_real_ur_rtde():
    """Against the real ur-rtde wheel: every method the backend calls exists on the real class,
    and every method of the fakes has a real overload with the same parameter names, order and
    defaults (pybind11 hides signatures from ``inspect``; its docstrings carry them)."""
    control, receive = _real_ur_rtde()
    from tests.robot_fakes import make_modules

    fake_control, fake_receive = make_modules(FakeWorld())
    used = _used_calls()
    assert len(used["control"]) >= 5 and len(used["receive"]) >= 5, used
    problems = (conformance_problems(control.RTDEControlInterface,
                                     fake_control.RTDEControlInterface, used["control"])
                + conformance_problems(receive.RTDEReceiveInterface,
                                       fake_receive.RTDEReceiveInterface, used["receive"]))
    problems += conformance_problems(control.AsyncOperationStatus,
                                     fake_control.AsyncOperationStatus,
                                     {"isAsyncOperationRunning", "operationId"},
                                     constructor=False)  # made by ur_rtde, never by us
    assert not problems, "\n".join(problems)
    import dashboard_client

    for name in DASHBOARD_ONLY:  # the names the backend must never call live on the dashboard
        assert hasattr(dashboard_client.DashboardClient, name)
        assert not hasattr(control.RTDEControlInterface, name)


def test_the_conformance_check_fails_on_a_changed_name_or_signature():
    """Shown once: the check above catches a misspelt call and a changed default."""
    control, _ = _real_ur_rtde()
    from tests.robot_fakes import make_modules

    fake_control, _ = make_modules(FakeWorld())
    real = control.RTDEControlInterface
    assert conformance_problems(real, fake_control.RTDEControlInterface, {"moveL"}) == []
    assert conformance_problems(real, fake_control.RTDEControlInterface, {"moveLL"})

    class Changed(fake_control.RTDEControlInterface):
        def stopL(self, a=5.0, asynchronous=False):  # the real default is 10.0
            pass

        def moveL(self, pose, velocity=0.25, acceleration=1.2, asynchronous=False):
            pass

    bad = conformance_problems(real, Changed, set())
    assert any("stopL" in p for p in bad) and any("moveL" in p for p in bad)


def test_real_ur_rtde_refused_connection_becomes_the_fix():
    _real_ur_rtde()
    from iida_lite.robot.ur import URConfig, URSliderRobot

    robot = URSliderRobot(URConfig(host="127.0.0.1", retry_wait_s=0.0), dry_run=True)
    with pytest.raises(RobotConnectionError, match="IP address") as info:
        robot.connect()
    assert "Could not connect" in str(info.value) and not robot.is_connected


# ------------------------------------------------------------------ the push as ur_rtde runs it
def _last_push(world) -> int:
    """Index in ``world.calls`` of the last asynchronous ``moveL`` (the push)."""
    return max(i for i, c in enumerate(world.calls) if c[0] == "moveL" and c[1][3] is True)


def test_a_push_that_starts_50_ms_late_is_followed_to_its_end(world):
    """ur_rtde reports a move that has not started yet like one that has ended; the backend
    waits for the start, so a late start never truncates the push."""
    world.start_delay_s = 0.05
    with fake_ur_robot(world) as robot:
        robot.set_object(FLAT)
        res = robot.slide(UP)
    names = world.names()
    push = _last_push(world)
    retract = names.index("moveL", push + 1)
    assert "stopL" not in names[push:retract]  # nothing cut the push short
    assert world._async is None and res.status == "ok"
    assert res.end_xy[1] > res.start_xy[1] + 0.1  # the whole push moved the object
    assert "getAsyncOperationProgress" not in names  # the deprecated call is never used


def test_a_push_that_never_starts_is_stopped_and_not_logged_as_ok(world, tmp_path):
    from iida_lite.robot.collect import collect
    from iida_lite.robot.log import read_log

    world.start_delay_s = 10.0
    with fake_ur_robot(world) as robot, pytest.raises(RobotFaultError, match="did not start"):
        collect(robot, [FLAT], n_slides=1, log_path=tmp_path / "log.jsonl")
    assert "stopL" in world.names()
    log = read_log(tmp_path / "log.jsonl")
    assert log.completed_slides(("ok",)) == [] and log.of_type("result") == []


def test_a_protective_stop_mid_push_stops_at_once(world):
    world.fault_mid_push = True
    with fake_ur_robot(world) as robot:
        robot.set_object(FLAT)
        with pytest.raises(RobotFaultError, match="safety mode went 1 -> 3") as info:
            robot.slide(UP)
    assert info.value.safety_mode == 3
    names = world.names()
    push = _last_push(world)
    assert "stopL" in names[push:] and "moveL" not in names[push + 1:]  # no retract after it
    assert not any(n in CLEARING_CALLS for n in names)


@pytest.mark.parametrize("setting, value, match", [
    ("speed_fraction", 0.5, "speed slider .* 50%"),
    ("tcp", [0.0, 0.0, 0.1, 0.0, 0.0, 0.0], "TCP offset"),
    ("payload", 1.2, "payload is 1.200 kg"),
])
def test_a_cell_set_up_otherwise_is_refused_before_any_motion(world, setting, value, match):
    from iida_lite.robot.contract import RobotSetupError

    setattr(world, setting, value)
    robot = fake_ur_robot(world)
    with pytest.raises(RobotSetupError, match=match):
        robot.connect()
    assert not robot.is_connected and world.motion_calls() == []


def test_a_disconnected_receive_interface_is_refused(world):
    world.receive_connected = False
    with pytest.raises(RobotConnectionError, match="receive interface"):
        fake_ur_robot(world).connect()
    assert world.motion_calls() == []


def test_a_push_slower_than_planned_is_marked_not_ok(world):
    world.track = 0.5  # the arm reached half the planned peak speed
    with fake_ur_robot(world) as robot:
        robot.set_object(FLAT)
        res = robot.slide(UP)
    assert res.status == "speed_mismatch"
    assert res.achieved_speed == pytest.approx(0.5 * 0.3) and res.commanded_speed == 0.3


def test_the_backend_never_touches_the_dashboard():
    """No import of ur_rtde's DashboardClient (it could unlock a protective stop)."""
    import iida_lite.robot.ur as ur

    tree = ast.parse(inspect.getsource(ur))
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "dashboard_client" not in imported and "rtde_control" in imported
    assert not any(name in inspect.getsource(ur) for name in DASHBOARD_ONLY)


def test_chapter_10s_owner_cell_runs_against_a_fake_host(world, monkeypatch, capsys):
    """The notebook's only hardware path, run as an owner would run it (``IIDA_UR_HOST`` set),
    with the fakes in place of ur_rtde and the camera."""
    import json
    from pathlib import Path

    import iida_lite.robot.vision as vision
    from iida_lite.robot import SlideAction, make_robot
    from tests.robot_fakes import FakeTableCamera

    nb = json.loads((Path(__file__).resolve().parent.parent / "notebooks" /
                     "10_robot_sliding.ipynb").read_text())
    cells = ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]
    (cell,) = [c for c in cells if "IIDA_UR_HOST" in c]
    monkeypatch.setenv("IIDA_UR_HOST", "10.0.0.7")
    monkeypatch.setattr(vision, "OpenCVCamera", lambda index=0: FakeTableCamera(world))

    class Closable:
        def disconnect(self):
            pass

        close = disconnect

    exec(cell, {"make_robot": make_robot, "SlideAction": SlideAction, "math": math,  # noqa: S102
                "robot": Closable(), "game": Closable()})
    out = capsys.readouterr().out
    assert "SlidePlan(" in out and world.calls[0] == ("RTDEReceiveInterface", ("10.0.0.7",))
    assert "RTDEControlInterface" not in world.names()  # a dry run: no control interface
    assert world.motion_calls() == []


def test_a_push_over_before_the_first_poll_counts_as_started(world):
    """A move that started and ended between two polls shows a new operation id while not
    running: it is over, not 'never started'."""
    world.async_polls = 1
    with fake_ur_robot(world) as robot:
        robot.set_object(FLAT)
        res = robot.slide(UP)
    names = world.names()
    push = _last_push(world)
    assert world._async is None and "stopL" not in names[push:names.index("moveL", push + 1)]
    assert res.status == "speed_mismatch"  # over, never stopped; its speed never sampled
