"""The harder robot task (version 2) and the ``paper`` noise preset (issue 27).

The calibration facts are checked on the shipped measurement (``noise-facts``) and a slice of it
is re-run here, bit for bit; every new noise source must change a slide; version 1 and its log
stay as they were; the wider task's geometry does what its catalogue comments say.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from iida_lite.experiments import noise_facts as nf
from iida_lite.paths import DATA_DIR
from iida_lite.robot import catalogue as cat
from iida_lite.robot.collect import CollectConfig, collect, feasible_bounds, limits_from_bounds
from iida_lite.robot.contract import SlideAction
from iida_lite.robot.log import read_log
from iida_lite.robot.sim import SimSliderRobot

FACTS = DATA_DIR / "results" / "noise-facts-v2-paper.json"
LOG_V1 = DATA_DIR / "robot" / "sim_slides.jsonl"
LOG_V2 = DATA_DIR / "robot" / "sim_slides_v2.jsonl"


@pytest.fixture(scope="module")
def facts() -> dict:
    return nf.load_noise_facts(FACTS)


def test_shipped_noise_facts_meet_the_papers_facts(facts):
    assert facts["config"] == nf.NoiseFactsConfig().to_json()
    assert facts["noise"] == cat.PAPER.describe(), "the file was made with another preset"
    v = facts["verdicts"]
    assert v == nf.verdicts(facts["spread_line"], facts["oracle"])  # recomputed, not trusted
    assert all(v.values()), v
    lo, hi = nf.SPREAD_TARGET_M
    assert lo <= facts["spread_line"]["at_25cm_m"] <= hi
    assert facts["spread_line"]["slope"] > 0
    assert facts["oracle"]["success"] >= 90.0 and facts["oracle"]["mean_miss_cm"] <= 2.7
    assert len(facts["repeats"]) == 40 and all(r["n_ok"] >= 25 for r in facts["repeats"])


def test_noise_facts_slice_reruns_bit_for_bit(facts):
    cfg = nf.NoiseFactsConfig(objects=("sponge",))
    rows = nf.repeat_spread(cfg, progress=False)
    assert rows == [r for r in facts["repeats"] if r["object"] == "sponge"]
    oracle = nf.oracle_study(dataclasses.replace(nf.NoiseFactsConfig(), oracle_goals=2),
                             progress=False)
    assert oracle["trials"] == facts["oracle"]["trials"][:2]


def test_verdicts_fail_outside_the_targets(facts):
    line = dict(facts["spread_line"], at_25cm_m=0.035)
    assert not nf.verdicts(line, facts["oracle"])["spread_at_25cm_in_2_3cm"]
    line = dict(facts["spread_line"], slope=-0.01)
    assert not nf.verdicts(line, facts["oracle"])["spread_grows_with_length"]
    bad = dict(facts["oracle"], success=85.0, mean_miss_cm=3.0)
    v = nf.verdicts(facts["spread_line"], bad)
    assert not v["oracle_success_ge_90"] and not v["oracle_mean_miss_le_2p7cm"]


def _slide_end(noise: cat.ExecNoise, name: str = "first_aid", seed: int = 3,
               task: int | cat.TaskSpec = 2, repeat: int = 0) -> np.ndarray:
    robot = SimSliderRobot(seed=seed, noise=noise, use_camera=False, task_version=task,
                           nthread=1)
    with robot:
        robot.set_object(robot.object_named(name))
        robot.reseed(repeat)
        robot.reset_object([0.0, -0.25])
        if task == 2 or (isinstance(task, cat.TaskSpec) and task.carry_yaw):
            # a slide first, so a box that keeps its yaw has one to keep
            robot.slide(SlideAction(math.pi / 2, 0.5))
            robot.reset_object([0.0, -0.25]) if not robot.spec.carry_yaw else None
        res = robot.slide(SlideAction(1.4, 0.9))
    return np.asarray(res.meta["true_end_xy"])


@pytest.mark.parametrize("field", ["friction_sd", "friction_field_sd", "contact_yaw_sd",
                                   "calibration_offset_sd", "calibration_yaw_sd",
                                   "tilt_sd_deg", "tip_dampratio_min", "speed_sd", "angle_sd"])
def test_every_paper_noise_source_changes_a_slide(field):
    value = {"tip_dampratio_min": 0.3, "tilt_sd_deg": 1.0}.get(field)
    value = getattr(cat.PAPER, field) or 0.1 if value is None else value
    clean = _slide_end(cat.CLEAN)
    noisy = _slide_end(cat.ExecNoise(**{field: value}))
    assert np.linalg.norm(noisy - clean) > 1e-4, f"{field} did not change the slide"
    assert np.array_equal(_slide_end(cat.ExecNoise(**{field: value})), noisy)  # seeded


def test_a_box_that_keeps_its_yaw_slides_otherwise():
    carry = dataclasses.replace(cat.TASK_V2, carry_yaw=True)
    noise = cat.ExecNoise(placement_yaw_sd=math.radians(5.0))
    squared = _slide_end(noise, task=2)
    kept = _slide_end(noise, task=carry)
    assert np.linalg.norm(kept - squared) > 1e-3


def test_more_friction_noise_spreads_repeats_more():
    def spread(sd: float) -> float:
        ends = np.array([_slide_end(cat.ExecNoise(friction_sd=sd), name="green_cup", repeat=r)
                         for r in range(8)])
        return float(np.sqrt(np.mean(np.sum((ends - ends.mean(0)) ** 2, 1))))

    assert spread(0.0) == 0.0
    assert 0.0 < spread(0.05) < spread(0.15)


def test_noise_refuses_bad_values():
    with pytest.raises(ValueError, match="tip_dampratio_min"):
        cat.ExecNoise(tip_dampratio_min=0.0)
    with pytest.raises(ValueError, match="friction_sd"):
        cat.ExecNoise(friction_sd=-0.1)
    with pytest.raises(ValueError, match="friction_field_length"):
        cat.ExecNoise(friction_field_length=0.0)
    with pytest.raises(ValueError, match="unknown task version 3"):
        cat.task_spec(3)
    assert cat.REALISTIC.describe() == {"angle_sd": math.radians(1.0), "speed_sd": 0.01,
                                        "placement_sd": 0.003, "detection_sd": 0.001}


def test_version_1_slides_as_its_shipped_log(tmp_path):
    """The first task and the realistic preset are untouched: its command's first slides come
    out bit for bit."""
    robot = SimSliderRobot(seed=0, preset="realistic", use_camera=True, task_version=1)
    with robot:
        obj = robot.catalogue.objects[0]
        collect(robot, [obj], n_slides=2, log_path=tmp_path / "v1.jsonl", seed=0)
    mine = [s["result"]["end_xy"] for s in read_log(tmp_path / "v1.jsonl").completed_slides()]
    shipped = [s["result"]["end_xy"] for s in read_log(LOG_V1).completed_slides()][:2]
    assert mine == shipped


@pytest.fixture(scope="module")
def log_v2():
    return read_log(LOG_V2)


def test_shipped_v2_log_is_the_wider_task(log_v2):
    h = log_v2.header
    assert h["task_version"] == 2 and h["robot"]["preset"] == "paper"
    assert h["robot"]["noise"] == cat.PAPER.describe()
    assert h["collect"]["independent_slides"] is True
    counts = log_v2.ok_counts()
    assert len(counts) == 42
    assert counts["tupperware_8oz"] == 14
    assert all(n == 20 for name, n in counts.items() if name != "tupperware_8oz")
    slides = log_v2.completed_slides()
    length = np.array([np.linalg.norm(np.subtract(s["result"]["end_xy"],
                                                  s["result"]["start_xy"])) for s in slides])
    v1 = read_log(LOG_V1).completed_slides()
    length_v1 = np.array([np.linalg.norm(np.subtract(s["result"]["end_xy"],
                                                     s["result"]["start_xy"])) for s in v1])
    assert 0.15 <= length.min() and 0.55 <= length.max() <= 0.65, (length.min(), length.max())
    assert np.median(length) >= 1.5 * np.median(length_v1)  # the wider task slides farther
    bounds = log_v2.bounds()
    binding = [o for o, b in bounds.items() if min(b["v_max"]) < cat.TASK_V2.v_ceil - 1e-9]
    angle_dependent = [o for o in binding if max(bounds[o]["v_max"]) > min(bounds[o]["v_max"])]
    assert binding and angle_dependent
    assert len(binding) < len(bounds), "v_max binds for every object"
    x0, x1, y0, y1 = cat.TASK_V2.reach()
    ends = np.array([s["result"]["end_xy"] for s in slides])
    beyond = ~((x0 <= ends[:, 0]) & (ends[:, 0] <= x1) & (y0 <= ends[:, 1]) & (ends[:, 1] <= y1))
    assert beyond.mean() > 0.5


def test_fresh_start_reaches_the_goal_or_says_so():
    robot = SimSliderRobot(seed=0, preset="paper", use_camera=False, task_version=2, nthread=1)
    with robot:
        robot.set_object(robot.object_named("green_cup"))
        robot.set_limits(limits_from_bounds(robot.base_limits,
                                            feasible_bounds(robot, CollectConfig())))
        goal = robot.probe([0.05, -0.3], np.array([[1.7, 0.8]]))[0]
        start = robot.fresh_start(goal, np.random.default_rng(0))
        x0, x1, y0, y1 = cat.TASK_V2.start_region
        assert x0 <= start[0] <= x1 and y0 <= start[1] <= y1
        lim = robot.limits
        grid = np.array([[a, v] for a in np.linspace(lim.angle_min, lim.angle_max, 91)
                         for v in np.linspace(lim.v_min, float(lim.v_max(a)), 16)])
        assert np.nanmin(np.linalg.norm(robot.probe(start, grid) - goal, axis=1)) < 0.03
        with pytest.raises(ValueError, match="reaches goal"):
            robot.fresh_start([0.5, -0.4], np.random.default_rng(0), tries=20)


def test_noise_facts_config_refuses_bad_values():
    with pytest.raises(ValueError, match="preset"):
        nf.NoiseFactsConfig(preset="noisy")
    with pytest.raises(ValueError, match="repeats"):
        nf.NoiseFactsConfig(repeats=1)
    with pytest.raises(ValueError, match="unknown task version"):
        nf.NoiseFactsConfig(task_version=7)
    assert json.loads(json.dumps(nf.NoiseFactsConfig().to_json()))["objects"] is None


RESULTS = DATA_DIR / "results"


def test_the_course_runs_version_2_and_keeps_the_easy_arm():
    """The course's task is version 2 (its log, its results in ``data/results/``); version 1's
    Table II stays loadable as the labelled easy-arm block, and still saturates there."""
    from iida_lite.experiments.table2 import EASY_ARM, load_table2, shipped_table2
    from iida_lite.experiments.table2_stats import summarize_table2
    from iida_lite.robot.dataset import ROBOT_LOG

    assert cat.TASK_VERSION == 2 and ROBOT_LOG == LOG_V2
    files = shipped_table2()
    assert [what for _, what in files] == ["the course's task", "the easy arm"]
    assert files[1][0].parent == DATA_DIR / "results" / EASY_ARM
    easy = load_table2(files[1][0])
    assert easy.get("task_version", 1) == 1 and easy["config"]["preset"] == "realistic"
    assert summarize_table2(easy)["oracle"]["success"] == 100.0


def test_v2_table1_robot_row_is_of_the_v2_log():
    """The Robot row of Table I trained on the version-2 log: every method and seed, on the v2
    data, IIDA below DR."""
    from iida_lite.experiments.results import load_results, paired, summarize
    from iida_lite.io import sha256_file

    res = load_results(RESULTS / "table1-robot_slide-cpu.json")
    assert res["config"]["task"] == "robot_slide" and res["config"]["scale"] == "cpu"
    assert res["robot_log_sha256"] == sha256_file(LOG_V2), "the v2 log changed: rerun"
    assert {(r["method"], r["seed"]) for r in res["runs"]} == {
        (m, s) for m in ("dr", "imaml", "explicit", "iida-mean", "iida-lstm", "iida-transformer")
        for s in (0, 1, 2)}
    mse = summarize(res)
    for m in ("iida-mean", "iida-lstm", "iida-transformer"):
        assert mse[m].mean() < mse["dr"].mean()
        assert paired(res, m, "dr")["n_lower"] == 3


def test_v2_table2_meets_the_issues_bounds():
    """Table II on the version-2 task: the oracle between 60 % and 95 %, random feasible
    actions at most 10 %, no row at 100 %."""
    from iida_lite.experiments.table2 import load_table2
    from iida_lite.experiments.table2_stats import summarize_table2

    res = load_table2(RESULTS / "table2-robot_slide-cpu.json")
    assert res["task_version"] == 2 and res["config"]["preset"] == "paper"
    assert res["config"]["start"] == "fresh" and res["config"]["judge"] == "detected"
    s = summarize_table2(res)
    assert 60.0 <= s["oracle"]["success"] <= 95.0
    assert s["random"]["success"] <= 10.0
    assert all(e["success"] < 100.0 for e in s.values())
    assert all(e["n_goals"] == 194 for e in s.values())  # 9 x 20 + 14 of tupperware_8oz
    # the issue's bar for the best IIDA encoder: >= 10 points above DR, above iMAML, paired
    best = max(("iida-mean", "iida-lstm", "iida-transformer"), key=lambda m: s[m]["success"])
    assert min(s[best]["vs_dr_per_seed"]) >= 10.0 and s[best]["vs_dr_seeds"] == [0, 1, 2]
    assert min(s[best]["vs_imaml_per_seed"]) > 0.0 and s[best]["vs_imaml_seeds"] == [0, 1, 2]


def test_the_robot_latent_study_asks_only_for_context_sizes_every_object_has():
    """Self-consistency draws N slides per set from every test object: N must stay below the
    task's fewest slides of one object (v2: 14 of tupperware_8oz), refused before any work."""
    from iida_lite.experiments import RobotLatentConfig

    fewest = min(n for _, n in cat.task_spec().slide_counts)
    assert fewest == 14 and max(RobotLatentConfig().sizes) < fewest
    RobotLatentConfig(sizes=(fewest - 1,))
    with pytest.raises(ValueError, match="fewest slides of one object: 14"):
        RobotLatentConfig(sizes=(1, fewest))


