"""The frozen robot-sliding task: workspace, limits, camera, noise presets and the 42 objects.

Everything a model could be trained on is fixed here, *before* any model is trained on it: the
ranges of the object catalogue and the noise levels are module constants, each with the source or
the reasoning behind it. Changing one of them changes the task (and the shipped log in
``data/robot/`` no longer matches): add a version to ``TASKS`` instead. Version 1 is the first
task (``TASK_V1``, the module constants below, collected under the ``realistic`` preset);
version 2 (``TASK_V2``) is the wider task of issue 27, collected under the ``paper`` preset,
whose sizes were set against the paper's stated facts (``python -m iida_lite noise-facts``)
before any model was trained on it.

Frames and units: the table frame has its origin at the centre of the workspace rectangle, x to
the right and y away from the robot (which stands at ``y < -0.45``), z up; metres, kilograms,
seconds, radians. Numbers only (numpy): no simulator, no camera here.

The catalogue mirrors the paper's robot data set: 42 objects, 27 train, 5 validation and 10 test,
slid on the table or on a tablecloth, and (test only) on a foam mat never seen in training. The
test objects carry the paper's names (its appendix tables list them), with properties a reader
would expect of such an object; train and validation objects are drawn reproducibly from a seed
(``build_catalogue(seed)``) within the ranges below. Shapes: ``"puck"`` (an upright cylinder:
cups, bowls, tubs) and ``"box"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iida_lite.checks import UnknownNameError
from iida_lite.robot.contract import ObjectInfo, SlideLimits

TASK_VERSION = 2
"""Version of the task the course uses now (recorded in every log header; ``TASKS`` holds every
version, ``task_spec(v)`` one of them)."""

# ====================================================================================== geometry
TABLE_BOUNDS = (-0.6, 0.6, -0.45, 0.45)
"""Workspace rectangle of the table, m (x_min, x_max, y_min, y_max): 1.2 m x 0.9 m, as the issue
asks, inside Slide Puck's |x|, |y| <= 1.5 m. Markers sit just outside its corners; an object
resting outside it is ``off_table``."""
WORKSPACE_BOUNDS = (-0.75, 0.75, -0.6, 0.6)
"""Where the slider tip may go, m: the table rectangle plus 0.15 m (the slider starts behind
objects near the edge, above the table)."""
START_REGION = (-0.25, 0.25, -0.35, -0.05)
"""Where slides start, m: the near half of the table in front of the robot. An object that came
to rest outside it is put back (sim: placed; real: by the operator) before its next slide; one
that rests inside it is slid again from where it stopped."""
ANGLE_MIN = math.pi / 4
ANGLE_MAX = 3 * math.pi / 4
"""Push angles, rad: 45..135 degrees, pushing away from the robot across the table. An interval
that never wraps (the action's angle coordinate is continuous over it)."""
V_FLOOR = 0.1
"""Lowest commanded tool speed, m/s: Slide Puck's lowest velocity."""
V_CEIL = 1.0
"""Highest commanded tool speed, m/s: the UR10's rated typical tool speed (1 m/s, UR10 technical
specifications), a third of ur_rtde's 3 m/s cap."""
PUSH_ACCEL = 10.0
"""Tool acceleration of the push, m/s^2. With PUSH_DISTANCE the trapezoid peaks at
sqrt(a d) = 1.22 m/s >= V_CEIL, so the commanded speed is always reached (robot.md section 4)."""
PUSH_DISTANCE = 0.15
"""Slider travel of one push, m."""
TIP_RADIUS = 0.01
"""Radius of the slider tip, m (Slide Puck's pusher sphere)."""
MAX_HALF_EXTENT = 0.06
"""Largest half-extent of a catalogue object along the push, m (boxes are squared up to the
slider, so a box's pushed face is at ``size_x``)."""
CLEARANCE = MAX_HALF_EXTENT + TIP_RADIUS + 0.005
"""Object centre to slider-tip centre at which the largest object would touch the tip, plus
5 mm, m."""
STANDOFF = 0.015
"""Extra gap behind ``CLEARANCE`` at which the push starts, m: three times the realistic
detection error (``REALISTIC.detection_sd``), so the tip never starts inside an object."""

MIN_DISPLACEMENT = 0.15
"""A velocity is feasible only if the object travels at least this far, m (= PUSH_DISTANCE):
slower pushes merely shove the object along with the slider and say little about it."""
FEASIBLE_MARGIN = 0.05
"""Feasible maximum velocities keep the object this far inside ``TABLE_BOUNDS``, m, from the
worst corner of ``START_REGION``."""

# ====================================================================================== camera
CAMERA_HEIGHT = 1.6
"""Top camera height above the table, m, looking straight down at the workspace centre."""
CAMERA_FOVY = 42.0
"""Vertical field of view, degrees: at 1.6 m it sees 1.64 m x 1.23 m, the table and markers."""
IMAGE_SIZE = (640, 480)
"""Frame (width, height), px; robot.md section 5: at 320 x 240 markers were lost, use >= 640 x 480.
About 390 px/m on the table."""
MARKER_SIDE = 0.1
"""ArUco marker side (black border included), m: about 39 px, 6.5 px per 4x4 cell."""
MARKER_IDS = (0, 1, 2, 3)
"""DICT_4X4_50 ids at the corners (-x-y, +x-y, +x+y, -x+y)."""
MARKER_CENTERS = ((-0.67, -0.52), (0.67, -0.52), (0.67, 0.52), (-0.67, 0.52))
"""Marker centres, m: just outside the table rectangle's corners, so objects never cover them."""
STICKER_RGB = (0.1, 0.75, 0.2)
"""Colour of the round sticker on every object's top face, the blob the detector looks for (a
saturated green: the table, the markers and the objects' bodies are unsaturated)."""


# ====================================================================================== noise
@dataclass(frozen=True)
class ExecNoise:
    """Seeded execution, detection and table noise (standard deviations, all zero = clean).

    Attributes:
        angle_sd: executed push angle minus commanded, rad (per slide).
        speed_sd: executed speed relative to commanded, fraction (per slide).
        placement_sd: where a reset puts the object relative to where it was asked, m (per axis).
        detection_sd: added to every detected position, m (per axis).
        friction_sd: log-normal spread of the pair friction from slide to slide: every slide's
            ``mu`` is multiplied by ``exp(N(0, friction_sd))`` (dust, wear, humidity, the
            object's own uneven base).
        friction_field_sd, friction_field_length: a smooth friction field over the table, fixed
            per cell (``SimSliderRobot(cell_seed=...)``): ``mu`` is multiplied by
            ``exp(field(x, y))``, a random field of standard deviation ``friction_field_sd``
            and correlation length
            ``friction_field_length`` m, read at the point ``FIELD_PROBE`` m along the push
            from the object's start (one value per slide: the model has one friction).
        placement_yaw_sd: yaw of an object put back by the operator, rad (boxes; a box that
            rests in the start region keeps the yaw its last slide left when the task carries
            yaw, ``TaskSpec.carry_yaw``).
        contact_yaw_sd: a box squared up to the push (``TaskSpec.carry_yaw`` False) meets the
            slider ``N(0, contact_yaw_sd)`` rad off square, per slide.
        tip_dampratio_min: the tip-object contact's damping ratio (MuJoCo ``solref``) is drawn
            per slide from ``U(tip_dampratio_min, 1)``; below 1 the contact is elastic and the
            object leaves the tip faster (restitution); 1 (default) = critically damped, as in
            the ``clean`` and ``realistic`` presets. The nominal physics (``probe``) uses the
            middle of the interval.
        calibration_offset_sd, calibration_yaw_sd: the tool-to-table calibration error, fixed
            per cell: the push lands ``N(0, offset_sd)`` m per axis off where it was planned and
            every push angle is off by ``N(0, yaw_sd)`` rad.
        tilt_sd_deg: the table's tilt about x and about y, fixed per cell, degrees.
    """

    angle_sd: float = 0.0
    speed_sd: float = 0.0
    placement_sd: float = 0.0
    detection_sd: float = 0.0
    friction_sd: float = 0.0
    friction_field_sd: float = 0.0
    friction_field_length: float = 0.3
    placement_yaw_sd: float = 0.0
    contact_yaw_sd: float = 0.0
    tip_dampratio_min: float = 1.0
    calibration_offset_sd: float = 0.0
    calibration_yaw_sd: float = 0.0
    tilt_sd_deg: float = 0.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) and v >= 0):
                raise ValueError(f"ExecNoise.{k} must be a finite number >= 0, got {v!r}")
        if self.friction_field_length <= 0:
            raise ValueError(f"ExecNoise.friction_field_length must be > 0 m, got "
                             f"{self.friction_field_length}")
        if not 0.05 <= self.tip_dampratio_min <= 1.0:
            raise ValueError(f"ExecNoise.tip_dampratio_min must be in [0.05, 1] (1: no "
                             f"restitution), got {self.tip_dampratio_min}")

    @property
    def table_noise(self) -> bool:
        """Whether any field beyond the first presets' four (execution and detection) is set:
        the table's own variation, which the simulated arm records per slide."""
        base = ("angle_sd", "speed_sd", "placement_sd", "detection_sd")
        default = ExecNoise()
        return any(v != getattr(default, k) for k, v in self.__dict__.items() if k not in base)

    def describe(self) -> dict[str, float]:
        """The fields as a dict; a noise that uses none of the fields the first presets did not
        have gives only the first four (so a log made before they existed describes the
        same)."""
        if self.table_noise:
            return dict(self.__dict__)
        return {k: getattr(self, k) for k in ("angle_sd", "speed_sd", "placement_sd",
                                              "detection_sd")}


