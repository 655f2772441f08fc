"""The multi-step families: layout, edits through MjSpec, sensitivity, determinism, reset poses."""

import itertools
import math

import mujoco
import numpy as np
import pytest

from iida_lite.data.relabel import random_transitions, relabel
from iida_lite.envs.bodies import HumanoidFamily, get_body, gym_asset, size_signature
from iida_lite.envs.registry import BODIES

SENSITIVITY_TOL = 1e-5
"""Minimal max-abs change of the next state (state units: m, rad, m/s, rad/s) that a parameter at
either end of its range must cause in one control step. Measured smallest: Hopper leg_radius,
1.1e-4."""

STATE_DIMS = {"hopper": (6, 6), "swimmer": (5, 5), "humanoid": (24, 23)}
OBS_DIMS = {"hopper": 11, "swimmer": 8, "humanoid": 45}


def fixed_transition(family):
    """A reachable state (after 19 random control steps) and an action, both fixed by seed."""
    s, a = random_transitions(family, 20, np.random.default_rng(0))
    return s[-1:], a[-1:]


def test_unknown_body_lists_the_allowed_names():
    with pytest.raises(KeyError, match="hopper"):
        get_body("walker")


@pytest.mark.parametrize("name", BODIES)
def test_state_is_raw_qpos_qvel_and_fullphysics_is_time_qpos_qvel(name):
    f = get_body(name)
    nq, nv = STATE_DIMS[name]
    assert (f.nq, f.nv, f.state_dim, len(f.state_names)) == (nq, nv, nq + nv, nq + nv)
    assert f.nstate == 1 + nq + nv
    m = f.nominal_model
    d = mujoco.MjData(m)
    s = f.initial_states(1, np.random.default_rng(1))[0]
    x = f.to_fullphysics(s[None])[0]
    mujoco.mj_setState(m, d, x, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    np.testing.assert_array_equal(np.concatenate([d.qpos, d.qvel]), s)
    assert f.observation(s).shape == (OBS_DIMS[name],)
    assert f.frame_skip == {"hopper": 4, "swimmer": 4, "humanoid": 5}[name]


def test_hopper_observation_clips_velocities_but_the_state_does_not():
    f = get_body("hopper")
    s = np.zeros(12)
    s[1], s[8] = 1.25, 30.0
    obs = f.observation(s)
    assert obs[7] == 10.0 and s[8] == 30.0


@pytest.mark.parametrize("name", BODIES)
def test_every_parameter_changes_the_one_step_dynamics(name):
    """Nominal vs each parameter at its low and high end (others nominal): the next states of a
    fixed (s, a) differ by more than SENSITIVITY_TOL; ends equal to the nominal value (Hopper's
    thigh radius 0.05 is the top of its range) are compared with the other end instead."""
    f = get_body(name)
    s, a = fixed_transition(f)
    rows = [f.space.nominal()]
    for j in range(f.space.dim):
        for v in (f.space.low[j], f.space.high[j]):
            p = f.space.nominal()
            p[j] = v
            rows.append(p)
    nxt = relabel(f, f.build_models(np.array(rows)), s, a, nthread=1)[:, 0]
    nominal = nxt[0]
    ends = nxt[1:].reshape(f.space.dim, 2, -1)
    for j, pname in enumerate(f.space.names):
        span = f.space.high[j] - f.space.low[j]
        for k, end in enumerate((f.space.low[j], f.space.high[j])):
            far = abs(end - f.space.nominal()[j]) > 0.01 * span
            ref = nominal if far else ends[j, 1 - k]
            delta = np.max(np.abs(ends[j, k] - ref))
            assert delta > SENSITIVITY_TOL, f"{name}.{pname} at {end}: max |ds'| = {delta:.2e}"


@pytest.mark.parametrize("name", BODIES)
def test_building_and_stepping_is_bit_identical_twice(name):
    f = get_body(name)
    rng = np.random.default_rng(3)
    p = f.space.sample_uniform(1, rng)[0]
    s, a = fixed_transition(f)
    m1, m2 = f.build_model(p), f.build_model(p)
    for field in ("body_mass", "body_inertia", "body_ipos", "geom_size", "body_pos"):
        np.testing.assert_array_equal(getattr(m1, field), getattr(m2, field))
    first = relabel(f, [m1], s, a, nthread=1)
    f.build_model(f.space.high)  # an edit in between must leave no trace
    again = relabel(f, [f.build_model(p)], s, a, nthread=2)
    np.testing.assert_array_equal(first, again)


def test_masses_are_set_through_the_spec_and_inertia_follows():
    hop = get_body("hopper")
    p = hop.space.from_dict({"torso_mass": 2.0, "foot_mass": 6.0, "leg_radius": 0.03})
    m = hop.build_model(p)
    for k in hop.links:
        assert m.body(k).mass[0] == pytest.approx(p[hop.space.index(f"{k}_mass")], rel=1e-12)
    nominal = hop.nominal_model
    torso = m.body("torso").inertia / m.body("torso").mass
    torso0 = nominal.body("torso").inertia / nominal.body("torso").mass
    np.testing.assert_allclose(torso, torso0, rtol=1e-12)  # same shape, scaled mass
    assert not np.allclose(m.body("leg").inertia, nominal.body("leg").inertia)  # radius edit
    assert m.geom("leg_geom").size[0] == pytest.approx(0.03)

    swim = get_body("swimmer")
    p = swim.space.from_dict({"mid_mass": 45.0, "back_radius": 0.12})
    m = swim.build_model(p)
    assert m.body("mid").mass[0] == pytest.approx(45.0)
    assert m.body("back").mass[0] == pytest.approx(swim.space.nominal()[2])
    assert m.geom_size[m.body("back").geomadr[0], 0] == pytest.approx(0.12)


def test_nominal_models_equal_gymnasium_in_mass_and_geometry():
    for name in BODIES:
        f = get_body(name)
        ref = mujoco.MjModel.from_xml_path(str(gym_asset(f.xml)))
        m = f.nominal_model
        for field in ("body_mass", "body_inertia", "body_pos", "body_ipos", "geom_size",
                      "geom_pos"):
            np.testing.assert_allclose(getattr(m, field), getattr(ref, field), atol=1e-12,
                                       err_msg=f"{name}.{field}")


def test_humanoid_arm_edits_are_symmetric_and_hit_the_right_segment():
    f = get_body("humanoid")
    base = f.nominal_model
    m = f.build_model(f.space.from_dict({"lower_arm_length": 0.28, "lower_arm_mass": 4.0,
                                         "upper_arm_mass": 0.5}))
    for side, sy in (("right", -1), ("left", 1)):
        # the lower-arm length moves the forearm and the hand, not the upper arm
        np.testing.assert_array_equal(m.geom(f"{side}_uarm1").size, base.geom(f"{side}_uarm1").size)
        np.testing.assert_array_equal(m.body(f"{side}_lower_arm").pos,
                                      base.body(f"{side}_lower_arm").pos)
        np.testing.assert_allclose(m.geom(f"{side}_hand").pos, [0.30, -sy * 0.30, 0.30])
        half = m.geom(f"{side}_larm").size[1]
        assert 2 * half == pytest.approx(math.sqrt(3) * 0.28)
        assert m.body(f"{side}_lower_arm").mass[0] == pytest.approx(4.0)
        assert m.body(f"{side}_upper_arm").mass[0] == pytest.approx(0.5)
    m = f.build_model(f.space.from_dict({"upper_arm_length": 0.28, "thigh_offset": 0.2,
                                         "foot_offset": -0.5}))
    for side, sy in (("right", -1), ("left", 1)):
        np.testing.assert_allclose(m.body(f"{side}_lower_arm").pos, [0.30, sy * 0.30, -0.30])
        assert 2 * m.geom(f"{side}_uarm1").size[1] == pytest.approx(math.sqrt(3) * 0.28)
        assert m.body(f"{side}_thigh").pos[1] == pytest.approx(sy * 0.2)
        # the paper's horizontal foot offset: -0.5 puts each foot 0.05 m outward, height kept
        assert m.body(f"{side}_foot").pos[1] == pytest.approx(sy * 0.05)
        assert m.body(f"{side}_foot").pos[2] == pytest.approx(-0.45)
    vertical = HumanoidFamily(foot_axis="vertical")  # the original code's edit, as an option
    mv = vertical.build_model(vertical.space.from_dict({"foot_offset": -0.5}))
    for side in ("right", "left"):
        assert mv.body(f"{side}_foot").pos[2] == pytest.approx(-0.5)
        assert mv.body(f"{side}_foot").pos[1] == pytest.approx(0.0)
    assert f.revision != vertical.revision  # their datasets never share a cache entry
    with pytest.raises(ValueError, match="foot_axis"):
        HumanoidFamily(foot_axis="diagonal")


@pytest.mark.parametrize("name", BODIES)
def test_reset_pose_has_no_penetration_at_any_corner_and_one_signature(name):
    """Every corner of the parameter box (and the nominal): no contact with negative distance in
    the reset pose, and every model has the family's size signature (one rollout batch)."""
    f = get_body(name)
    sig = size_signature(f.nominal_model)
    corners = [f.space.nominal()] + [np.where(np.array(c), f.space.high, f.space.low)
                                     for c in itertools.product([0, 1], repeat=f.space.dim)]
    for p in corners:
        rc = f.reset_contacts(p)
        assert rc.min_distance >= 0.0, f"{name} at {p}: penetration {rc.pairs}"
        assert size_signature(f.build_model(p)) == sig


@pytest.mark.parametrize("bad, match", [
    (np.zeros(3), "shape"),
    (np.full(7, np.nan), "finite"),
    (np.array([9.0, 3.0, 2.0, 5.0, 0.05, 0.045, 0.04]), "torso_mass"),
])
def test_bad_parameters_raise_value_error(bad, match):
    with pytest.raises(ValueError, match=match):
        get_body("hopper").build_model(bad)


def test_health_rules_follow_gymnasium_v5():
    hop = get_body("hopper")
    s = np.zeros((4, 12))
    s[:, 1] = 1.25
    s[1, 1] = 0.69      # too low
    s[2, 2] = 0.21      # tilted
    s[3, 9] = 150.0     # a velocity beyond 100
    assert hop.healthy(s).tolist() == [True, False, False, False]
    hum = get_body("humanoid")
    z = np.zeros((3, 47))
    z[:, 2] = [1.4, 0.9, 2.1]
    assert hum.healthy(z).tolist() == [True, False, False]
    assert get_body("swimmer").healthy(np.zeros((2, 10))).all()
