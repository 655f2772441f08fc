"""``python -m iida_lite robot calibrate|calibrate-table|dry-run|collect --robot sim|ur ...``

    python -m iida_lite robot calibrate --robot sim      # writes results/calibration-sim.json
    python -m iida_lite robot calibrate-camera --robot ur --camera-index 0 --out intrinsics.json
    python -m iida_lite robot calibrate-table --robot ur --host 192.168.1.10 --out cell.json
    python -m iida_lite robot dry-run --robot sim --object green_cup --angle 1.57 --velocity 0.8
    python -m iida_lite robot collect --robot sim --log my_slides.jsonl
    python -m iida_lite robot collect --robot ur --host 192.168.1.10 --objects green_cup \\
        --calibration calibration.json --log my_slides.jsonl

``calibrate-camera`` measures the camera's intrinsics and lens distortion from views of the
ChArUco board (``iida_lite.robot.intrinsics``; ``--robot sim`` runs it on simulated views of a
known lens and prints what it recovered); pass the file to later UR commands with
``--intrinsics`` and every frame is undistorted before detection. ``calibrate-table`` measures
a real cell's table-to-robot transform by touching the marker
centres with the TCP (``iida_lite.robot.cell``; it reads poses and never moves the arm); pass
the file to every later UR command with ``--cell``. ``collect`` resumes when its log exists
(rerun the same command after a crash or Ctrl-C).
On ``--robot ur`` the objects are the catalogue's names, surfaces and heights (no physics), and
the first motion asks for confirmation.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from iida_lite.paths import results_dir
from iida_lite.robot.contract import IIDARobotError, ObjectInfo, SliderRobot


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``robot`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser("robot", help="robot sliding: calibrate the camera, dry-run or "
                                            "collect slides on the simulated or a UR arm",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=["calibrate", "calibrate-camera", "calibrate-table",
                                      "dry-run", "collect"])
    p.add_argument("--robot", choices=["sim", "ur"], default="sim")
    p.add_argument("--host", default="192.168.1.10", help="UR: the robot's IP address")
    p.add_argument("--camera-index", type=int, default=0, help="UR: OpenCV camera index")
    p.add_argument("--calibration", default=None, help="UR: calibration JSON to use")
    p.add_argument("--intrinsics", default=None,
                   help="UR: camera intrinsics measured by calibrate-camera (JSON)")
    p.add_argument("--views", type=int, default=12, help="calibrate-camera: views of the board")
    p.add_argument("--tcp-offset", type=float, nargs=6, default=None,
                   metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
                   help="UR: the slider's TCP as set on the pendant (m, rad; default zeros)")
    p.add_argument("--payload-kg", type=float, default=None,
                   help="UR: the tool's mass as set on the pendant, kg (default 0)")
    p.add_argument("--cell", default=None,
                   help="UR: the table-to-robot transform measured by calibrate-table (JSON)")
    p.add_argument("--camera-xyz", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="UR: measured camera centre in the table frame, m (for the parallax "
                        "correction of objects' heights)")
    p.add_argument("--out", default=None,
                   help="calibrate: where to write it (default: results/calibration-<robot>.json)")
    p.add_argument("--preset", choices=["clean", "realistic", "paper"], default=None,
                   help="sim: noise preset (default: the task version's own, "
                        "catalogue.TaskSpec.default_preset)")
    p.add_argument("--task-version", type=int, default=None, choices=[1, 2],
                   help="sim: the task version (catalogue.TASKS; default: the course's, "
                        "catalogue.TASK_VERSION)")
    p.add_argument("--no-camera", action="store_true", help="sim: read positions from the "
                   "simulator instead of rendered frames")
    p.add_argument("--robot-seed", type=int, default=0, help="sim: noise seed")
    p.add_argument("--catalogue-seed", type=int, default=0)
    p.add_argument("--objects", nargs="*", default=None, help="object names (default: all)")
    p.add_argument("--splits", nargs="*", default=None, choices=["train", "val", "test"])
    p.add_argument("--object", default=None, help="dry-run: the object (default: the first)")
    p.add_argument("--angle", type=float, default=None, help="dry-run: push angle, rad")
    p.add_argument("--velocity", type=float, default=None, help="dry-run: velocity, m/s")
    p.add_argument("--log", default="slides.jsonl",
                   help="collect: the JSONL log (resumed); dry-run: where to read the object's "
                        "measured velocity bounds")
    p.add_argument("--n-slides", type=int, default=20)
    p.add_argument("--seed", type=int, default=0, help="collect: action seed")
    p.add_argument("--frames-dir", default=None, help="collect: save start/end PNGs there")
    p.add_argument("--independent-slides", action="store_true",
                   help="collect (sim): every slide from a fresh start with its own noise "
                        "key, so a resumed collection equals an uninterrupted one bit for bit")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=main)
    return p


def _objects(args: argparse.Namespace) -> list[ObjectInfo]:
    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.catalogue import build_catalogue

    catalogue = build_catalogue(args.catalogue_seed)
    objs = list(catalogue.objects)
    if args.splits:
        objs = [o for o in objs if o.split in args.splits]
    if args.objects:
        objs = [catalogue.get(n) for n in args.objects]
    if args.robot == "ur":  # a real object: name, split, surface and height only
        objs = [ObjectInfo(o.name, o.split, o.surface, o.height) for o in objs]
    return objs


def _make(args: argparse.Namespace, dry_run: bool) -> SliderRobot:
    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.factory import make_robot

    if args.robot == "sim":
        return make_robot("sim", seed=args.robot_seed, preset=args.preset,
                          task_version=args.task_version, use_camera=not args.no_camera,
                          catalogue_seed=args.catalogue_seed,
                          keep_frames=bool(getattr(args, "frames_dir", None)), dry_run=dry_run)
    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.ur import URConfig
    from iida_lite.robot.vision import Calibration

    cal = Calibration.load(args.calibration) if args.calibration else None
    intrinsics = None
    if getattr(args, "intrinsics", None):
        # lazy: a robot command loads only the backend and vision code it needs
        from iida_lite.robot.intrinsics import Intrinsics

        intrinsics = Intrinsics.load(args.intrinsics)
    fields: dict[str, Any] = {"host": args.host}
    if getattr(args, "tcp_offset", None) is not None:
        fields["tcp_offset"] = tuple(args.tcp_offset)
    if getattr(args, "payload_kg", None) is not None:
        fields["payload_kg"] = float(args.payload_kg)
    if args.cell:
        # lazy: a robot command loads only the backend and vision code it needs
        from iida_lite.robot.cell import load_base_from_table

        fields["base_from_table"] = load_base_from_table(args.cell)
    config = URConfig(**fields)
    return make_robot("ur", config=config, camera_index=args.camera_index,
                      calibration=cal, camera_xyz=args.camera_xyz, intrinsics=intrinsics,
                      dry_run=dry_run)


def _calibrate(args: argparse.Namespace) -> int:
    args.calibration = None  # calibrate afresh
    with _make(args, dry_run=True) as robot:
        cal = robot.calibration
        out = args.out or results_dir() / f"calibration-{args.robot}.json"
        cal.save(out)
    cam = "unknown" if cal.camera_xyz is None else [round(float(v), 4) for v in cal.camera_xyz]
    print(f"calibration: RMS {1000 * cal.rms_m:.2f} mm over {4 * len(cal.layout.ids)} marker "
          f"corners, image {cal.image_size}, camera at {cam} m -> {out}")
    return 0


def _calibrate_camera(args: argparse.Namespace) -> int:
    import numpy as np

    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot import intrinsics as intr
    from iida_lite.robot.vision import OpenCVCamera

    if args.views < intr.MIN_VIEWS:
        raise ValueError(f"--views must be at least {intr.MIN_VIEWS}; got {args.views}")
    truth = None
    if args.robot == "sim":  # a dry run of the procedure on a simulated lens of known truth
        k = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
        truth = (k, np.array([-0.25, 0.08, 0.0, 0.0, 0.0]))
        frames = intr.synthetic_views(*truth, n=args.views)
    else:
        camera = OpenCVCamera(args.camera_index)
        frames = []
        try:
            for i in range(args.views):
                input(f"View {i + 1}/{args.views}: hold the printed ChArUco board in view, tilted "
                      "differently from the last view, then press Enter ")
                frames.append(camera.grab())
        finally:
            camera.close()
    found = intr.calibrate_intrinsics(frames)
    out = found.save(args.out or results_dir() / f"intrinsics-{args.robot}.json")
    k = found.k
    print(f"camera intrinsics from {found.n_views} views: fx {k[0, 0]:.1f} px, fy {k[1, 1]:.1f} "
          f"px, centre ({k[0, 2]:.1f}, {k[1, 2]:.1f}) px, k1 {found.dist[0]:.3f}, RMS "
          f"reprojection {found.rms_px:.2f} px -> {out}")
    if truth is not None:
        print(f"simulated lens: fx {truth[0][0, 0]:.1f} px, centre ({truth[0][0, 2]:.1f}, "
              f"{truth[0][1, 2]:.1f}) px, k1 {truth[1][0]:.3f}")
    return 0


def _calibrate_table(args: argparse.Namespace) -> int:
    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.cell import CellCalibration, touch_points
    from iida_lite.robot.contract import RobotConnectionError

    if args.robot != "ur":
        raise ValueError("calibrate-table measures a real cell's table-to-robot transform: use "
                         "--robot ur (the simulated arm has no base frame; tests run the "
                         "command against fake ur_rtde modules)")
    try:
        import rtde_receive
    except ImportError:
        raise RobotConnectionError("ur_rtde is not installed", "pip install 'iida-lite[ur]'"
                                   ) from None
    try:
        receive = rtde_receive.RTDEReceiveInterface(args.host)
    except RuntimeError as err:
        raise RobotConnectionError(f"RTDE receive to {args.host} failed: {err}",
                                   "check the robot's IP address and network") from None
    try:
        table, base = touch_points(receive.getActualTCPPose)
    finally:
        receive.disconnect()
    cell = CellCalibration.fit(table, base)
    out = cell.save(args.out or results_dir() / "cell-ur.json")
    per = ", ".join(f"{1000 * r:.1f}" for r in cell.residuals_m)
    print(f"table-to-robot transform from {len(table)} touched points: RMS residual "
          f"{1000 * cell.rms_m:.2f} mm (per point: {per} mm) -> {out}; pass --cell {out}")
    return 0


def _dry_run(args: argparse.Namespace) -> int:
    import numpy as np

    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.contract import SlideAction

    objs = _objects(args)
    if args.object is not None and args.object not in [o.name for o in objs]:
        raise ValueError(f"--object {args.object!r} is not among the objects of this run; "
                         f"allowed: {[o.name for o in objs]}")
    obj = next(o for o in objs if o.name == args.object) if args.object else objs[0]
    with _make(args, dry_run=True) as robot:
        robot.set_object(obj)
        where = _measured_limits(robot, args)
        lim = robot.limits
        angle = args.angle if args.angle is not None else 0.5 * (lim.angle_min + lim.angle_max)
        vel = args.velocity if args.velocity is not None else lim.v_min
        res = robot.slide(SlideAction(angle, vel))
        plan = res.meta["plan"]
        print(f"{obj.name}: object at {np.round(res.start_xy, 4).tolist()} m; push from "
              f"{np.round(plan['start_xy'], 4).tolist()} to {np.round(plan['end_xy'], 4).tolist()}"
              f" m at {vel:.3f} m/s (peak {plan['peak_speed']:.3f} m/s, "
              f"{plan['push_duration_s']:.3f} s): valid within {where}, status {res.status}, "
              f"motions {robot.motion_count}")
        if robot.name == "ur":
            print("a dry run has no control interface: the arm's own safety limits, inverse "
                  "kinematics, TCP offset and payload are checked when collect connects")
    return 0


def _measured_limits(robot: SliderRobot, args: argparse.Namespace) -> str:
    """Give the robot its object's measured velocity bounds: from ``--log`` when it has them,
    else (simulated arm) measured now with ``collect.feasible_bounds``; a real arm without a
    log's bounds keeps the task-wide limits. Returns which, for the printed line."""
    from pathlib import Path

    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.collect import feasible_bounds, limits_from_bounds, robot_task
    from iida_lite.robot.log import read_log

    name = robot.object.name
    log = Path(args.log) if args.log else None
    if log is not None and log.is_file():
        contents = read_log(log)
        logged, mine = contents.header.get("task_version"), robot_task(robot).version
        if logged is not None and logged != mine:
            raise ValueError(f"{log} holds slides of task version {logged}, and this arm runs "
                             f"version {mine}: its bounds are another task's; pass "
                             f"--task-version {logged} or a log of version {mine}")
        known = contents.bounds().get(name)
        if known is not None:
            robot.set_limits(limits_from_bounds(robot.base_limits, known))
            return f"{name}'s measured bounds in {log}"
    if robot.name == "sim":
        robot.set_limits(limits_from_bounds(robot.base_limits, feasible_bounds(robot)))
        return f"{name}'s bounds measured now"
    return f"the task-wide limits (no measured bounds of {name} in {log})"


