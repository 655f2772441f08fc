"""The simulated arm: physics sanity, determinism, catalogue, rendered detection, contract."""

import dataclasses
import math

import numpy as np
import pytest

from iida_lite.envs.render import rendering_available
from iida_lite.robot import catalogue as cat
from iida_lite.robot.contract import DetectionError, check_robot
from iida_lite.robot.sim import RobotSlideTask, SimSliderRobot, measure_detection_error

RENDER_OK, RENDER_WHY = rendering_available()
needs_gl = pytest.mark.skipif(not RENDER_OK, reason=f"no OpenGL context: {RENDER_WHY}")


def slide_distances(obj, velocities, robot_kw=None):
    robot = SimSliderRobot(preset="clean", use_camera=False, **(robot_kw or {}))
    with robot:
        robot.set_object(obj)
        start = np.array([0.0, -0.25])
        ends = robot.probe(start, np.stack([np.full(len(velocities), math.pi / 2),
                                            velocities], axis=-1))
    return np.linalg.norm(ends - start, axis=1)


def test_catalogue_split_names_surfaces_and_reproducibility():
    c = cat.build_catalogue(0)
    assert [len(c.split(s)) for s in ("train", "val", "test")] == [27, 5, 10]
    assert [o.name for o in c.split("test")] == [o["name"] for o in cat.TEST_OBJECTS]
    assert {o.surface for o in c.split("train") + c.split("val")} == {"table", "cloth"}
    assert {o.surface for o in c.objects if o.surface == "foam"} == {"foam"}
    assert all(o.split == "test" for o in c.objects if o.surface == "foam")
    for o in c.objects:
        prefix = {"table": "", "cloth": "cloth_", "foam": "foam_"}[o.surface]
        assert o.name.startswith(prefix) and (prefix or not o.name.startswith(("cloth_", "foam_")))
    assert {int(o.params["shape"]) for o in c.objects} == {0, 1}
    assert cat.build_catalogue(0) == c and cat.build_catalogue(1) != c


def test_distance_grows_with_velocity():
    d = slide_distances(cat.build_catalogue().get("green_cup"), np.linspace(0.2, 1.0, 5))
    assert np.all(np.diff(d) > 0.005)
    # past the push, the slide goes as v^2: the last increments grow
    assert d[-1] - d[-2] > d[1] - d[0]


def test_higher_friction_slides_shorter():
    cup = cat.build_catalogue().get("green_cup")
    d = [slide_distances(dataclasses.replace(cup, params={**cup.params,
                                                          "surface_friction": mu}),
                         np.array([0.8]))[0] for mu in (0.2, 0.5, 0.9)]
    assert d[0] > d[1] + 0.02 and d[1] > d[2] + 0.01


def test_same_seed_same_slides_and_noise_changes_them():
    def run(seed, preset):
        robot = SimSliderRobot(seed=seed, preset=preset, use_camera=False)
        with robot:
            robot.set_object(robot.catalogue.get("sponge"))
            ends = []
            for k in range(3):  # from one start each time: every slide ends on the table
                robot.place_exactly([0.0, -0.2])
                ends.append(robot.slide((1.2 + 0.1 * k, 0.8)).end_xy)
            assert np.isfinite(ends).all()
            return ends

    a, b, c = run(0, "realistic"), run(0, "realistic"), run(1, "realistic")
    assert np.array_equal(a, b) and not np.allclose(a, c)
    clean0, clean1 = run(0, "clean"), run(1, "clean")
    assert np.array_equal(clean0, clean1)


def test_object_stays_where_it_stopped():
    robot = SimSliderRobot(preset="clean", use_camera=False)
    with robot:
        robot.set_object(robot.catalogue.get("first_aid"))
        first = robot.slide((math.pi / 2, 0.7))
        second = robot.slide((math.pi / 2, 0.7))
        assert np.array_equal(second.start_xy, first.end_xy)
        assert np.array_equal(robot.true_object_xy(), second.end_xy)


def test_probe_matches_single_slides():
    robot = SimSliderRobot(preset="clean", use_camera=False)
    acts = np.array([[1.0, 0.5], [1.8, 0.9]])
    with robot:
        robot.set_object(robot.catalogue.get("timer_in_box"))
        ends = robot.probe((0.05, -0.2), acts)
        singles = []
        for a in acts:
            robot.place_exactly((0.05, -0.2))
            singles.append(robot.slide(a).end_xy)
    assert np.allclose(ends, singles, atol=1e-12)


def test_task_reuses_slide_puck_and_keeps_its_interface():
    from iida_lite.envs.slide_puck import SlidePuck

    task = RobotSlideTask()
    assert isinstance(task, SlidePuck)
    assert task.state_names == SlidePuck.state_names
    assert task.action_names == SlidePuck.action_names


def test_lost_object_raises_detection_error_without_camera():
    robot = SimSliderRobot(preset="clean", use_camera=False)
    with robot:
        robot.set_object(robot.catalogue.get("green_cup"))
        robot.place_exactly((0.9, 0.0))
        with pytest.raises(DetectionError):
            robot.observe_object()


@needs_gl
def test_check_robot_passes_on_the_sim_arm_with_camera():
    robot = SimSliderRobot(preset="realistic", use_camera=True)
    assert "slide result inside the table" in check_robot(robot,
                                                          robot.catalogue.get("green_cup"))


@needs_gl
def test_rendered_detection_error_bound():
    res = measure_detection_error(n=24, seed=3)
    assert res["median_m"] < 0.003 and res["p95_m"] < 0.01


@needs_gl
def test_lost_object_and_hidden_markers_raise_detection_error_on_rendered_frames():
    robot = SimSliderRobot(preset="clean", use_camera=True)
    with robot:
        robot.set_object(robot.catalogue.get("green_cup"))
        robot.place_exactly((0.95, 0.0))  # off the table, out of the camera's view
        with pytest.raises(DetectionError, match="object not found"):
            robot.observe_object()
        frame = robot.camera.grab().copy()
    frame[:100, :100] = 128  # hide the -x+y marker
    from iida_lite.robot import vision

    with pytest.raises(DetectionError, match="not found"):
        vision.calibrate(frame, vision.task_layout())


def test_off_centre_slider_deflects_a_round_object():
    from iida_lite.robot.sim import get_robot_task, object_params

    task = get_robot_task()
    p = object_params(cat.build_catalogue().get("green_cup"))[None]
    s = np.array([[[0.0, -0.2], [0.0, -0.2]]])
    a = np.array([[[math.pi / 2, 0.8], [math.pi / 2, 0.8]]])
    starts = np.array([[[0.0, -0.2 - task.start_back], [0.005, -0.2 - task.start_back]]])
    res = task.simulate_placed(p, s, a, starts, nthread=1)
    centred, off = res.next_states[0]
    assert np.allclose(centred, task.simulate(p, s[:, :1], a[:, :1]).next_states[0, 0])
    assert abs(centred[0]) < 1e-6
    assert off[0] < -0.005  # pushed on its right side, the cup veers left