def test_a_slide_does_not_depend_on_what_the_process_simulated_first():
    """The rest height every slide starts from is the nominal table's, even when the first slide
    that asks for it is tilted and slippery (it was that slide's once, and later slides then
    differed by ~1e-12 m with the order of the tests)."""
    from iida_lite.robot.sim import RobotSlideTask, SlidePerturbation, object_params

    params = object_params(cat.build_catalogue(0).get("green_cup"))[None]
    s, a = np.array([[[0.0, -0.25]]]), np.array([[[1.4, 0.9]]])
    first_tilted, first_plain = RobotSlideTask(2), RobotSlideTask(2)
    q = SlidePerturbation(mu_scale=1.3, tilt_deg=(2.0, -2.0))
    first_tilted.simulate_placed(params, s, a, None, nthread=1, perturb=q)
    assert first_tilted.rest_height() == first_plain.rest_height()
    ends = [t.simulate_placed(params, s, a, None, nthread=1).next_states
            for t in (first_tilted, first_plain)]
    assert np.array_equal(*ends)


def test_the_robot_latent_study_measures_a_random_init_floor(tmp_path, monkeypatch):
    """Issue #32: chapter 10's self-consistency had no random-init floor. A smoke study writes
    one per seed and size, in [0, 1], from an untrained copy of the first encoder, and the
    figure draws it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iida_lite.experiments import RobotLatentConfig, load_robot_latent, plot_robot_latent
    from iida_lite.experiments.robot_latent import run_robot_latent

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    cfg = RobotLatentConfig(encoders=("iida-mean",), seeds=(0,), scale="smoke", sizes=(1, 4),
                            n_sets=5, tsne_encoder="iida-mean", steps=50, device="cpu")
    res = run_robot_latent(cfg, tmp_path / "study.json", progress=False)
    floor = np.asarray(res["sc_floor"]["iida-mean"])
    assert floor.shape == (1, 2) and np.all((0 <= floor) & (floor <= 1))
    assert load_robot_latent(tmp_path / "study.json")["sc_floor"] == res["sc_floor"]
    axes = plot_robot_latent(res)
    assert any("random-init" in t.get_text() for t in axes[0].get_legend().get_texts())
    plt.close("all")
