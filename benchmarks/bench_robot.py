"""Collection time of the simulated robot: 42 objects x 20 slides, camera on versus camera off.

    python benchmarks/bench_robot.py                 # both, full catalogue (the issue's bound)
    python benchmarks/bench_robot.py --objects 6     # a quick look

Each run is the real collection (``iida_lite.robot.collect``): feasible velocities measured per
object (one batched simulation each), then the slides, written to a temporary log. Camera on,
every slide's positions come from rendered 640 x 480 frames through the ArUco calibration and
blob detection; camera off, from the simulator. Prints wall time, slides per second, frames
rendered and the ratio camera-on / camera-off. The issue's bound: camera-on under 5 minutes on
2 cores.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from iida_lite.robot.collect import collect
from iida_lite.robot.log import read_log
from iida_lite.robot.sim import SimSliderRobot


def run(use_camera: bool, n_objects: int, n_slides: int, folder: Path) -> dict:
    """One collection; returns wall time (s), ok slides, attempts and frames rendered."""
    robot = SimSliderRobot(seed=0, preset="realistic", use_camera=use_camera)
    log = folder / f"bench-camera-{'on' if use_camera else 'off'}.jsonl"
    start = time.perf_counter()
    with robot:
        objs = list(robot.catalogue.objects)[:n_objects]
        collect(robot, objs, n_slides=n_slides, log_path=log, seed=0, command="bench")
        renders = robot.camera.renders if robot.camera is not None else 0
    wall = time.perf_counter() - start
    c = read_log(log)
    return {"wall_s": wall, "ok": len(c.completed_slides()), "attempts": len(c.of_type("intent")),
            "renders": renders}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", type=int, default=42)
    ap.add_argument("--slides", type=int, default=20)
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores, MUJOCO_GL={os.environ.get('MUJOCO_GL')}")
    with tempfile.TemporaryDirectory() as tmp:
        res = {}
        for cam in (False, True):
            r = run(cam, args.objects, args.slides, Path(tmp))
            res[cam] = r
            print(f"camera {'on ' if cam else 'off'}: {r['wall_s']:7.1f} s for {r['ok']} ok slides "
                  f"({r['attempts']} attempts, {r['ok'] / r['wall_s']:.1f} slides/s, "
                  f"{r['renders']} frames rendered)")
    ratio = res[True]["wall_s"] / res[False]["wall_s"]
    print(f"ratio camera-on / camera-off: {ratio:.1f}")
    bound = 300.0
    verdict = "within" if res[True]["wall_s"] < bound else "OVER"
    print(f"camera-on {res[True]['wall_s']:.1f} s: {verdict} the {bound:.0f} s bound")


if __name__ == "__main__":
    main()
