"""The robot room: one contract for a real UR arm and a simulated arm with a camera.

    from iida_lite.robot import make_robot, check_robot, SlideAction
    with make_robot("sim", preset="realistic") as robot:
        robot.set_object(robot.catalogue.get("green_cup"))
        result = robot.slide(SlideAction(angle=1.57, velocity=0.5))

Modules: ``contract`` (values, errors, base class, contract check; numpy only), ``factory``
(``make_robot``, importing backends lazily),
``catalogue`` (the frozen task: workspace, limits, noise presets, the 42 objects), ``vision``
(ArUco calibration and blob detection, OpenCV), ``sim`` (the simulated arm on Slide Puck's
physics), ``ur`` (the UR backend through ur_rtde, imported lazily), ``log`` (the append-only
JSONL slide log), ``collect`` (feasible velocities and slide collection), ``dataset`` (log ->
``ContextDataset``) and ``cli`` (``python -m iida_lite robot ...``). Only the contract is
imported here, with ``collect`` and ``read_log``; the simulated arm, vision and the UR
backend are imported when used.
"""

# ruff: noqa: E402  (MuJoCo's rendering backend is chosen first)
from iida_lite.gl import configure_rendering

# before any module of this room imports MuJoCo (the simulated camera); a MUJOCO_GL that MuJoCo
# would refuse is refused where MuJoCo is loaded (iida_lite.envs), so the UR backend and the
# command line's help still work without it
configure_rendering(check=False)

from iida_lite.robot.collect import collect
from iida_lite.robot.contract import (
    ActionOutOfBoundsError,
    CalibrationError,
    DetectionError,
    IIDARobotError,
    NonFiniteActionError,
    NotConnectedError,
    ObjectInfo,
    RobotConnectionError,
    RobotFaultError,
    RobotSetupError,
    SlideAction,
    SlideLimits,
    SlidePlan,
    SlideResult,
    SliderRobot,
    UnreachablePoseError,
    check_robot,
    make_plan,
)
from iida_lite.robot.factory import make_robot
from iida_lite.robot.log import read_log

__all__ = [
    "collect",
    "read_log",
    "ActionOutOfBoundsError",
    "CalibrationError",
    "DetectionError",
    "IIDARobotError",
    "NonFiniteActionError",
    "NotConnectedError",
    "ObjectInfo",
    "RobotConnectionError",
    "RobotFaultError",
    "RobotSetupError",
    "SlideAction",
    "SlideLimits",
    "SlidePlan",
    "SlideResult",
    "SliderRobot",
    "UnreachablePoseError",
    "check_robot",
    "make_plan",
    "make_robot",
]
