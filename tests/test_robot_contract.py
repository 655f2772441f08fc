"""The robot contract: values, validation before motion, the factory, and the base class."""

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iida_lite.robot import catalogue as cat
from iida_lite.robot.contract import (
    ActionOutOfBoundsError,
    NonFiniteActionError,
    NotConnectedError,
    SlideAction,
    SlideLimits,
    SliderRobot,
    UnreachablePoseError,
    check_robot,
    make_plan,
)
from iida_lite.robot.factory import make_robot

ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}


def limits(**kw):
    base = dict(angle_min=0.5, angle_max=2.5, v_min=0.1, v_max_angles=(0.5, 2.5),
                v_max_values=(0.4, 0.8), push_distance=0.15, accel=10.0, clearance=0.075,
                standoff=0.015, table_bounds=(-0.6, 0.6, -0.45, 0.45),
                workspace_bounds=(-0.75, 0.75, -0.6, 0.6))
    base.update(kw)
    return SlideLimits(**base)


@pytest.mark.parametrize("bad", [(float("nan"), 0.3), (1.0, float("inf")), ("x", 0.3)])
def test_non_finite_actions_raise(bad):
    with pytest.raises(NonFiniteActionError):
        limits().validate(bad)


def test_velocity_bound_is_linear_over_the_angle_and_enforced():
    lim = limits()
    assert lim.v_max(1.5) == pytest.approx(0.6)
    assert lim.validate((1.5, 0.59)) == SlideAction(1.5, 0.59)
    with pytest.raises(ActionOutOfBoundsError, match=r"\[0.1000, 0.6000\] m/s"):
        lim.validate((1.5, 0.61))
    with pytest.raises(ActionOutOfBoundsError, match="never wraps"):
        lim.validate((2.5 + 2 * math.pi, 0.3))  # the same direction, but outside the interval
    with pytest.raises(ActionOutOfBoundsError):
        lim.validate((1.5, 0.05))


def test_clip_only_on_request_and_warns():
    lim = limits()
    with pytest.warns(UserWarning, match="clipped"):
        out = lim.clip((3.0, 2.0))
    assert out == SlideAction(2.5, 0.8)
    with pytest.raises(NonFiniteActionError):
        lim.clip((float("nan"), 0.2))


@pytest.mark.parametrize("kw", [dict(angle_min=-4.0), dict(angle_min=2.6),
                                dict(v_max_values=(0.4, 3.5)), dict(accel=200.0),
                                dict(v_max_values=(0.4, 1.3)), dict(v_min=0.5)])
def test_inconsistent_limits_are_refused(kw):
    with pytest.raises(ValueError):
        limits(**kw)


def test_plan_geometry():
    lim = limits()
    plan = make_plan(lim, (0.1, -0.2), (math.pi / 2, 0.5))
    assert plan.direction == pytest.approx([0.0, 1.0], abs=1e-12)
    assert plan.start_xy == pytest.approx([0.1, -0.2 - 0.09])
    assert plan.end_xy == pytest.approx([0.1, -0.2 - 0.09 + 0.15])
    assert plan.peak_speed == 0.5
    assert plan.push_duration_s == pytest.approx(0.15 / 0.5 + 0.5 / 10)


def test_plan_refuses_unreachable_poses():
    lim = limits(workspace_bounds=(-0.65, 0.65, -0.5, 0.5))
    with pytest.raises(UnreachablePoseError, match="outside the table"):
        make_plan(lim, (2.0, 0.0), (1.5, 0.3))
    with pytest.raises(UnreachablePoseError, match="push start"):  # start behind the near edge
        make_plan(lim, (0.0, -0.45), (math.pi / 2, 0.3))
    make_plan(lim, (0.0, -0.4), (math.pi / 2, 0.3))  # 1 cm further in: reachable


def test_sampled_actions_lie_inside_the_limits():
    lim = limits()
    acts = lim.sample(500, np.random.default_rng(0))
    for a in acts:
        lim.validate(a)
    assert acts[:, 0].min() < 0.7 and acts[:, 0].max() > 2.3