FIELD_PROBE = 0.15
"""Where along the push (m from the object's start) a slide reads the friction field: the middle
of the task's slides, which travel 18-60 cm (``TASK_V2``)."""

CLEAN = ExecNoise()
"""No noise at all: the simulator and the camera pipeline alone."""
REALISTIC = ExecNoise(
    # Angle: 1 degree. Assumed, not measured on an arm: the UR10's published pose repeatability
    # (+-0.1 mm) contributes < 0.01 degree over the 0.1 m from tip to object centre; what
    # dominates is the contact (the slider meets a slightly rotated or uneven face), which we
    # take as 1 degree -- pushes of the MIT push data set (Yu et al., IROS 2016) scatter by
    # about this much on repeated identical pushes.
    angle_sd=math.radians(1.0),
    # Speed: 1 % of the commanded speed. Assumed: the achieved peak TCP speed of a moveL differs
    # from the commanded one by controller tracking; robot.md tells us to log both.
    speed_sd=0.01,
    # Placement: 3 mm per axis. Assumed for an operator putting an object back on a tape mark.
    placement_sd=0.003,
    # Detection: 1 mm per axis on top of the rendered pipeline's own error. Assumed: a real
    # camera's centroid jitter of about 0.4 px at about 390 px/m (sensor noise, lighting).
    detection_sd=0.001,
)
"""The course's first preset ("easy arm"): execution and detection noise only."""
PAPER = ExecNoise(
    # Angle: 1 degree, as REALISTIC. Speed: 2 %: a moveL accelerating at 10 m/s^2 to 1-1.5 m/s
    # over 25 cm reaches its peak for only a few controller cycles (125-500 Hz), so the peak
    # the object leaves with scatters more than REALISTIC's 1 % of a slow push (assumed).
    angle_sd=math.radians(1.0),
    speed_sd=0.02,
    # Placement: 1 cm per axis. Assumed for an operator putting an object back by hand near a
    # marked spot, without a jig (REALISTIC's 3 mm is a tape mark). Sized within that range by
    # the repeat-spread fact: at 6 mm the spread at 25 cm was 1.87 cm, at 8 mm 1.99 cm (8 %
    # friction noise), below the 2-3 cm the paper implies (noise-facts). A trial observes its
    # start, so placement does not reach the oracle.
    placement_sd=0.01,
    # Detection: 2 mm per axis. Assumed: the paper detects blobs on video frames of a moving
    # scene (motion blur, an object's own colour, lighting across the table); twice REALISTIC's
    # still-frame jitter of 1 mm.
    detection_sd=0.002,
    # Friction from slide to slide: 7 % (log-normal). Sliding friction of one pair measured
    # repeatedly scatters by 5-15 % (ASTM D1894 states about 10 % for the kinetic coefficient
    # of plastic films). Sized within that range by the cloth_hand_cube fact: it is the source
    # the oracle's miss grows with (one source left out at a time, 40 goals: without it 97.5 %
    # within 5 cm and a 1.84 cm mean miss, at 15 % 77.5 % and 3.87 cm; 60 goals: 10 %, 81.7 %
    # and 3.0 cm; 100 goals: 8 %, 89 % and 2.66 cm; 7.5 %, 90 % and 2.54 cm; 7 %, 94 % and
    # 2.48 cm), where the paper's models reached 90-95 % and 2.3-2.7 cm.
    friction_sd=0.07,
    # Friction over the table: 8 % with a 0.3 m correlation length. Assumed: a laminate or
    # cloth surface is wiped and worn unevenly; a field a few times weaker than it would take to
    # see by eye, varying over about a slide's length.
    friction_field_sd=0.08,
    friction_field_length=0.3,
    # Yaw: boxes are squared up to the slider, as in version 1 (TaskSpec.carry_yaw), but only
    # to 2 degrees (a 2 mm gap across a 6 cm face). Measured and left out: boxes that keep the
    # yaw they were put back with (5 degrees) or that their last slide left meet the point-like
    # tip off square, turn and deflect by up to 25 degrees; with 10 % friction noise
    # cloth_hand_cube then repeated identical slides only to 3.6-7.1 cm and the oracle reached
    # 60 % of 20 goals (6.5 cm mean miss), where the paper's models reached 90-95 % with a
    # 2.3-2.7 cm mean miss -- so the paper's arm did square its boxes (a flat slider face
    # does), and this preset does too.
    contact_yaw_sd=math.radians(2.0),
    # Tip-object restitution: none (damping ratio 1, as REALISTIC). Measured and left out: a
    # per-slide damping ratio U(0.3, 1) -- a restitution of about 0 to 0.5, what drop tests of
    # polymers give -- lengthened a 35 cm cloth_hand_cube slide by 2.5 cm on average against
    # the nominal model at the interval's middle, and spread it by 2.2 cm on its own: MuJoCo's
    # soft contact turns the ratio into launch speed far more than a coefficient of
    # restitution would, so the source cannot be sized from its physical range.
    # Tool-to-table calibration: 3 mm per axis and 0.5 degree, fixed per arm. Assumed for
    # touching the marker centres with the tool (robot calibrate-table prints its RMS; 2-3 mm
    # is typical of a hand-guided touch-off).
    calibration_offset_sd=0.003,
    calibration_yaw_sd=math.radians(0.5),
    # Table tilt: 0.1 degree per axis, fixed per arm. Assumed: a table levelled by eye is off
    # by 1-3 mm per metre (0.06-0.17 degrees).
    tilt_sd_deg=0.1,
)
"""The paper-like preset: ``REALISTIC`` plus the table's own variation (see the comments, and
``python -m iida_lite noise-facts`` for what it produces)."""
NOISE_PRESETS: dict[str, ExecNoise] = {"clean": CLEAN, "realistic": REALISTIC, "paper": PAPER}


