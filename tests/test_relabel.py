"""Batched relabelling, the behaviour policy and the multi-step datasets."""

import numpy as np
import pytest

from iida_lite.data.policies import collect_paths, coverage, load_policy
from iida_lite.data.relabel import random_transitions, relabel, relabel_loop
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES


@pytest.mark.parametrize("name", BODIES)
def test_batched_relabel_equals_a_plain_mj_step_loop_exactly(name):
    f = get_body(name)
    rng = np.random.default_rng(5)
    s, a = random_transitions(f, 12, rng)
    models = f.build_models(f.space.sample_uniform(3, rng))
    loop = relabel_loop(f, models, s, a)
    one_chunk = relabel(f, models, s, a, nthread=1)
    small_chunks = relabel(f, models, s, a, nthread=2, chunk_rows=5)
    assert one_chunk.shape == (3, 12, f.state_dim)
    np.testing.assert_array_equal(one_chunk, loop)
    np.testing.assert_array_equal(small_chunks, loop)
    assert not np.array_equal(loop[0], loop[1])  # the environments do differ


@pytest.mark.parametrize("name", BODIES)
def test_relabelling_the_nominal_body_reproduces_the_collected_paths(name):
    """Warm start is disabled, so a path collected one rollout call per control step and its
    relabelling under the nominal model agree bit for bit."""
    f = get_body(name)
    paths = collect_paths(f, load_policy(name), 2, seed=1, max_steps=15)
    again = relabel(f, [f.nominal_model], paths.states, paths.actions, nthread=2)[0]
    np.testing.assert_array_equal(again, paths.next_states)
    starts = np.concatenate([[0], np.cumsum(paths.lengths)[:-1]])
    for p, (st, n) in enumerate(zip(starts, paths.lengths, strict=True)):
        assert np.all(paths.path_index[st:st + n] == p)
        np.testing.assert_array_equal(paths.states[st + 1:st + n], paths.next_states[st:st + n - 1])


def test_relabel_refuses_bad_inputs_before_any_work():
    f = get_body("swimmer")
    s, a = random_transitions(f, 4, np.random.default_rng(0))
    models = [f.nominal_model]
    with pytest.raises(ValueError, match="at least one model"):
        relabel(f, [], s, a)
    with pytest.raises(ValueError, match="signature"):
        relabel(f, [get_body("hopper").nominal_model], s, a)
    with pytest.raises(ValueError, match="shape"):
        relabel(f, models, s[:, :3], a)
    with pytest.raises(ValueError, match="match states"):
        relabel(f, models, s, a[:2])
    bad = s.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        relabel(f, models, bad, a)
    with pytest.raises(ValueError, match="motor1_rot"):
        relabel(f, models, s, a + 5.0)


@pytest.mark.parametrize("name", BODIES)
def test_the_shipped_policy_does_its_job(name):
    """Hopper and Swimmer move forward; the Humanoid's LQR policy keeps it standing."""
    f = get_body(name)
    policy = load_policy(name)
    assert policy.info["command"].startswith(f"python -m iida_lite policy --body {name}")
    paths = collect_paths(f, policy, 3, seed=0, max_steps=40)
    cov = coverage(f, paths)
    assert cov["n_transitions"] == paths.lengths.sum() == len(paths.states)
    if name == "humanoid":
        assert cov["length_min"] == 40 and cov["terminated_fraction"] == 0.0
    else:
        assert cov["forward_distance_mean"] > 0.0
    assert np.all(np.abs(paths.actions) <= f.action_high + 1e-12)


def test_multistep_smoke_build_has_the_paper_structure_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path))
    from iida_lite.data.multi_step import MultiStepConfig, build_multistep
    from iida_lite.data.ribbons import make_ribbon_split, split_index

    cfg = MultiStepConfig("swimmer", (("train", 2), ("test", 1)), envs_per_split=3, max_steps=8)
    data = build_multistep(cfg, progress=False)
    f = get_body("swimmer")
    ribbons = make_ribbon_split(f.space, seed=cfg.seed)
    for split, n_paths in cfg.paths:
        d = data[split]
        m = 8 * n_paths  # the swimmer never terminates
        assert d.n_envs == 3 and d.n_transitions == 3 * m
        assert d.state_dim == 10 and d.action_dim == 2
        np.testing.assert_array_equal(d.env_counts(), [m, m, m])
        assert np.all(ribbons.split_of(d.params) == split_index(split))
        assert d.meta["family"] == "swimmer" and d.meta["split"] == split
        assert d.meta["state_names"] == list(f.state_names)
        assert d.meta["path_lengths"] == [8] * n_paths
        # the same (s, a) in every environment, different s'
        np.testing.assert_array_equal(d.states[:m], d.states[m:2 * m])
        assert not np.allclose(d.next_states[:m], d.next_states[m:2 * m])
    assert not np.allclose(data["train"].params, data["test"].params)
    again = build_multistep(cfg, progress=False)
    np.testing.assert_array_equal(again["train"].next_states, data["train"].next_states)
    assert len(list((tmp_path / "datasets").glob("swimmer-*.npz"))) == 2


