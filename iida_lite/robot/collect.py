"""Slide collection as in the paper's appendix: feasible velocities first, then uniform actions.

For every object, ``feasible_bounds`` measures the minimum and the maximum feasible velocity:
test slides at ``n_velocities`` speeds from ``V_FLOOR`` to ``V_CEIL`` and ``n_angles`` angles
across the angle interval, each from the corner of the start region that is worst for that
angle. The minimum is the slowest speed that moves the object at least ``MIN_DISPLACEMENT`` at
every angle; the maximum, per angle, is the fastest speed below which every slide stayed at rest
``FEASIBLE_MARGIN`` inside the table; the velocity bound is then linear between these angles
(``SlideLimits.v_max``) so that objects stay on the table. On the simulated arm the test slides
are one batched simulation (``SimSliderRobot.probe``); on a real arm they are real slides.

``collect`` then slides every object ``n_slides`` times with actions drawn uniformly inside its
bounds, writing the append-only log of ``iida_lite.robot.log``: an ``intent`` line before any
motion, a ``result`` line after. Rerunning the same command resumes: objects already complete are
skipped, measured bounds are reused, and the action of the k-th slide of an object depends only
on (seed, object, k, attempt), so a resumed collection neither loses nor repeats a slide.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import warnings
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.checks import ArgumentError, count, file, folder
from iida_lite.checks import seed as check_seed
from iida_lite.robot import catalogue as cat
from iida_lite.robot.contract import (
    DetectionError,
    IIDARobotError,
    ObjectInfo,
    SlideAction,
    SlideLimits,
    SliderRobot,
)
from iida_lite.robot.log import LogError, SlideLog, new_uuid, utc_now


@dataclass(frozen=True)
class CollectConfig:
    """How a collection runs.

    Attributes:
        n_slides: ``ok`` slides per object (the paper: 20).
        seed: seeds the actions (and nothing else: the arm has its own seed).
        n_velocities, n_angles: the grid of test slides of ``feasible_bounds``.
        min_displacement, margin, start_region: see ``catalogue.TaskSpec`` (None: the arm's
            task's, ``collect`` fills them in before it writes the log header).
        max_attempts: give up an object after this many slides per requested slide.
        independent_slides: make every slide a pure function of (robot seed, object, slide
            index, attempt): before each slide the arm's noise streams restart from that key
            (``reseed``, the simulated arm only) and the object is put back at a random start
            drawn from them, instead of starting where the last slide left it. A collection
            interrupted anywhere (even by SIGKILL) and resumed then equals an uninterrupted one
            bit for bit: a slide cut off before its result is run again under the same key.
            Off by default, so that the shipped log's own command still reproduces it.
    """

    n_slides: int = 20
    seed: int = 0
    n_velocities: int = 12
    n_angles: int = 3
    min_displacement: float | None = None
    margin: float | None = None
    start_region: tuple[float, float, float, float] | None = None
    max_attempts: int = 3
    independent_slides: bool = False

    def __post_init__(self) -> None:
        for name in ("n_slides", "n_angles", "max_attempts"):
            count(f"CollectConfig.{name}", getattr(self, name))
        if count("CollectConfig.n_velocities", self.n_velocities) < 2:
            raise ArgumentError(f"CollectConfig.n_velocities must be an int >= 2 (a lowest and a "
                                f"highest test speed); got {self.n_velocities!r}")
        check_seed("CollectConfig.seed", self.seed)

    def for_task(self, spec: cat.TaskSpec) -> CollectConfig:
        """This configuration with the unset task settings taken from ``spec``."""
        fill = {"min_displacement": spec.min_displacement, "margin": spec.feasible_margin,
                "start_region": tuple(spec.start_region)}
        return CollectConfig(**{**asdict(self), **{k: v for k, v in fill.items()
                                                    if getattr(self, k) is None}})


def robot_task(robot: SliderRobot) -> cat.TaskSpec:
    """The task an arm runs: its ``spec`` (the simulated arm's version) or the course's."""
    spec = getattr(robot, "spec", None)
    return spec if isinstance(spec, cat.TaskSpec) else cat.task_spec()


def _worst_start(region: Sequence[float], angle: float) -> np.ndarray:
    """The corner of ``region`` farthest along the push direction."""
    x0, x1, y0, y1 = region
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return corners[np.argmax(corners @ np.array([math.cos(angle), math.sin(angle)]))]


def feasible_bounds(robot: SliderRobot, config: CollectConfig = CollectConfig()
                    ) -> dict[str, Any]:
    """Measure the current object's feasible velocities (see the module docstring).

    Returns ``{"v_min": float, "angles": [...], "v_max": [...]}`` (m/s, rad). Raises
    ``IIDARobotError`` if no speed is feasible at some angle.
    """
    config = config.for_task(robot_task(robot))
    base = robot.base_limits
    top = max(base.v_max_values)
    speeds = np.linspace(base.v_min, top, config.n_velocities)
    angles = (np.array([0.5 * (base.angle_min + base.angle_max)]) if config.n_angles == 1
              else np.linspace(base.angle_min, base.angle_max, config.n_angles))
    x0, x1, y0, y1 = base.table_bounds
    m = config.margin
    inner = (x0 + m, x1 - m, y0 + m, y1 - m)
    moved_enough = np.ones(len(speeds), dtype=bool)
    v_max = []
    for angle in angles:
        start = _worst_start(config.start_region, angle)
        acts = np.stack([np.full(len(speeds), angle), speeds], axis=-1)
        ends = robot.probe(start, acts)
        inside = np.array([np.all(np.isfinite(e)) and inner[0] <= e[0] <= inner[1]
                           and inner[2] <= e[1] <= inner[3] for e in ends])
        dist = np.linalg.norm(np.nan_to_num(ends - start, nan=np.inf), axis=1)
        moved_enough &= dist >= config.min_displacement
        ok_prefix = np.cumprod(inside).astype(bool)  # every slower slide stayed on the table
        if not ok_prefix.any():
            raise IIDARobotError(f"object {robot.object.name if robot.object else '?'}: even "
                                 f"{speeds[0]:.3f} m/s at angle {angle:.3f} rad leaves the table")
        v_max.append(float(speeds[np.flatnonzero(ok_prefix)[-1]]))
    feasible_min = np.flatnonzero(moved_enough & (speeds <= min(v_max) + 1e-12))
    if len(feasible_min):
        v_min = float(speeds[feasible_min[0]])
    else:  # nothing moves it far enough while staying on: take the fastest safe speed
        v_min = float(min(v_max))
        warnings.warn(f"object {robot.object.name if robot.object else '?'}: no speed moves it "
                      f"{config.min_displacement} m; its velocity range collapses to "
                      f"{v_min:.3f} m/s", stacklevel=2)
    return {"v_min": v_min, "angles": [float(a) for a in angles], "v_max": v_max}


def limits_from_bounds(base: SlideLimits, bounds: Mapping[str, Any]) -> SlideLimits:
    """``base`` with an object's measured velocity bounds."""
    v_max = [max(v, bounds["v_min"]) for v in bounds["v_max"]]
    return base.with_velocity_bounds(bounds["v_min"], bounds["angles"], v_max)


def _in_region(region: Sequence[float], xy: np.ndarray) -> bool:
    x0, x1, y0, y1 = region
    return bool(np.all(np.isfinite(xy)) and x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1)


def _action_rng(seed: int, name: str, k: int, attempt: int) -> np.random.Generator:
    key = [int(b) for b in name.encode()]
    return np.random.default_rng([int(seed), k, attempt, *key])


def collect(robot: SliderRobot, objects: Sequence[ObjectInfo], n_slides: int = 20,
            log_path: str | Path = "slides.jsonl", seed: int = 0, command: str = "",
            config: CollectConfig | None = None, frames_dir: str | Path | None = None,
            progress: Callable[[str], None] | None = None) -> Path:
    """Collect ``n_slides`` ``ok`` slides of every object into the log at ``log_path``
    (created, or resumed if it exists). The robot must be connected.

    Args:
        robot: a connected arm.
        objects: the objects, in order (their names must be unique).
        n_slides, seed: override ``config.n_slides`` and ``config.seed``.
        command: the command line that runs this (recorded in the log).
        frames_dir: save ``<uuid>_start.png`` / ``<uuid>_end.png`` there (frames are never in
            the log itself).
        progress: called with one line per slide (e.g. ``print``).

    Returns the log path. A ``KeyboardInterrupt`` or a robot fault propagates (the robot's
    context manager stops it); rerun the same command to resume. A resume with other settings
    (``resume_settings``: another preset, robot seed, action seed, noise, limits...) is refused
    with ``LogError`` naming them, before anything is written; so is a log another process is
    writing (``LogLockedError``).
    """
    # every argument is checked before anything is written or moved
    n_slides = count("n_slides", n_slides)  # 1.9 is refused, not truncated to 1 slide
    seed = check_seed("seed", seed)
    log_path = file("log_path", log_path)
    if frames_dir is not None:
        frames_dir = folder("frames_dir", frames_dir)  # an existing file is refused
    if config is not None and not isinstance(config, CollectConfig):
        raise ArgumentError(f"config must be a CollectConfig or None; got {config!r}")
    cfg = config or CollectConfig()
    spec = robot_task(robot)
    cfg = CollectConfig(**{**asdict(cfg), "n_slides": n_slides, "seed": seed}).for_task(spec)
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise ValueError(f"object names must be unique, got {names}")
    if not objects:
        raise ValueError("collect needs at least one object")
    robot._require_connected("collect()")
    if cfg.independent_slides and not callable(getattr(robot, "reseed", None)):
        raise ValueError(f"independent_slides needs an arm whose noise can be reseeded per "
                         f"slide (the simulated one); {robot.name!r} cannot")
    header = {"robot": robot.describe(), "collect": asdict(cfg), "objects": names,
              "task_version": spec.version}
    if frames_dir is not None:
        frames_dir.mkdir(parents=True, exist_ok=True)

    def same_settings(old: dict[str, Any]) -> None:
        if old.get("objects") not in (None, names):
            raise LogError(f"{log_path} was started for objects {old['objects']}; this run "
                           f"asks for {names}: use another log path")
        was, now = resume_settings(old), resume_settings(header)
        differ = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
        if differ:
            raise LogError(f"{log_path} was collected with other settings than this run's: "
                           + "; ".join(f"{k}: {was.get(k)!r} in the log, {now.get(k)!r} now"
                                       for k in differ)
                           + ". Resume with the log's settings, or use another --log")

    with SlideLog.open(log_path, header, command=command, check=same_settings) as log:
        done = log.contents.ok_counts()
        attempts = log.contents.attempts()
        known = log.contents.bounds()
        for obj in objects:
            n_obj = spec.n_slides(obj.name, cfg.n_slides)  # fewer where the paper had fewer
            if done.get(obj.name, 0) >= n_obj:
                continue
            _collect_object(robot, obj, dataclasses.replace(cfg, n_slides=n_obj), log, done,
                            attempts, known, frames_dir, progress)
    return Path(log_path)


#: Robot-description fields that may differ between runs of one collection: the camera's
#: calibration is measured anew at every connect; a dry run never collects; a UR arm's address
#: and connection retries say how it was reached, not what a slide does.
_VOLATILE_ROBOT = ("calibration", "dry_run", "host")
_VOLATILE_CONFIG = ("host", "connect_retries", "retry_wait_s", "poll_s")


def resume_settings(header: Mapping[str, Any]) -> dict[str, Any]:
    """What must be equal for a run to resume a log (``collect``): every field of the robot's
    description but ``_VOLATILE_ROBOT`` (backend, preset, seeds, noise, limits, ...), every
    collection setting but ``n_slides`` (a resume may extend the collection), the task
    version. Flat ``{"robot.preset": ..., "collect.seed": ...}``."""
    out: dict[str, Any] = {"task_version": header.get("task_version")}
    for k, v in dict(header.get("robot") or {}).items():
        if k == "config" and isinstance(v, Mapping):  # the UR cell, field by field
            out.update({f"robot.config.{c}": w for c, w in v.items()
                        if c not in _VOLATILE_CONFIG})
        elif k not in _VOLATILE_ROBOT:
            out[f"robot.{k}"] = v
    # a setting added after a log was made takes its default there (the log was made with it)
    version = header.get("task_version")
    base = CollectConfig().for_task(cat.task_spec(version if version in cat.TASKS else None))
    for k, v in {**asdict(base), **dict(header.get("collect") or {})}.items():
        if k != "n_slides":
            out[f"collect.{k}"] = v
    return json.loads(json.dumps(out, default=str))


def _collect_object(robot: SliderRobot, obj: ObjectInfo, cfg: CollectConfig, log: SlideLog,
                    done: dict[str, int], attempts: dict[str, int],
                    known: Mapping[str, Any], frames_dir: str | Path | None,
                    progress: Callable[[str], None] | None) -> None:
    robot.set_object(obj)
    if obj.name not in log.contents.objects():
        log.append({"type": "object", **obj.to_dict()})
    if obj.name in known:
        bounds = {k: known[obj.name][k] for k in ("v_min", "angles", "v_max")}
    else:
        bounds = feasible_bounds(robot, cfg)
        log.append({"type": "bounds", "time": utc_now(), "object": obj.name, **bounds})
    robot.set_limits(limits_from_bounds(robot.base_limits, bounds))
    k = done.get(obj.name, 0)
    tries = attempts.get(obj.name, 0)
    if cfg.independent_slides:  # a slide cut off before its outcome is run again, same key
        cut = [r for r in log.contents.interrupted() if r["object"] == obj.name]
        if cut and cut[-1]["index"] == k:
            tries = int(cut[-1]["attempt"])
    while k < cfg.n_slides:
        if tries >= cfg.max_attempts * cfg.n_slides:
            warnings.warn(f"{obj.name}: giving up after {tries} attempts with {k} ok slides",
                          stacklevel=2)
            return
        if cfg.independent_slides:
            robot.reseed(zlib.crc32(obj.name.encode()), k, tries)
            robot.reset_object(None)
            xy = robot.observe_object()
        else:
            try:
                xy = robot.observe_object()
            except DetectionError:
                xy = np.full(2, np.nan)
            if not _in_region(cfg.start_region, xy):
                robot.reset_object(None)
                xy = robot.observe_object()
        rng = _action_rng(cfg.seed, obj.name, k, tries)
        action = SlideAction(*robot.limits.sample(1, rng)[0])
        plan = robot.plan(action, object_xy=xy)  # validates: raises before any motion or line
        uid = new_uuid()
        log.append({"type": "intent", "uuid": uid, "time": utc_now(), "backend": robot.name,
                    "object": obj.name, "surface": obj.surface, "index": k, "attempt": tries,
                    "action": {"angle": action.angle, "velocity": action.velocity},
                    "plan": plan.to_dict()})
        tries += 1
        try:
            res = robot.slide(action)
        except IIDARobotError as exc:
            log.append({"type": "error", "uuid": uid, "time": utc_now(),
                        "error": f"{type(exc).__name__}: {exc}"})
            raise
        images = []
        if frames_dir is not None and res.frames is not None:
            images = _save_frames(Path(frames_dir), uid, res.frames)
        meta = {k2: v for k2, v in res.meta.items() if k2 != "plan"}
        log.append({"type": "result", "uuid": uid, "time": utc_now(), "status": res.status,
                    "start_xy": res.start_xy.tolist(), "end_xy": res.end_xy.tolist(),
                    "commanded_speed": res.commanded_speed,
                    "achieved_speed": res.achieved_speed, "duration_s": res.duration_s,
                    "images": images, "error": meta.pop("detection_error", None), "meta": meta})
        if res.status == "ok":
            k += 1
            done[obj.name] = k
        if progress:
            progress(f"{obj.name} {k}/{cfg.n_slides}: {res.status} a=({action.angle:.3f} rad, "
                     f"{action.velocity:.3f} m/s) {np.round(res.start_xy, 3).tolist()} -> "
                     f"{np.round(res.end_xy, 3).tolist()}")


def _save_frames(folder: Path, uid: str, frames: tuple[np.ndarray, np.ndarray]) -> list[str]:
    import cv2

    names = []
    for tag, frame in zip(("start", "end"), frames, strict=True):
        if frame is None:
            continue
        name = f"{uid}_{tag}.png"
        cv2.imwrite(str(folder / name), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        names.append(name)
    return names


def print_progress(line: str) -> None:
    """A ``progress`` callback that prints to stderr."""
    print(line, file=sys.stderr, flush=True)
