"""Roll about the scan direction: its clipping and reward, the tilt state on a tilted plane,
the roll about the laser line's centre, the controller's law, plan_passes(roll=) and the
pitch smoothing of a rolled pass."""

from dataclasses import replace

import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.control import Controller, feedback, preview, recovery_action
from inspectsdk.part import from_arrays
from inspectsdk.planner import smooth_pitch
from inspectsdk.policy import PolicyError, RolledPolicy, load_policy
from inspectsdk.scan import (
    ROLL_NAMES,
    BatchScan,
    EnvConfig,
    action_dim,
    clip_action,
    clip_roll,
    obs_dim,
    obs_names,
    reward_roll,
    roll_about_line,
    rot_x,
)

ROLL = EnvConfig(roll=True)


def tilted_plane(degrees: float):
    """A 300 mm plate whose top is tilted ``degrees`` across the pass (about x, the centre
    pass's direction), its centre 50 mm up."""
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.02))
    box.apply_transform(trimesh.transformations.rotation_matrix(np.radians(degrees), [1, 0, 0]))
    box.apply_translation([0, 0, 0.05])
    return from_arrays(box.vertices, box.faces, name="tilted")


def test_roll_clipping_follows_the_tilts_sign():
    roll = np.array([0.5, -0.5, 0.5, -0.5, 0.3])
    beta = np.array([0.1, 0.1, -0.1, -0.1, 0.0])
    # rolling by +Δφ raises β: β > 0 allows only Δφ <= 0, β < 0 only Δφ >= 0
    np.testing.assert_array_equal(clip_roll(roll, beta), [0.0, -0.5, 0.5, 0.0, 0.3])
    a = np.tile([0.5, 0.0, 0.0, 0.5], (3, 1))
    seen = np.array([True, True, False])
    out = clip_action(a, np.full(3, 0.1), np.zeros(3), seen, 0.1, np.array([0.2, -0.2, 0.2]))
    np.testing.assert_array_equal(out[:, 3], [0.0, 0.5, 0.5])  # nothing clipped unseen
    with pytest.raises(ValueError, match="needs the profiles' tilt"):
        clip_action(a, np.full(3, 0.1), np.zeros(3), seen, 0.1)


def test_roll_reward_term():
    cfg = EnvConfig(roll=True)
    beta = np.radians([0.0, 15.0, -15.0, 40.0])
    r = reward_roll(beta, np.array([True, True, True, True]), cfg)
    np.testing.assert_allclose(r, [0.0, -0.5, -0.5, -1.0])
    assert reward_roll(np.zeros(1), np.array([False]), cfg)[0] == -1.0