# ====================================================================================== versions
@dataclass(frozen=True)
class TaskSpec:
    """One frozen version of the sliding task: the push, where slides start, what is feasible.

    Attributes:
        version: the task version (recorded in every log, dataset recipe and results file).
        v_ceil: highest commanded tool speed, m/s.
        push_accel: tool acceleration of the push, m/s^2.
        push_distance: slider travel of one push, m.
        clearance, standoff: the slider tip starts ``clearance + standoff`` m behind the
            detected object centre.
        start_region: where slides start (x0, x1, y0, y1), m.
        min_displacement: a velocity is feasible only if the object travels this far, m.
        feasible_margin: feasible maximum velocities keep the object this far inside the
            table, m.
        carry_yaw: boxes keep the yaw their last slide left (True) or are squared up to every
            push (False, version 1).
        slide_counts: objects collected with fewer than ``n_slides`` slides, ``(name, n)``.
        default_preset: the noise preset the task is collected and evaluated under.
    """

    version: int
    v_ceil: float
    push_accel: float
    push_distance: float
    clearance: float
    standoff: float
    start_region: tuple[float, float, float, float]
    min_displacement: float
    feasible_margin: float
    carry_yaw: bool
    slide_counts: tuple[tuple[str, int], ...] = ()
    default_preset: str = "realistic"

    @property
    def start_back(self) -> float:
        """Detected object centre to slider-tip centre at the start of a push, m."""
        return self.clearance + self.standoff

    def n_slides(self, name: str, n_slides: int) -> int:
        """Slides to collect of object ``name`` when ``n_slides`` are asked."""
        return min(int(n_slides), dict(self.slide_counts).get(name, int(n_slides)))

    def reach(self) -> tuple[float, float, float, float]:
        """The rectangle (x0, x1, y0, y1), m, that the slider tip can reach: the start region
        grown by the farthest the tip gets past the object's start (``push_distance -
        start_back``). A goal outside it is beyond the arm's reach, as in the paper."""
        x0, x1, y0, y1 = self.start_region
        r = self.push_distance - self.start_back
        return (x0 - r, x1 + r, y0 - r, y1 + r)


