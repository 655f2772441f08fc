"""Tests of the single-step tasks (Slide Puck, Push Box): interface, validation, sensitivity of
every varied parameter, determinism, batched == reference loop, and physics sanity."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (headless rendering)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from iida_lite.envs import (  # noqa: E402
    SINGLE_STEP_TASKS,
    STATUS_NOT_STOPPED,
    STATUS_OFF_TABLE,
    STATUS_OK,
    STATUS_START_OVERLAP,
    SimResult,
    get_task,
)
from iida_lite.envs.render import RenderUnavailableError  # noqa: E402
from iida_lite.envs.scene import GRAVITY, tilted_gravity, yaw_from_quat  # noqa: E402

POSITION_TOL = 1e-3
"""A varied parameter must move the end position by more than this (m) at both range ends."""

# A fixed state and action per task that make every parameter matter:
# * Slide Puck: a 0.3 m/s slide at 45 degrees, so wind and tilt along x and y both act on a
#   sliding puck; mass acts through damping (b/m) and wind drag (F/m) at the nominal damping.
# * Push Box: an off-centre push (3 cm from the centre line) that rotates the box, so the pusher
#   slides along the face (pusher friction), the floor friction resists the turn, and the offset
#   top mass changes the turn.
SENSITIVITY_CASES = {
    "slide_puck": (np.array([0.0, 0.0]), np.array([np.pi / 4, 0.3])),
    "push_box": (np.array([0.0, 0.0, 0.0, 1.0]), np.array([-0.2, 0.03, 0.0, 0.2])),
}


def _batch(task, params, state, action):
    """Broadcast one state and action over ``params (E, dp)`` into (E, 1, .) arrays."""
    params = np.atleast_2d(params)
    e = len(params)
    return (params, np.tile(state, (e, 1, 1)), np.tile(action, (e, 1, 1)))


def _sampled_batch(task, n_env, k, seed):
    rng = np.random.default_rng(seed)
    params = task.space.sample_uniform(n_env, rng)
    states = task.sample_states(n_env * k, rng)
    actions = task.sample_actions(states, rng)
    return (params, states.reshape(n_env, k, -1), actions.reshape(n_env, k, -1))


# ----------------------------------------------------------------------------- registry
def test_registry_names_and_unknown_task():
    assert SINGLE_STEP_TASKS == ("slide_puck", "push_box")
    for name in SINGLE_STEP_TASKS:
        task = get_task(name)
        assert task.name == name
        assert get_task(name) is task
    with pytest.raises(KeyError, match="slide_puck"):
        get_task("hopper")


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_interface_shapes_and_sampling(name):
    task = get_task(name)
    ds, da = task.state_dim, task.action_dim
    assert len(task.state_names) == ds and len(task.action_names) == da
    assert task.action_low.shape == (da,) and task.action_high.shape == (da,)
    assert np.all(task.action_low < task.action_high)
    rng = np.random.default_rng(0)
    states = task.sample_states(50, rng)
    actions = task.sample_actions(states, rng)
    assert states.shape == (50, ds) and actions.shape == (50, da)
    task.validate_states(states)
    np.testing.assert_array_equal(task.validate_actions(actions), actions)
    assert task.space.dim == {"slide_puck": 8, "push_box": 5}[name]


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_full_physics_state_layout(name):
    """The batched path writes qpos at FULLPHYSICS offset 1 (after time), qvel after it."""
    task = get_task(name)
    model = task.build_model(task.space.nominal())
    data = mujoco.MjData(model)
    data.time = 0.25
    data.qpos[:] = np.arange(model.nq) + 1.0
    data.qvel[:] = -(np.arange(model.nv) + 1.0)
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    assert state[0] == 0.25
    np.testing.assert_array_equal(state[1:1 + model.nq], data.qpos)
    np.testing.assert_array_equal(state[1 + model.nq:1 + model.nq + model.nv], data.qvel)
    x0 = task._initial_states(model, data.qpos[None, :])
    np.testing.assert_array_equal(x0[0, 1:1 + model.nq], data.qpos)


# ----------------------------------------------------------------------------- sensitivity
@pytest.fixture(scope="module", params=SINGLE_STEP_TASKS)
def sensitivity(request):
    """End positions for the nominal parameters and each parameter at its low and high end."""
    task = get_task(request.param)
    state, action = SENSITIVITY_CASES[task.name]
    nominal = task.space.nominal()
    rows = [nominal]
    for j in range(task.space.dim):
        for value in (task.space.low[j], task.space.high[j]):
            row = nominal.copy()
            row[j] = value
            rows.append(row)
    result = task.simulate(*_batch(task, np.array(rows), state, action))
    return task, result


def test_every_parameter_changes_the_outcome(sensitivity):
    task, result = sensitivity
    end = result.next_states[:, 0, :2]
    assert np.all(result.status == STATUS_OK), result.summary()
    weak = []
    for j, name in enumerate(task.space.names):
        for end_idx, label in ((1 + 2 * j, "low"), (2 + 2 * j, "high")):
            moved = np.linalg.norm(end[end_idx] - end[0])
            if moved <= POSITION_TOL:
                weak.append(f"{name} at its {label} end moved s' by {moved * 1e3:.3f} mm")
    assert not weak, f"{task.name}: parameters without effect (> {POSITION_TOL * 1e3} mm): {weak}"


def test_push_box_offset_turns_the_box():
    """com_offset makes a centred push turn the box, in opposite directions for +/- offsets."""
    task = get_task("push_box")
    rows = np.tile(task.space.nominal(), (3, 1))
    rows[:, 0] = [0.0, -0.14, 0.14]
    res = task.simulate(*_batch(task, rows, np.array([0.0, 0.0, 0.0, 1.0]),
                                np.array([-0.2, 0.0, 0.0, 0.2])))
    yaw = np.arctan2(res.next_states[:, 0, 2], res.next_states[:, 0, 3])
    assert abs(yaw[0]) < np.deg2rad(1.0)
    assert yaw[1] * yaw[2] < 0 and min(abs(yaw[1]), abs(yaw[2])) > np.deg2rad(10.0)


def test_masses_go_through_the_compiler():
    """Geom masses edited in the spec give consistent inertia and centre of mass."""
    puck = get_task("slide_puck")
    light = puck.space.nominal()
    heavy = light.copy()
    heavy[puck.space.index("puck_mass")] = 0.4
    m_light, m_heavy = puck.build_model(light), puck.build_model(heavy)
    b = mujoco.mj_name2id(m_light, mujoco.mjtObj.mjOBJ_BODY, "puck")
    ratio = 0.4 / light[puck.space.index("puck_mass")]
    np.testing.assert_allclose(m_heavy.body_mass[b] / m_light.body_mass[b], ratio)
    np.testing.assert_allclose(m_heavy.body_inertia[b] / m_light.body_inertia[b], ratio)

    box = get_task("push_box")
    p = box.space.nominal()
    p[box.space.index("com_offset")] = 0.1
    model = box.build_model(p)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "box")
    total = p[box.space.index("box_mass")] + 0.5
    np.testing.assert_allclose(data.subtree_com[body][1], 0.5 * 0.1 / total, rtol=1e-9)


def test_pair_frictions_are_means():
    box = get_task("push_box")
    p = box.space.from_dict({"box_friction": 0.8, "floor_friction": 1.2, "pusher_friction": 1.3})
    model = box.build_model(p)
    floor_pair = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, "box_floor")
    pusher_pair = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, "box_pusher")
    np.testing.assert_allclose(model.pair_friction[floor_pair, :2], [1.0, 1.0])
    np.testing.assert_allclose(model.pair_friction[pusher_pair, :2], [1.05, 1.05])
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)

    puck = get_task("slide_puck")
    model = puck.build_model(puck.space.from_dict({"floor_friction": 0.02,
                                                    "puck_friction": 0.1}))
    pair = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, "puck_table")
    np.testing.assert_allclose(model.pair_friction[pair, :2], [0.06, 0.06])
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_tilt_rotates_gravity():
    g = tilted_gravity(0.0, 1.0)
    np.testing.assert_allclose(g[0], GRAVITY * np.sin(np.deg2rad(1.0)))
    g = tilted_gravity(1.0, 0.0)
    np.testing.assert_allclose(g[1], -GRAVITY * np.sin(np.deg2rad(1.0)))
    np.testing.assert_allclose(np.linalg.norm(tilted_gravity(0.7, -0.4)), GRAVITY)


# ----------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_batched_equals_loop_and_is_deterministic(name):
    task = get_task(name)
    params, states, actions = _sampled_batch(task, 3, 3, seed=7)
    batched = task.simulate(params, states, actions, nthread=2)
    again = task.simulate(params, states, actions, nthread=1)
    loop = task.simulate_loop(params, states, actions)
    for other in (again, loop):
        np.testing.assert_array_equal(batched.next_states, other.next_states)
        np.testing.assert_array_equal(batched.status, other.status)
        np.testing.assert_array_equal(batched.duration_s, other.duration_s)
    assert batched.next_states.shape == states.shape
    assert batched.status.dtype == np.int8 and batched.status.shape == states.shape[:2]


def test_chunking_does_not_change_results(monkeypatch):
    task = get_task("slide_puck")
    params, states, actions = _sampled_batch(task, 2, 3, seed=3)
    reference = task.simulate(params, states, actions)
    monkeypatch.setattr(task, "chunk_steps", 37)
    monkeypatch.setattr(task, "max_active_rows", 4)
    chunked = task.simulate(params, states, actions)
    np.testing.assert_array_equal(reference.next_states, chunked.next_states)
    np.testing.assert_array_equal(reference.duration_s, chunked.duration_s)


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_trajectory_ends_at_next_state(name):
    task = get_task(name)
    params, states, actions = _sampled_batch(task, 1, 1, seed=11)
    path = task.trajectory(params[0], states[0, 0], actions[0, 0], stride=5)
    result = task.simulate(params, states, actions)
    assert path.ndim == 2 and path.shape[1] == task.state_dim and len(path) > 2
    np.testing.assert_allclose(path[0, :2], states[0, 0, :2], atol=1e-12)
    np.testing.assert_array_equal(path[-1], result.next_states[0, 0])


def test_summary_counts():
    status = np.array([[0, 0, 1], [2, 3, 0]], dtype=np.int8)
    res = SimResult(np.zeros((2, 3, 2)), status, np.zeros((2, 3)))
    assert res.summary() == {"ok": 3, "not_stopped": 1, "off_table": 1, "start_overlap": 1,
                             "total": 6}


# ----------------------------------------------------------------------------- validation
def _forbid_simulation(monkeypatch, task):
    def fail(*args, **kwargs):
        raise AssertionError("simulation started before validation finished")

    monkeypatch.setattr(task, "build_model", fail)


@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_bad_inputs_raise_before_simulating(name, monkeypatch):
    task = get_task(name)
    params, states, actions = _sampled_batch(task, 2, 2, seed=0)
    _forbid_simulation(monkeypatch, task)
    bad_params = params.copy()
    bad_params[0, 0] = task.space.high[0] + 1.0
    nan_states = states.copy()
    nan_states[1, 0, 0] = np.nan
    far_actions = actions.copy()
    far_actions[0, 1, -1] = task.action_high[-1] * 10
    nan_actions = actions.copy()
    nan_actions[0, 0, 0] = np.nan
    cases = [
        ((params[0], states, actions), "shape"),
        ((params, states[0], actions), "shape"),
        ((params, states, actions[:, :1]), "shape"),
        ((params, states[..., :1], actions), "shape"),
        ((params, states, actions[..., :1]), "shape"),
        ((params[:1], states, actions), "E=1"),
        ((bad_params, states, actions), task.space.names[0]),
        ((params, nan_states, actions), "finite"),
        ((params, states, nan_actions), "finite"),
        ((params, states, far_actions), task.action_names[-1].split()[0]),
    ]
    for args, message in cases:
        for method in (task.simulate, task.simulate_loop):
            with pytest.raises(ValueError, match=message):
                method(*args)


def test_validate_actions_names_bounds_and_tolerates_float32():
    task = get_task("slide_puck")
    with pytest.raises(ValueError, match=r"velocity.*\[0\.1, 0\.4\]"):
        task.validate_actions([[0.0, 1.0]])
    edge = np.array([[np.float32(np.pi), np.float32(0.4)]], dtype=np.float32)
    assert np.all(task.validate_actions(edge) <= task.action_high)
    with pytest.raises(ValueError, match="sin_yaw"):
        get_task("push_box").validate_states([[0.0, 0.0, 0.5, 0.5]])
    with pytest.raises(ValueError, match="puck_x"):
        task.validate_states([[2.0, 0.0]])


# ----------------------------------------------------------------------------- physics
@pytest.mark.parametrize(("mu", "speed", "angle"), [(0.03, 0.35, 0.7), (0.08, 0.25, -2.0)])
def test_slide_length_matches_coulomb(mu, speed, angle):
    """No wind, tilt or damping: the slide after release is v^2 / (2 mu g) within 3%."""
    task = get_task("slide_puck")
    params = task.space.from_dict({"floor_friction": mu, "puck_friction": mu, "damping": 1e-4})
    state, action = np.array([0.1, -0.1]), np.array([angle, speed])
    path = task.trajectory(params, state, action, stride=1)
    release = int(round((task.push_distance / speed) / task.dt))  # the pusher starts braking
    v_release = np.linalg.norm(path[release + 1] - path[release - 1]) / (2 * task.dt)
    slide = np.linalg.norm(path[-1] - path[release])
    assert abs(v_release / speed - 1.0) < 0.05
    assert slide == pytest.approx(v_release ** 2 / (2 * mu * GRAVITY), rel=0.03)
    direction = (path[-1] - state) / np.linalg.norm(path[-1] - state)
    np.testing.assert_allclose(direction, [np.cos(angle), np.sin(angle)], atol=1e-3)


def test_status_codes():
    puck = get_task("slide_puck")
    # Tilted by sqrt(2) degrees towards +x+y, beyond the friction angle of mu = 0.02: pushed
    # across the slope, the puck curves downhill and never stops.
    steep = puck.space.from_dict({"floor_friction": 0.02, "puck_friction": 0.02,
                                  "table_tilt_x": -1.0, "table_tilt_y": 1.0, "damping": 1e-4})
    nominal = puck.space.nominal()
    params = np.stack([steep, nominal])
    states = np.array([[[-1.0, -1.0]], [[1.45, 0.0]]])
    actions = np.array([[[3 * np.pi / 4, 0.1]], [[0.0, 0.4]]])
    res = puck.simulate(params, states, actions)
    assert res.status[0, 0] == STATUS_NOT_STOPPED
    assert res.duration_s[0, 0] == pytest.approx(10.0)
    assert res.status[1, 0] == STATUS_OFF_TABLE
    assert res.next_states[1, 0, 0] > puck.table_half_extent

    box = get_task("push_box")
    state = np.array([0.1, 0.0, 0.0, 1.0])
    res = box.simulate(box.space.nominal()[None], state[None, None],
                       np.array([[[0.1, 0.0, 0.0, 0.2]]]))
    assert res.status[0, 0] == STATUS_START_OVERLAP
    np.testing.assert_array_equal(res.next_states[0, 0], state)
    assert res.duration_s[0, 0] == 0.0


def test_sampled_box_pushes_move_the_box():
    task = get_task("push_box")
    params, states, actions = _sampled_batch(task, 4, 8, seed=5)
    res = task.simulate(params, states, actions)
    moved = np.linalg.norm(res.next_states[..., :2] - states[..., :2], axis=-1)
    assert np.mean(moved > 0.01) >= 0.9
    assert np.all(res.status == STATUS_OK), res.summary()
    np.testing.assert_allclose(np.sum(res.next_states[..., 2:] ** 2, axis=-1), 1.0, atol=1e-12)


def test_yaw_observation_round_trip():
    yaw = np.linspace(-3.0, 3.0, 7)
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=-1)
    np.testing.assert_allclose(yaw_from_quat(quat), yaw, atol=1e-12)


# ----------------------------------------------------------------------------- rendering
@pytest.mark.parametrize("name", SINGLE_STEP_TASKS)
def test_render_frame(name):
    task = get_task(name)
    params, states, actions = _sampled_batch(task, 1, 1, seed=2)
    try:
        frame = task.render(params[0], states[0, 0], actions[0, 0], t=0.2, width=160,
                            height=120)
    except RenderUnavailableError as exc:
        pytest.skip(str(exc))
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 1.0


def test_render_enlarges_framebuffer():
    task = get_task("slide_puck")
    try:
        frame = task.render(task.space.nominal(), [0.0, 0.0], [0.0, 0.2], width=800, height=600)
    except RenderUnavailableError as exc:
        pytest.skip(str(exc))
    assert frame.shape == (600, 800, 3)