def test_the_roll_turns_about_the_lines_centre():
    W_d = 0.1
    T = roll_about_line(np.radians([0.0, 20.0, -35.0]), W_d)
    centre = np.array([0.0, 0.0, W_d, 1.0])
    for Ti in T:
        np.testing.assert_allclose(Ti @ centre, centre, atol=1e-15)  # the centre stays
        np.testing.assert_allclose(Ti[:3, :3] @ Ti[:3, :3].T, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(Ti[:3, 1], [0, 1, 0], atol=1e-15)  # about y_s


def test_the_state_has_the_roll_and_the_tilt():
    assert obs_names(ROLL)[-2:] == ROLL_NAMES and obs_dim(ROLL) == 9
    assert action_dim(ROLL) == 4 and action_dim(EnvConfig()) == 3
    pv = replace(ROLL, preview_m=0.005)
    assert obs_names(pv)[7:] == ("alpha_ahead", "distance_ahead", "roll", "tilt")
    with pytest.raises(ValueError, match="roll_step_rad"):
        EnvConfig(roll=True, roll_step_rad=0.0)


@pytest.mark.parametrize("degrees", [12.0, -25.0])
def test_the_tilt_of_a_tilted_plane_and_the_roll_that_levels_it(degrees):
    """On a plane tilted across the line, the first profile's tilt β is the plane's (known
    answer), and the scan starts rolled by -β, where the tilt it sees is 0."""
    part = tilted_plane(degrees)
    sensor = isk.SensorSpec(n_points=128)
    cfg = replace(ROLL, noise=False)
    scan = BatchScan(part, [isk.centre_pass(part)], sensor, cfg)
    scan.sense(np.arange(1))  # the nominal pose, not rolled yet
    beta0 = float(scan.beta[0])
    assert abs(np.degrees(beta0)) == pytest.approx(abs(degrees), abs=1e-3)
    obs = scan.reset()
    assert np.degrees(scan.phi[0]) == pytest.approx(-np.degrees(beta0), abs=1e-9)
    assert abs(np.degrees(scan.beta[0])) < 1e-3
    names = obs_names(cfg)
    assert obs[0, names.index("roll")] == pytest.approx(scan.phi[0] / cfg.roll_limit_rad, abs=1e-6)
    assert abs(obs[0, names.index("tilt")]) < 1e-4
    # the line's centre stayed on the pass's vertical plane, at the part
    T = scan.poses()[0]
    centre = T[:3, 3] + sensor.working_distance_m * T[:3, 2]
    assert abs(centre[1]) < 1e-9


def test_the_controllers_roll_law():
    sensor = isk.SensorSpec()
    c = feedback(sensor, ROLL)
    assert c.W.shape == (4, obs_dim(ROLL))
    obs = np.zeros((2, obs_dim(ROLL)))
    obs[:, 6] = 0.5
    beta = np.radians([0.5, -0.3])
    obs[:, obs_names(ROLL).index("tilt")] = beta / ROLL.alpha_norm_rad
    a = c(obs)
    np.testing.assert_allclose(a[:, 3], -c.g_roll * beta / ROLL.roll_step_rad)
    # the preview controller keeps the same roll, its other actions its own
    pv = preview(sensor, replace(ROLL, preview_m=0.005, depth_statistic="median"))
    obs_pv = np.zeros((2, obs_dim(pv.config)))
    obs_pv[:, 6] = 0.5
    obs_pv[:, -1] = beta / ROLL.alpha_norm_rad
    np.testing.assert_allclose(pv(obs_pv)[:, 3], a[:, 3])
    two = preview(sensor)(obs_pv[:, :-2])
    np.testing.assert_allclose(pv(obs_pv)[:, :3], two)
    # blind: the roll turns back towards the nominal orientation
    obs[:, obs_names(ROLL).index("roll")] = np.radians(0.5) / ROLL.roll_limit_rad
    rec = recovery_action(obs, sensor, ROLL)
    np.testing.assert_allclose(rec[:, 3], -np.radians(0.5) / ROLL.roll_step_rad)


def test_plan_with_roll_levels_the_line_on_a_tilted_plane():
    part = tilted_plane(20.0)
    sensor = isk.SensorSpec(n_points=256)
    passes = [isk.centre_pass(part)]
    two = isk.plan_passes(part, passes, sensor, policy="feedback", roll=False)
    rolled = isk.plan_passes(part, passes, sensor, policy="feedback", roll=True)
    assert rolled.planner == "feedback" and two.planner == "feedback (no roll)"
    m2, mr = isk.evaluate(part, two, sensor), isk.evaluate(part, rolled, sensor)
    assert m2.incidence_mae_deg == pytest.approx(20.0, abs=0.05)
    assert mr.incidence_mae_deg < 0.2 and mr.distance_mae_mm < 0.05 < m2.distance_mae_mm
    assert np.abs(np.degrees(rolled[0].roll_rad)) == pytest.approx(20.0, abs=0.1)
    assert not two[0].roll_rad.any()
    # the shipped two-DOF policy rolls by the controller's law; its other actions its own
    default = isk.plan_passes(part, passes, sensor, roll=True)
    assert default.planner == "default"
    assert isk.evaluate(part, default, sensor).incidence_mae_deg < 0.2


def test_a_rolled_policy_and_its_config():
    sensor = isk.SensorSpec()
    inner = load_policy("default", sensor)
    rolled = RolledPolicy(inner, sensor, inner.env_config)
    cfg = rolled.env_config
    assert cfg.roll and obs_dim(cfg) == obs_dim(inner.env_config) + 2
    obs = np.random.default_rng(0).uniform(-1, 1, (16, obs_dim(cfg))).astype(np.float32)
    a = rolled(obs)
    np.testing.assert_allclose(a[:, :3], inner(obs[:, :-2]))
    np.testing.assert_allclose(a[:, 3], Controller(sensor, cfg).linear(obs)[:, 3])
    assert str(rolled) == str(inner)  # errors name the policy given


def test_a_policy_giving_three_actions_under_the_roll_is_refused():
    part = tilted_plane(10.0)

    def three(obs):
        return np.zeros((len(obs), 3))

    three.env_config = ROLL  # claims the roll, gives three actions
    with pytest.raises(PolicyError, match=r"expected \(1, 4\)"):
        isk.plan_passes(part, [isk.centre_pass(part)], policy=three)

    def four(obs):
        return np.zeros((len(obs), 4))

    four.env_config = ROLL
    with pytest.raises(PolicyError, match="cannot plan with roll=False"):
        isk.plan_passes(part, [isk.centre_pass(part)], policy=four, roll=False)


def test_smoothing_a_rolled_pass_keeps_origin_and_pose_form():
    """Smoothed, each pose is still R_pass·Rx(θ') rolled by φ' about the line's centre, with
    the un-rolled origin where the planner put it."""
    part = isk.parts.random_surface(np.random.default_rng(4), 0.4, across="twist")
    sensor = isk.SensorSpec(n_points=128)
    W_d = sensor.working_distance_m
    plan = isk.plan_passes(
        part, [isk.centre_pass(part)], sensor, policy="feedback", roll=True, pitch_smoothing=0
    )
    raw = plan[0]
    assert np.ptp(raw.roll_rad) > np.radians(5)
    smooth = smooth_pitch(raw, 2.0, W_d)
    assert np.abs(np.diff(smooth.roll_rad, 2)).mean() < np.abs(np.diff(raw.roll_rad, 2)).mean()
    unroll = lambda t: t.T_part_sensor @ np.linalg.inv(roll_about_line(t.roll_rad, W_d))  # noqa: E731
    a, b = unroll(raw), unroll(smooth)
    np.testing.assert_allclose(a[:, :3, 3], b[:, :3, 3], atol=1e-12)
    R_pass = raw.scan_pass.R_part_sensor
    np.testing.assert_allclose(b[:, :3, :3], R_pass @ rot_x(smooth.pitch_rad), atol=1e-12)
    with pytest.raises(ValueError, match="working_distance_m"):
        smooth_pitch(raw, 2.0)


def test_procedural_surfaces_across_the_pass():
    rng = np.random.default_rng(1)
    flat = isk.parts.random_surface(np.random.default_rng(1), 0.4)
    same = isk.parts.random_surface(np.random.default_rng(1), 0.4, across="none")
    assert np.isclose(flat.bounds[:, 0], same.bounds[:, 0]).all()  # the same profile
    tilt = isk.parts.random_surface(rng, 0.4, across="tilt")
    top = tilt.face_normals[:, 2] > 0.5
    across = np.degrees(np.arctan2(np.abs(tilt.face_normals[top, 1]), 1.0))
    assert 10 < np.median(across) < 45
    with pytest.raises(ValueError, match="across='sideways'"):
        isk.parts.random_surface(rng, 0.4, across="sideways")