TASK_V1 = TaskSpec(version=1, v_ceil=V_CEIL, push_accel=PUSH_ACCEL, push_distance=PUSH_DISTANCE,
                   clearance=CLEARANCE, standoff=STANDOFF, start_region=START_REGION,
                   min_displacement=MIN_DISPLACEMENT, feasible_margin=FEASIBLE_MARGIN,
                   carry_yaw=False, default_preset="realistic")
"""The first task (the module constants above): slides of 16-25 cm, boxes squared up."""
MAX_HALF_DIAGONAL = math.hypot(0.06, 0.05)
"""Largest half-diagonal of a catalogue box, m (``SIZE_RANGE``): a box that kept its yaw can
meet the slider with a corner this far from its centre."""
TASK_V2 = TaskSpec(
    version=2,
    # 1.5 m/s: the UR10's shoulder and base joints turn at up to 120 deg/s, about 2.1 m/s at the
    # ~1 m radius of the push; 1.5 m/s keeps a margin and stays half of ur_rtde's 3 m/s cap.
    v_ceil=1.5,
    # 10 m/s^2 over 0.25 m peaks at sqrt(a d) = 1.58 m/s >= v_ceil: every commanded speed is
    # reached. 10 m/s^2 is a fifteenth of ur_rtde's 150 m/s^2 tool-acceleration cap.
    push_accel=10.0,
    # 0.25 m: the original code pushed 0.2 m; slides then travel 18-60 cm.
    push_distance=0.25,
    clearance=MAX_HALF_DIAGONAL + TIP_RADIUS + 0.005,
    standoff=STANDOFF,
    # the middle 30 x 30 cm of version 1's start region: from its corners a diagonal push
    # toward the table's side has >= 0.57 m of table and a straight one 0.45 m, so the
    # measured maximum speeds bind for slippery objects only, and more straight ahead than
    # at the diagonals (the paper's angle-dependent limit)
    start_region=(-0.15, 0.15, -0.35, -0.05),
    # = push_distance, as in version 1: the object rides up to about 0.2 m on the slider, so a
    # feasible speed must slide it on by itself.
    min_displacement=0.25,
    feasible_margin=FEASIBLE_MARGIN,
    carry_yaw=False,
    # the paper collected 13 slides of tupperware_8oz and reports its Table II rates in
    # multiples of 1/14 (14 goals): 14 slides here.
    slide_counts=(("tupperware_8oz", 14),),
    default_preset="paper",
)
"""The wider task: slides of 18-60 cm whose per-object maximum velocity binds at some angles and
goals beyond the arm's reach, under the ``paper`` noise preset."""
TASKS: dict[int, TaskSpec] = {1: TASK_V1, 2: TASK_V2}
"""Every task version; logs of each stay loadable."""