def _collect(args: argparse.Namespace) -> int:
    # lazy: a robot command loads only the backend and vision code it needs
    from iida_lite.robot.collect import CollectConfig, collect, print_progress
    from iida_lite.robot.log import read_log

    objs = _objects(args)
    command = getattr(args, "command_line", "")  # set by iida_lite.__main__.main
    with _make(args, dry_run=False) as robot:
        path = collect(robot, objs, n_slides=args.n_slides, log_path=args.log, seed=args.seed,
                       command=command, frames_dir=args.frames_dir,
                       config=CollectConfig(independent_slides=args.independent_slides),
                       progress=None if args.quiet else print_progress)
    counts = read_log(path).ok_counts()
    print(f"{path}: {sum(counts.values())} ok slides of {len(counts)} objects")
    return 0


def main(args: argparse.Namespace) -> int:
    """Run ``robot calibrate|dry-run|collect``; robot errors print and return 2."""
    try:
        return {"calibrate": _calibrate, "calibrate-camera": _calibrate_camera,
                "calibrate-table": _calibrate_table,
                "dry-run": _dry_run, "collect": _collect}[args.action](args)
    except IIDARobotError as err:
        print(f"robot error: {type(err).__name__}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        log = getattr(args, "log", None)
        where = (f" The log {log} keeps every finished slide (an unfinished one is not data); "
                 "rerun the same command to resume." if args.action == "collect" and log
                 else "")
        print(f"interrupted (Ctrl-C): the arm was stopped.{where}", file=sys.stderr)
        return 130
