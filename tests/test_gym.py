"""Tests of the Gymnasium wrapper ``OneStepEnv`` and the registered ids."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (headless rendering)

import warnings  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from iida_lite.envs import GYM_IDS, SINGLE_STEP_TASKS, get_task, register_gym_envs  # noqa: E402
from iida_lite.envs.gym_env import OneStepEnv  # noqa: E402
from iida_lite.envs.render import RenderUnavailableError  # noqa: E402

# check_env's advice that Box actions be scaled to [-1, 1]: a recommendation for RL libraries,
# not an error. Our actions keep their physical units on purpose.
BENIGN = ("symmetric and normalized",)


@pytest.mark.parametrize("env_id", list(GYM_IDS.values()))
def test_check_env_passes(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    problems = [str(w.message) for w in caught if not any(b in str(w.message) for b in BENIGN)]
    assert not problems, problems
    env.close()


def test_registration_is_idempotent():
    register_gym_envs()
    register_gym_envs()
    for name, env_id in GYM_IDS.items():
        assert env_id in gymnasium.registry
        assert gymnasium.make(env_id).unwrapped.task.name == name


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_reset_step_with_options(name):
    task = get_task(name)
    env = OneStepEnv(name)
    state = task.sample_states(1, np.random.default_rng(1))[0]
    goal = state + 0.05 * (np.arange(task.state_dim) == 0)
    params = task.space.nominal()
    obs, info = env.reset(seed=3, options={"params": dict(zip(task.space.names, params,
                                                              strict=True)),
                                           "state": state, "goal": goal})
    assert obs.dtype == np.float32 and obs.shape == (task.state_dim,)
    np.testing.assert_allclose(obs, state, atol=1e-6)
    np.testing.assert_array_equal(info["params"], params)
    action = task.sample_actions(state[None], np.random.default_rng(2))[0]
    next_obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
    assert terminated and not truncated
    assert next_obs.dtype == np.float32 and env.observation_space.contains(next_obs)
    expected = task.simulate(params[None], state[None, None],
                             task.validate_actions(action.astype(np.float32))[None, None])
    np.testing.assert_allclose(next_obs, expected.next_states[0, 0], atol=1e-6)
    assert reward == pytest.approx(-np.linalg.norm(expected.next_states[0, 0] - goal))
    assert info["status"] == int(expected.status[0, 0])
    assert info["duration_s"] == pytest.approx(expected.duration_s[0, 0])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)


def test_reset_defaults_and_errors():
    env = OneStepEnv(get_task("slide_puck"))
    _, info_a = env.reset(seed=5)
    _, info_b = env.reset(seed=5)
    np.testing.assert_array_equal(info_a["params"], info_b["params"])
    env.task.space.validate(info_a["params"])
    _, reward, *_ = env.step(env.action_space.sample())
    assert reward == 0.0
    with pytest.raises(ValueError, match="puck_mass"):
        env.reset(options={"params": np.r_[9.0, env.task.space.nominal()[1:]]})
    with pytest.raises(KeyError, match="allowed"):
        env.reset(options={"param": {}})
    with pytest.raises(KeyError, match="slide_puck"):
        OneStepEnv("no_such_task")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="velocity"):
        env.step(np.array([0.0, 5.0]))


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_rgb_array_render(name):
    env = OneStepEnv(name, render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except RenderUnavailableError as exc:
        pytest.skip(str(exc))
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8 and frame.std() > 1.0
    env.step(env.task.sample_actions(env._state[None], np.random.default_rng(0))[0])
    after = env.render()
    assert after.shape == frame.shape and not np.array_equal(after, frame)
    assert OneStepEnv(name).render() is None