def task_spec(version: int | TaskSpec | None = None) -> TaskSpec:
    """The ``TaskSpec`` of ``version`` (default ``TASK_VERSION``; a ``TaskSpec`` is returned as
    it is: a variant of a task for a study); a clear error otherwise."""
    if isinstance(version, TaskSpec):
        return version
    v = TASK_VERSION if version is None else version
    if isinstance(v, bool) or v not in TASKS:
        raise ValueError(f"unknown task version {version!r}; the versions are {sorted(TASKS)}")
    return TASKS[v]


def default_limits(version: int | TaskSpec | None = None) -> SlideLimits:
    """The task's limits before per-object velocity bounds are measured: ``[V_FLOOR, v_ceil]``
    at every angle (``version`` default ``TASK_VERSION``)."""
    t = task_spec(version)
    return SlideLimits(angle_min=ANGLE_MIN, angle_max=ANGLE_MAX, v_min=V_FLOOR,
                       v_max_angles=(ANGLE_MIN,), v_max_values=(t.v_ceil,),
                       push_distance=t.push_distance, accel=t.push_accel,
                       clearance=t.clearance, standoff=t.standoff, table_bounds=TABLE_BOUNDS,
                       workspace_bounds=WORKSPACE_BOUNDS)


# ====================================================================================== physics
SURFACE_FRICTION = {"table": 0.2, "cloth": 0.5, "foam": 0.9}
"""The surface's share of the pair friction (the simulator uses Slide Puck's rule
mu = mean(surface, object)). Sources: friction tables list 0.2-0.3 for plastics on smooth
wood/laminate and 0.5-0.6 for plastics on textiles (Engineering ToolBox, "Friction and friction
coefficients"); polyurethane/EVA foam mats are grippy, 0.8-1.0 against plastics."""
MATERIALS: dict[str, dict[str, tuple[float, float]]] = {
    # friction: the object's share of the pair (see SURFACE_FRICTION); mass in kg.
    # Plastics (PP/PE/PS) on laminate 0.2-0.35 (Engineering ToolBox); household plastic cups,
    # tubs and cases weigh 10-300 g (kitchen-scale measurements of such items).
    "plastic": {"friction": (0.2, 0.35), "mass": (0.015, 0.3)},
    # Paperboard on wood 0.3-0.5 (paper industry COF tables, TAPPI T549 ranges);
    # boxed household items 50-400 g.
    "cardboard": {"friction": (0.3, 0.5), "mass": (0.05, 0.4)},
    # Wood on wood 0.25-0.5 (Engineering ToolBox); small wooden blocks and toys 50-500 g.
    "wood": {"friction": (0.25, 0.45), "mass": (0.05, 0.5)},
    # Open-cell PU sponge on hard surfaces 0.6-0.8 (grippy); kitchen sponges 8-30 g.
    "sponge": {"friction": (0.6, 0.8), "mass": (0.008, 0.03)},
}
"""Materials of the seed-drawn objects, with ranges."""
SIZE_RANGE = {"puck": {"size_x": (0.025, 0.06), "half_height": (0.01, 0.06)},
              "box": {"size_x": (0.025, 0.06), "size_y": (0.025, 0.05),
                      "half_height": (0.01, 0.05)}}