def test_multistep_config_validates():
    from iida_lite.data.multi_step import MultiStepConfig

    with pytest.raises(KeyError, match="hopper"):
        MultiStepConfig.paper("ant")
    with pytest.raises(ValueError, match="max_steps"):
        MultiStepConfig("hopper", (("train", 2),), max_steps=2000)
    with pytest.raises(ValueError, match="split"):
        MultiStepConfig("hopper", (("dev", 2),))
    paper = MultiStepConfig.paper("humanoid")
    assert dict(paper.paths) == {"train": 40, "val": 5, "test": 5}
    assert paper.envs_per_split == 25


def test_relabel_step_exercise_accepts_the_solution_and_rejects_one_mj_step():
    from iida_lite.course.exercise_kit import load_solutions
    from iida_lite.course.exercises import _CHECKS, ExerciseError

    relabel_step = load_solutions().relabel_step

    _CHECKS["relabel-step"](relabel_step)

    def one_step(model, state, action, frame_skip):
        return relabel_step(model, state, action, 1)

    with pytest.raises(ExerciseError, match="frame_skip"):
        _CHECKS["relabel-step"](one_step)

    def obs_only(model, state, action, frame_skip):
        return relabel_step(model, state, action, frame_skip)[2:]

    with pytest.raises(ExerciseError, match="shape"):
        _CHECKS["relabel-step"](obs_only)


def test_context_free_floor_is_the_variance_across_environments():
    from iida_lite.analysis.floors import context_free_floor
    from iida_lite.data.context import ContextDataset

    rng = np.random.default_rng(0)
    k = np.array([0.5, 1.0, 2.0])  # s' = s + k_e a, the same (s, a) in every environment
    s, a = rng.normal(size=(50, 1)), rng.uniform(-1, 1, size=(50, 1))
    data = ContextDataset.from_arrays(np.tile(s, (3, 1)), np.tile(a, (3, 1)),
                                      np.concatenate([s + ke * a for ke in k]),
                                      np.repeat(np.arange(3), 50))
    out = context_free_floor(data)
    assert out["floor"] == pytest.approx(k.var() * float((a ** 2).mean()), rel=1e-6)
    assert 0.0 < out["share"] < 1.0
    same = ContextDataset.from_arrays(np.tile(s, (3, 1)), np.tile(a, (3, 1)),
                                      np.tile(s + a, (3, 1)), np.repeat(np.arange(3), 50))
    assert context_free_floor(same)["floor"] == 0.0
    mixed = ContextDataset.from_arrays(rng.normal(size=(150, 1)), np.tile(a, (3, 1)),
                                       rng.normal(size=(150, 1)), np.repeat(np.arange(3), 50))
    with pytest.raises(ValueError, match="relabelled"):
        context_free_floor(mixed)


def test_the_original_codes_runtime_edits_reproduce_its_known_defects():
    """Runtime ``geom_size`` edits change nothing on the contact-free Swimmer (exactly), runtime
    ``body_mass`` edits keep the nominal inertia, and MjSpec edits change both."""
    from iida_lite.analysis.floors import spread_floor
    from iida_lite.envs.original_edits import original_code_models

    f = get_body("swimmer")
    rng = np.random.default_rng(2)
    s, a = random_transitions(f, 40, rng)
    nominal = np.array([p.nominal for p in f.space.params])
    radii = np.tile(nominal, (3, 1))
    radii[:, 3:] = [[0.08] * 3, [0.1] * 3, [0.12] * 3]
    runtime = relabel(f, original_code_models(f, radii), s, a, nthread=1)
    np.testing.assert_array_equal(runtime[0], runtime[2])  # radius edits: no effect at all
    np.testing.assert_array_equal(runtime[0], runtime[1])
    spec = relabel(f, f.build_models(radii), s, a, nthread=1)
    assert spread_floor(spec, s)["floor"] > 0.0  # the same radii through MjSpec do matter

    heavy = nominal.copy()
    heavy[0] = 45.0
    torso = f.nominal_model.body("torso").id
    m_run = original_code_models(f, heavy[None])[0]
    m_spec = f.build_model(heavy)
    assert m_run.body_mass[torso] == m_spec.body_mass[torso] == pytest.approx(45.0)
    np.testing.assert_array_equal(m_run.body_inertia[torso],
                                  f.nominal_model.body_inertia[torso])  # stale
    np.testing.assert_allclose(m_spec.body_inertia[torso],
                               f.nominal_model.body_inertia[torso] * 45.0 / nominal[0],
                               rtol=1e-6)
    a_run = relabel(f, [m_run], s, a, nthread=1)[0]
    a_spec = relabel(f, [m_spec], s, a, nthread=1)[0]
    assert not np.allclose(a_run, a_spec)


def test_original_code_edits_refuse_bodies_and_parameters_they_do_not_cover():
    from iida_lite.envs.original_edits import original_code_models

    with pytest.raises(ValueError, match="not 'humanoid'"):
        original_code_models(get_body("humanoid"), np.zeros((1, 7)))
    f = get_body("hopper")
    bad = np.array([[p.nominal for p in f.space.params]])
    bad[0, 0] = 99.0
    with pytest.raises(ValueError):
        original_code_models(f, bad)
    with pytest.raises(ValueError, match="E >= 2"):
        from iida_lite.analysis.floors import spread_floor
        spread_floor(np.zeros((1, 3, 2)), np.zeros((3, 2)))