class CountingArm(SliderRobot):
    """A minimal arm: every hook records itself; the object jumps 0.2 m along the push."""

    name = "counting"

    def __init__(self, **kw):
        super().__init__(cat.default_limits(), **kw)
        self.xy = np.array([0.0, -0.2])
        self.calls = []

    def _connect(self):
        self.calls.append("connect")

    def _disconnect(self):
        self.calls.append("disconnect")

    def _home(self):
        self.calls.append("home")

    def _observe(self):
        return self.xy.copy(), None

    def _execute(self, plan):
        self.calls.append("execute")
        self.xy = self.xy + 0.2 * plan.direction
        return {"achieved_speed": plan.peak_speed, "duration_s": 1.0}

    def _stop(self):
        self.calls.append("stop")

    def _reset_object(self, xy):
        self.xy = np.array([0.0, -0.2]) if xy is None else xy


def test_check_robot_passes_on_a_minimal_arm_and_catches_a_broken_one():
    arm = CountingArm()
    passed = check_robot(arm)
    assert "dry run makes zero motion" in passed and not arm.is_connected
    assert arm.calls.count("connect") == 1 and arm.calls.count("disconnect") == 1

    class MovesInDryRun(CountingArm):
        def slide(self, action, clip=False):
            self.motion_count += 1
            return super().slide(action, clip)

    with pytest.raises(AssertionError):
        check_robot(MovesInDryRun())


def test_bad_actions_raise_before_the_first_motion():
    arm = CountingArm()
    with arm:
        for bad in [(float("nan"), 0.5), (0.1, 0.5), (1.5, 5.0)]:
            with pytest.raises((NonFiniteActionError, ActionOutOfBoundsError)):
                arm.slide(bad)
        arm.set_limits(dataclasses.replace(arm.limits, workspace_bounds=(-0.65, 0.65, -0.5, 0.5)))
        arm.xy = np.array([0.0, -0.45])  # the push would start behind the workspace
        with pytest.raises(UnreachablePoseError):
            arm.slide((math.pi / 2, 0.5))
    assert "execute" not in arm.calls and arm.motion_count == 0


def test_context_manager_stops_and_disconnects_on_error():
    arm = CountingArm()
    with pytest.raises(RuntimeError), arm:
        raise RuntimeError("boom")
    assert arm.calls[-2:] == ["stop", "disconnect"] and not arm.is_connected
    with pytest.raises(NotConnectedError):
        arm.slide((1.5, 0.5))


def test_make_robot_is_lazy_and_names_the_kinds():
    code = ("import sys; from iida_lite.robot import make_robot; r = make_robot('sim', "
            "use_camera=False); print('rtde_control' in sys.modules, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=ENV).stdout.split()
    assert out == ["False", "False"]
    with pytest.raises(ValueError, match="'sim', 'ur'"):
        make_robot("kuka")


def test_contract_module_is_numpy_only():
    code = ("import sys; import iida_lite.robot.contract, iida_lite.robot.catalogue, "
            "iida_lite.robot.log; print(sorted(m for m in ('cv2', 'mujoco', 'torch', "
            "'rtde_control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=ENV).stdout.strip()
    assert out == "[]"


# ------------------------------------------------------------------ strict values and names
@pytest.mark.parametrize("bad", [("1.57", 0.5), (True, 0.5), (1.57, True),
                                 np.zeros((2, 1)), np.zeros(3), "1.57,0.5"])
def test_actions_refuse_bools_strings_and_wrong_shapes(bad):
    from iida_lite.robot.contract import SlideAction

    with pytest.raises(ValueError):
        SlideAction.coerce(bad)


def test_set_object_takes_a_catalogue_name_and_check_robot_picks_one():
    from iida_lite.robot import check_robot, make_robot

    robot = make_robot("sim", use_camera=False)
    said = []
    passed = check_robot(robot, say=said.append)  # the project's own arm, no object given
    assert "slide result inside the table" in passed
    assert said[0].startswith("no object given: sliding the catalogue's")
    with make_robot("sim", use_camera=False) as arm:
        arm.set_object("green_cup")
        assert arm.object.name == "green_cup" and arm.object.params
        with pytest.raises(ValueError, match="unknown object 'nosuch'"):
            arm.set_object("nosuch")