"""Half-extents, m: objects of 5-12 cm across and 2-12 cm tall (cups, tubs, blocks, boxes)."""
DAMPING = 1e-4
"""Viscous damping of the free joint, N s/m: Slide Puck's lower bound (dry sliding has none)."""
TIP_OVER_SAFETY = 0.7
"""An object must satisfy mu * half_height <= 0.7 * half_width (it slides, it never tips: the
friction at its base times its centre-of-mass height stays well below the restoring lever)."""
BODY_COLOURS = ((0.92, 0.92, 0.9), (0.75, 0.75, 0.78), (0.6, 0.58, 0.55), (0.85, 0.8, 0.72),
                (0.4, 0.4, 0.42))
"""Unsaturated body colours (only the sticker is green)."""

N_TRAIN, N_VAL, N_TEST = 27, 5, 10
"""The paper's split."""
TRAIN_SURFACES = ("table", "table", "cloth")
"""Seed-drawn objects are slid on the table (2/3) or on the tablecloth (1/3)."""

TEST_OBJECTS: tuple[dict[str, Any], ...] = (
    # A kitchen sponge, 10 x 7 x 3 cm, ~20 g, open-cell foam underside (grippy).
    dict(name="sponge", surface="table", shape="box", size_x=0.05, size_y=0.035,
         half_height=0.015, mass=0.02, object_friction=0.7, material="sponge"),
    # A Cup Noodles cup: ~8 cm across, ~9.5 cm tall, 64 g, paper-polystyrene wall.
    dict(name="cup_o_noodles", surface="table", shape="puck", size_x=0.04, half_height=0.047,
         mass=0.064, object_friction=0.4, material="cardboard"),
    # A hand-sized plastic cube, 6 cm, on the tablecloth.
    dict(name="cloth_hand_cube", surface="cloth", shape="box", size_x=0.03, size_y=0.03,
         half_height=0.03, mass=0.1, object_friction=0.3, material="plastic"),
    # A yellow plastic bowl, 12 cm across, 5 cm tall, ~50 g, on the tablecloth.
    dict(name="cloth_plastic_bowl_yellow", surface="cloth", shape="puck", size_x=0.06,
         half_height=0.025, mass=0.05, object_friction=0.25, material="plastic"),
    # An 8 oz (237 ml) Tupperware tub: 10 cm across, 6 cm tall, ~40 g polypropylene.
    dict(name="tupperware_8oz", surface="table", shape="puck", size_x=0.05, half_height=0.03,
         mass=0.04, object_friction=0.25, material="plastic"),
    # A kitchen timer in its cardboard box: 9 x 8 x 7 cm, ~150 g.
    dict(name="timer_in_box", surface="table", shape="box", size_x=0.045, size_y=0.04,
         half_height=0.035, mass=0.15, object_friction=0.4, material="cardboard"),
    # A square red plastic bottle standing up: 6 x 6 cm base, 15 cm tall, ~250 g (part filled).
    dict(name="red_bottle_square_up", surface="table", shape="box", size_x=0.03, size_y=0.03,
         half_height=0.075, mass=0.25, object_friction=0.3, material="plastic"),
    # A small first-aid kit in a plastic case: 12 x 9 x 5 cm, ~200 g.
    dict(name="first_aid", surface="table", shape="box", size_x=0.06, size_y=0.045,
         half_height=0.025, mass=0.2, object_friction=0.3, material="plastic"),
    # A red plastic bowl, 12 cm across, 6 cm tall, ~100 g, on the foam mat (unseen surface).
    dict(name="foam_red_bowl", surface="foam", shape="puck", size_x=0.06, half_height=0.03,
         mass=0.1, object_friction=0.25, material="plastic"),
    # A green plastic cup: 8 cm across, 10 cm tall, ~30 g.
    dict(name="green_cup", surface="table", shape="puck", size_x=0.04, half_height=0.05,
         mass=0.03, object_friction=0.25, material="plastic"),
)
"""The paper's 10 test objects (names from its appendix tables; ``cloth_`` / ``foam_`` prefixes
name the surface), with the properties a reader would expect of each."""

