"""The append-only slide log: resume after SIGKILL and Ctrl-C, refusals, the data-set loader,
and the robot CLI."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from iida_lite.robot import catalogue as cat
from iida_lite.robot.collect import collect
from iida_lite.robot.log import LogError, SlideLog, read_log
from iida_lite.robot.sim import SimSliderRobot

ROOT = Path(__file__).resolve().parent.parent
OBJECTS = ("green_cup", "sponge", "first_aid")
N = 4

CHILD = textwrap.dedent("""
    import os, signal, sys
    from iida_lite.robot.collect import collect
    from iida_lite.robot.log import SlideLog
    from iida_lite.robot.sim import SimSliderRobot

    from iida_lite.robot.collect import CollectConfig

    log_path, kill_at = sys.argv[1], int(sys.argv[2])
    independent = len(sys.argv) > 3 and sys.argv[3] == "independent"
    written = [0]
    original = SlideLog._write_raw

    def dying_write(self, data):
        written[0] += 1
        if written[0] == kill_at:  # half a line reaches the disk, then SIGKILL
            original(self, data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        original(self, data)

    SlideLog._write_raw = dying_write
    robot = SimSliderRobot(seed=0, preset="realistic", use_camera=False)
    with robot:
        objs = [robot.catalogue.get(n) for n in {objects!r}]
        collect(robot, objs, n_slides={n}, log_path=log_path, seed=5, command="child",
                config=CollectConfig(independent_slides=independent))
""").format(objects=OBJECTS, n=N)


def run_collect(log_path, **kw):
    robot = SimSliderRobot(seed=0, preset="realistic", use_camera=False)
    with robot:
        objs = [robot.catalogue.get(n) for n in OBJECTS]
        return collect(robot, objs, n_slides=N, log_path=log_path, seed=5, command="test", **kw)


def ok_keys(path):
    c = read_log(path)
    return [(s["intent"]["object"], s["intent"]["index"]) for s in c.completed_slides()]


# Writes: object, bounds, then intent/result pairs: the 13th is an intent line of the second
# object, the 14th its result line.
@pytest.mark.parametrize("kill_at, n_interrupted", [(13, 0), (14, 1)])
def test_log_killed_mid_write_loads_every_complete_slide_and_resumes(tmp_path, kill_at,
                                                                     n_interrupted):
    log = tmp_path / "slides.jsonl"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-c", CHILD, str(log), str(kill_at)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr
    before = log.read_bytes()
    assert not before.endswith(b"\n")  # the last line really is cut
    with pytest.warns(UserWarning, match="cut off"):
        contents = read_log(log)
    complete = [json.loads(x) for x in before.split(b"\n")[:-1]]
    n_results = sum(r["type"] == "result" and r["status"] == "ok" for r in complete)
    assert len(contents.completed_slides()) == n_results > 0
    assert len(contents.interrupted()) == n_interrupted  # a slide whose result was cut

    from iida_lite.robot.dataset import log_to_dataset

    with pytest.warns(UserWarning):
        assert log_to_dataset(log).n_transitions == n_results

    with pytest.warns(UserWarning, match="cut off"):
        run_collect(log)
    after = log.read_bytes()
    assert after.startswith(before)  # appended, never rewritten
    keys = ok_keys(log)  # no warning now: the cut line is followed by its resume record
    assert sorted(keys) == sorted((o, k) for o in OBJECTS for k in range(N))  # none lost
    assert len(keys) == len(set(keys))  # none repeated
    ds = log_to_dataset(log)
    assert ds.n_envs == len(OBJECTS) and list(ds.env_counts()) == [N] * len(OBJECTS)
    assert ds.params is not None and ds.meta["object_names"] == list(OBJECTS)


def test_ctrl_c_during_collection_resumes_without_loss_or_repeat(tmp_path, monkeypatch):
    log = tmp_path / "slides.jsonl"
    calls = [0]
    original = SimSliderRobot._execute

    def interrupted(self, plan):
        calls[0] += 1
        if calls[0] == 6:
            raise KeyboardInterrupt
        return original(self, plan)

    monkeypatch.setattr(SimSliderRobot, "_execute", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_collect(log)
    first = ok_keys(log)
    assert len(first) == 5
    run_collect(log)
    keys = ok_keys(log)
    assert keys[:5] == first and len(keys) == len(set(keys)) == N * len(OBJECTS)
    assert run_collect(log) and ok_keys(log) == keys  # complete: a rerun adds nothing


def test_same_seed_gives_the_same_actions(tmp_path):
    run_collect(tmp_path / "a.jsonl")
    run_collect(tmp_path / "b.jsonl")

    def actions(p):
        return [s["intent"]["action"] for s in read_log(p).completed_slides()]

    assert actions(tmp_path / "a.jsonl") == actions(tmp_path / "b.jsonl")


def test_actions_stay_inside_the_measured_bounds(tmp_path):
    log = tmp_path / "s.jsonl"
    run_collect(log)
    c = read_log(log)
    bounds = c.bounds()
    base = cat.default_limits()
    for s in c.completed_slides():
        b = bounds[s["intent"]["object"]]
        a = s["intent"]["action"]
        assert base.angle_min <= a["angle"] <= base.angle_max
        assert b["v_min"] - 1e-12 <= a["velocity"] <= np.interp(a["angle"], b["angles"],
                                                                 b["v_max"]) + 1e-12


def test_corrupt_or_foreign_logs_are_refused(tmp_path):
    foreign = tmp_path / "foreign.jsonl"
    foreign.write_text('{"type": "header", "format": "someone-else"}\n')
    with pytest.raises(LogError, match="not a slide log of this course"):
        read_log(foreign)
    with pytest.raises(LogError):
        SlideLog.open(foreign, {})
    assert foreign.read_text() == '{"type": "header", "format": "someone-else"}\n'
    csv = tmp_path / "data.csv"
    csv.write_text("x,y\n1,2\n")
    with pytest.raises(LogError, match="not a slide log"):
        read_log(csv)

    good = tmp_path / "good.jsonl"
    run_collect(good)
    lines = good.read_text().splitlines(keepends=True)
    corrupt = tmp_path / "corrupt.jsonl"
    corrupt.write_text("".join(lines[:5] + ['{"type": "result", "uu\n'] + lines[5:]))
    with pytest.raises(LogError, match="line 6 is not valid JSON"):
        read_log(corrupt)
    orphan = tmp_path / "orphan.jsonl"
    orphan.write_text("".join(lines[:3] + ['{"type": "result", "uuid": "nope", "status": "ok"}\n']))
    with pytest.raises(LogError, match="no intent"):
        read_log(orphan)
    unknown = tmp_path / "unknown.jsonl"
    unknown.write_text("".join(lines[:3] + ['{"type": "party"}\n']))
    with pytest.raises(LogError, match="record type 'party'"):
        read_log(unknown)


def test_a_log_refuses_another_object_list(tmp_path):
    log = tmp_path / "s.jsonl"
    run_collect(log)
    robot = SimSliderRobot(use_camera=False)
    with robot, pytest.raises(ValueError, match="another log path"):
        collect(robot, [robot.catalogue.get("green_cup")], n_slides=1, log_path=log)


def test_cli_dry_run_and_collect(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-m", "iida_lite", "robot"]
    out = subprocess.run(cmd + ["dry-run", "--robot", "sim", "--no-camera", "--object",
                                "green_cup", "--angle", "1.5", "--velocity", "0.8"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "status dry_run, motions 0" in out.stdout
    assert "green_cup's bounds measured now" in out.stdout
    slow = subprocess.run(cmd + ["dry-run", "--robot", "sim", "--no-camera", "--object",
                                 "green_cup", "--velocity", "0.1", "--log",
                                 str(ROOT / "data" / "robot" / "sim_slides_v2.jsonl")],
                          env=env, capture_output=True, text=True, timeout=120)
    assert slow.returncode == 2 and "outside the allowed interval" in slow.stderr  # measured
    other = subprocess.run(cmd + ["dry-run", "--robot", "sim", "--no-camera", "--object",
                                  "green_cup", "--log",
                                  str(ROOT / "data" / "robot" / "sim_slides.jsonl")],
                           env=env, capture_output=True, text=True, timeout=120)
    assert other.returncode == 2 and "holds slides of task version 1" in other.stderr
    unknown = subprocess.run(cmd + ["dry-run", "--robot", "sim", "--no-camera", "--object",
                                    "nosuch"], env=env, capture_output=True, text=True,
                             timeout=120)
    assert unknown.returncode == 2 and "'nosuch' is not among the objects" in unknown.stderr
    bad = subprocess.run(cmd + ["dry-run", "--robot", "sim", "--no-camera", "--angle", "3.1"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "ActionOutOfBoundsError" in bad.stderr
    log = tmp_path / "cli.jsonl"
    res = subprocess.run(cmd + ["collect", "--robot", "sim", "--no-camera", "--objects",
                                "sponge", "--n-slides", "2", "--log", str(log), "--quiet"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    header = read_log(log).header
    assert header["command"].startswith("python -m iida_lite robot collect --robot sim")
    assert len(read_log(log).completed_slides()) == 2


def test_feasible_maximum_velocity_shrinks_where_the_table_ends():
    import dataclasses

    from iida_lite.robot.collect import CollectConfig, feasible_bounds

    # task v1, where no maximum binds on the full table (v2's binding speeds:
    # tests/test_robot_paper_task.py)
    base = cat.default_limits(1)
    short = dataclasses.replace(base, table_bounds=(-0.6, 0.6, -0.45, 0.2))  # a short table
    robot = SimSliderRobot(limits=short, preset="clean", use_camera=False, task_version=1)
    with robot:
        robot.set_object(robot.catalogue.get("tupperware_8oz"))  # the slickest test object
        b = feasible_bounds(robot, CollectConfig(n_angles=5))
        full = SimSliderRobot(preset="clean", use_camera=False, task_version=1)
        with full:
            full.set_object(full.catalogue.get("tupperware_8oz"))
            assert feasible_bounds(full, CollectConfig(n_angles=5))["v_max"] == [cat.V_CEIL] * 5
    assert max(b["v_max"]) < cat.V_CEIL
    assert b["v_max"][2] <= min(b["v_max"][0], b["v_max"][4])  # straight ahead is the shortest
    assert b["v_min"] <= min(b["v_max"])


def test_intent_is_on_disk_before_anything_moves(tmp_path, monkeypatch):
    log = tmp_path / "slides.jsonl"
    seen = []
    original = SimSliderRobot._execute

    def checking(self, plan):
        last = json.loads(log.read_bytes().splitlines()[-1])  # what a crash here would leave
        seen.append(last["type"])
        assert last["type"] == "intent" and last["plan"]["velocity"] == plan.velocity
        return original(self, plan)

    monkeypatch.setattr(SimSliderRobot, "_execute", checking)
    run_collect(log)
    assert seen == ["intent"] * (N * len(OBJECTS))


def test_the_shipped_collection_matches_the_frozen_task():
    """Task v1's log (the easy arm; v2's: tests/test_robot_paper_task.py) still matches the
    catalogue it was collected from."""
    from iida_lite.robot.dataset import ROBOT_LOGS, log_to_dataset

    path = ROOT / "data" / "robot" / "sim_slides.jsonl"
    assert ROBOT_LOGS[1] == path
    c = read_log(path)
    assert c.header["command"].startswith("python -m iida_lite robot collect --robot sim "
                                          "--preset realistic")
    assert c.header["task_version"] == 1
    assert c.header["robot"]["use_camera"] is True
    catalogue = cat.build_catalogue(c.header["robot"]["catalogue_seed"])
    logged = c.objects()
    for obj in catalogue.objects:  # a changed catalogue constant makes the shipped log stale
        rec = logged[obj.name]
        assert rec["split"] == obj.split and rec["surface"] == obj.surface
        assert rec["params"]["object_mass"] == obj.params["object_mass"]
        assert rec["params"]["object_friction"] == obj.params["object_friction"]
    counts = [log_to_dataset(path, splits=[s]).env_counts() for s in ("train", "val", "test")]
    assert [len(x) for x in counts] == [27, 5, 10]
    assert all((x == 20).all() for x in counts)


# ------------------------------------------------------------------ one writer per log
def test_a_second_writer_is_refused_at_once(tmp_path):
    """While one collector holds the log (in this process or another), a second one is
    refused before it reads or writes anything."""
    from iida_lite.robot.log import LogLockedError

    log = tmp_path / "s.jsonl"
    first = SlideLog.open(log, {"robot": {}}, command="first")
    try:
        with pytest.raises(LogLockedError, match="another process"):
            SlideLog.open(log, {"robot": {}}, command="second")
        holder = subprocess.run(
            [sys.executable, "-c", "import sys; from iida_lite.robot.log import SlideLog, "
             "LogLockedError\ntry:\n    SlideLog.open(sys.argv[1], {})\nexcept LogLockedError "
             "as e:\n    print(e); sys.exit(3)", str(log)],
            env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
            timeout=60)
        assert holder.returncode == 3 and "one collector per log" in holder.stdout
    finally:
        first.close()
    size = log.stat().st_size
    SlideLog.open(log, {"robot": {}}, command="third").close()  # free again once closed
    assert log.stat().st_size > size and len(read_log(log).of_type("resume")) == 1


def test_a_log_whose_last_record_lost_its_newline_resumes_readable(tmp_path):
    log = tmp_path / "s.jsonl"
    run_collect(log)
    raw = log.read_bytes()
    log.write_bytes(raw[:-1])  # the last record is complete, its newline lost
    before = read_log(log)
    assert before.truncated_line is None
    with SlideLog.open(log, before.header, command="resume") as w:
        w.append({"type": "resume", "time": "", "command": "again"})
    after = read_log(log)  # readable: the resume record did not land on the last line
    assert len(after.records) == len(before.records) + 2
    assert log.read_bytes().startswith(raw)


@pytest.mark.parametrize("change, named", [({"seed": 1}, "robot.seed"),
                                           ({"preset": "clean"}, "robot.preset")])
def test_a_resume_with_other_settings_is_refused_naming_them(tmp_path, change, named):
    log = tmp_path / "s.jsonl"
    run_collect(log)
    size = log.stat().st_size
    robot = SimSliderRobot(**{"seed": 0, "preset": "realistic", "use_camera": False, **change})
    with robot, pytest.raises(LogError, match=named):
        collect(robot, [robot.catalogue.get(n) for n in OBJECTS], n_slides=N, log_path=log,
                seed=5)
    robot = SimSliderRobot(seed=0, preset="realistic", use_camera=False)
    with robot, pytest.raises(LogError, match="collect.seed"):
        collect(robot, [robot.catalogue.get(n) for n in OBJECTS], n_slides=N, log_path=log,
                seed=6)
    assert log.stat().st_size == size  # nothing written by a refused resume


def test_a_duplicated_record_is_refused_with_its_line(tmp_path):
    log = tmp_path / "s.jsonl"
    run_collect(log)
    lines = log.read_bytes().split(b"\n")[:-1]
    result = next(i for i, line in enumerate(lines) if b'"type": "result"' in line)
    log.write_bytes(b"\n".join(lines + [lines[result]]) + b"\n")
    with pytest.raises(LogError, match=f"line {len(lines) + 1} is a second outcome .* line "
                                       f"{result + 1}"):
        read_log(log)
    intent = next(i for i, line in enumerate(lines) if b'"type": "intent"' in line)
    log.write_bytes(b"\n".join(lines + [lines[intent]]) + b"\n")
    with pytest.raises(LogError, match="repeats the intent"):
        read_log(log)


def test_ctrl_c_in_the_cli_prints_how_to_resume(tmp_path, monkeypatch, capsys):
    import argparse

    import iida_lite.robot.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_collect", interrupted)
    args = argparse.Namespace(action="collect", log=str(tmp_path / "s.jsonl"))
    assert cli.main(args) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "rerun the same command to resume" in err


@pytest.mark.parametrize("kill_at", [13, 14, 21])
def test_a_killed_and_resumed_independent_collection_equals_an_uninterrupted_one(tmp_path,
                                                                                  kill_at):
    """With ``independent_slides`` every slide is a pure function of (robot seed, object,
    index, attempt): SIGKILL anywhere, resume, and every slide equals the uninterrupted run's
    bit for bit (the cut slide is run again under its own key)."""
    from iida_lite.robot.collect import CollectConfig

    cfg = CollectConfig(independent_slides=True)
    whole = tmp_path / "whole.jsonl"
    run_collect(whole, config=cfg)
    log = tmp_path / "killed.jsonl"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-c", CHILD, str(log), str(kill_at), "independent"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr
    with pytest.warns(UserWarning, match="cut off"):
        run_collect(log, config=cfg)

    def slides(path):
        return {(s["intent"]["object"], s["intent"]["index"]):
                (s["intent"]["attempt"], s["intent"]["action"], s["result"]["start_xy"],
                 s["result"]["end_xy"], s["result"]["achieved_speed"], s["result"]["meta"])
                for s in read_log(path).completed_slides()}

    assert slides(log) == slides(whole)
    assert len(slides(whole)) == len(OBJECTS) * N