PARAM_NAMES = ("object_mass", "surface_friction", "object_friction", "damping", "shape",
               "size_x", "size_y", "half_height")
"""Keys of ``ObjectInfo.params`` of catalogue objects (``shape``: 0 puck, 1 box; m, kg, -)."""
SHAPES = ("puck", "box")


@dataclass(frozen=True)
class Catalogue:
    """The 42 objects: ``objects`` in split order (train, val, test), and the seed."""

    seed: int
    objects: tuple[ObjectInfo, ...] = field(default_factory=tuple)

    def split(self, name: str) -> tuple[ObjectInfo, ...]:
        """Objects of split ``"train"``, ``"val"`` or ``"test"``."""
        if name not in ("train", "val", "test"):
            raise ValueError(f"split must be 'train', 'val' or 'test', got {name!r}")
        return tuple(o for o in self.objects if o.split == name)

    def get(self, name: str) -> ObjectInfo:
        """The object called ``name``; ``KeyError`` lists the names."""
        for o in self.objects:
            if o.name == name:
                return o
        raise UnknownNameError(f"unknown object {name!r}; allowed: "
                               f"{[o.name for o in self.objects]}")

    def table(self) -> str:
        """A text table of all objects and their properties."""
        rows = [f"{'object':<30}{'split':<6}{'surface':<8}{'shape':<6}{'mass kg':>8}"
                f"{'mu pair':>8}{'size cm':>14}"]
        for o in self.objects:
            p = o.params
            mu = 0.5 * (p["surface_friction"] + p["object_friction"])
            size = f"{200 * p['size_x']:.1f}x{200 * p['size_y']:.1f}x{200 * p['half_height']:.1f}"
            rows.append(f"{o.name:<30}{o.split:<6}{o.surface:<8}{SHAPES[int(p['shape'])]:<6}"
                        f"{p['object_mass']:>8.3f}{mu:>8.3f}{size:>14}")
        return "\n".join(rows)


def _make(name: str, split: str, surface: str, shape: str, size_x: float, half_height: float,
          mass: float, object_friction: float, material: str, colour: tuple[float, ...],
          size_y: float | None = None) -> ObjectInfo:
    sy = size_x if shape == "puck" else float(size_y)
    mu = 0.5 * (SURFACE_FRICTION[surface] + object_friction)
    if mu * half_height > TIP_OVER_SAFETY * min(size_x, sy) + 1e-12:
        raise ValueError(f"object {name!r} would tip over (mu {mu:.2f} x half-height "
                         f"{half_height} > {TIP_OVER_SAFETY} x half-width {min(size_x, sy)})")
    params = {"object_mass": float(mass), "surface_friction": SURFACE_FRICTION[surface],
              "object_friction": float(object_friction), "damping": DAMPING,
              "shape": float(SHAPES.index(shape)), "size_x": float(size_x), "size_y": float(sy),
              "half_height": float(half_height), "material": material,
              "rgb": tuple(float(c) for c in colour)}
    return ObjectInfo(name, split, surface, 2.0 * float(half_height), params)


def build_catalogue(seed: int = 0) -> Catalogue:
    """The 42 objects: 27 train and 5 validation drawn from ``seed`` within the ranges above
    (table or cloth), then the 10 fixed test objects. Same seed, same catalogue."""
    rng = np.random.default_rng([int(seed), 42])
    objects: list[ObjectInfo] = []
    materials = sorted(MATERIALS)
    for split, n in (("train", N_TRAIN), ("val", N_VAL)):
        for k in range(n):
            shape = SHAPES[int(rng.integers(2))]
            material = materials[int(rng.integers(len(materials)))]
            surface = TRAIN_SURFACES[int(rng.integers(len(TRAIN_SURFACES)))]
            rng_m = MATERIALS[material]
            fr = float(rng.uniform(*rng_m["friction"]))
            mass = float(rng.uniform(*rng_m["mass"]))
            sizes = SIZE_RANGE[shape]
            sx = float(rng.uniform(*sizes["size_x"]))
            sy = float(rng.uniform(*sizes["size_y"])) if shape == "box" else sx
            hh = float(rng.uniform(*sizes["half_height"]))
            mu = 0.5 * (SURFACE_FRICTION[surface] + fr)
            hh = min(hh, TIP_OVER_SAFETY * min(sx, sy) / mu)  # never a tipping object
            colour = BODY_COLOURS[int(rng.integers(len(BODY_COLOURS)))]
            prefix = "" if surface == "table" else f"{surface}_"
            name = f"{prefix}{material}_{shape}_{split}{k:02d}"
            objects.append(_make(name, split, surface, shape, sx, hh, mass, fr, material,
                                 colour, size_y=sy))
    for i, spec in enumerate(TEST_OBJECTS):
        spec = dict(spec)
        objects.append(_make(split="test", colour=BODY_COLOURS[i % len(BODY_COLOURS)], **spec))
    return Catalogue(int(seed), tuple(objects))
