"""Robots and IK along plans on the shipped arms and plugins (each plugin's contract test lives
beside it, in plugins/*/tests)."""

import math

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import _plugins
from inspectsdk.errors import PluginNotFoundError
from inspectsdk.robot import RobotDescription, RobotDescriptionError, load_robot

ROBOTS = ["ur3e", "ur5", "ur10", "panda"]
PLUGINS = ["pinocchio", "placo"]


def dh_forward(q):
    """UR3e forward kinematics straight from Universal Robots' DH table."""
    d = [0.15185, 0, 0, 0.13105, 0.08535, 0.0921]
    a = [0, -0.24355, -0.2132, 0, 0, 0]
    alpha = [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0]
    T = np.eye(4)
    for i in range(6):
        ct, st = math.cos(q[i]), math.sin(q[i])
        ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, a[i] * ct],
                [st, ct * ca, -ct * sa, a[i] * st],
                [0, sa, ca, d[i]],
                [0, 0, 0, 1],
            ]
        )
    return T


@pytest.mark.parametrize("plugin", PLUGINS)
def test_ur3e_matches_published_dh(plugin):
    kin = load_robot("ur3e", plugin).kinematics
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-2 * math.pi, 2 * math.pi, 6)
        np.testing.assert_allclose(kin.forward(q), dh_forward(q), atol=1e-9)


def test_ur3e_limits_from_the_data_sheet():
    d = load_robot("ur3e").description
    np.testing.assert_allclose(d.upper, 2 * math.pi)
    np.testing.assert_allclose(np.degrees(d.velocity), [180, 180, 180, 360, 360, 360])


def test_example_robot_data_is_read_in_place():
    d = load_robot("ur5").description
    assert "example-robot-data" in str(d.urdf_path) and d.urdf_path.is_file()
    assert load_robot("panda").description.dof == 7


def pen_holder_scene():
    part = isk.parts.pen_holder()
    sensor = isk.SensorSpec()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], sensor, policy="feedback")
    # the part in front of the UR3e, on its table (z = 0), under the home pose
    T_base_part = np.eye(4)
    T_base_part[:3, 3] = [-0.30, -0.13, 0.0]
    return part, plan, T_base_part


@pytest.mark.parametrize("plugin", PLUGINS)
def test_ik_along_a_real_plan(plugin):
    _, plan, T_bp = pen_holder_scene()
    robot = load_robot("ur3e", plugin)
    joints = robot.solve(plan, T_bp)
    assert joints.ok, joints.report()
    kin, T_fs = robot.kinematics, robot.description.T_flange_sensor
    q = joints[0].q
    for i in range(0, len(q), 7):
        T = T_bp @ plan[0].T_part_sensor[i]
        got = kin.forward(q[i]) @ T_fs
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) < 1e-5
        cos = (np.trace(got[:3, :3].T @ T[:3, :3]) - 1) / 2
        assert np.arccos(np.clip(cos, -1, 1)) < 1e-4
    assert np.abs(np.diff(q, axis=0)).max() < 0.05  # continuous: no configuration jump


def test_car_door_is_unreachable_for_the_ur3e_with_indices():
    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    passes = isk.boustrophedon(door, sensor)[:2]
    plan = isk.plan_passes(door, passes, sensor, policy="straight")
    T_bp = np.eye(4)
    T_bp[:3, 3] = [-0.45, -0.13, -0.1]
    joints = load_robot("ur3e", "pinocchio").solve(plan, T_bp)
    assert not joints.ok
    fails = joints[0].failures
    assert fails and all(
        r in ("out of reach", "no IK solution within the joint limits", "jump") for _, r in fails
    )
    assert any(r == "out of reach" for _, r in fails)
    idx = [i for i, _ in fails]
    assert np.isnan(joints[0].q[idx]).all() or any(r == "jump" for _, r in fails)
    report = joints.report()
    assert "pass 0" in report and "out of reach" in report


def test_unknown_robot_and_plugin_names():
    with pytest.raises(PluginNotFoundError, match=r"'ur3'.*Installed: .*ur3e.*Did you mean: ur3e"):
        load_robot("ur3")
    with pytest.raises(PluginNotFoundError, match=r"'pinochio'.*Did you mean: pinocchio"):
        load_robot("ur3e", "pinochio")


def test_urdf_without_the_flange(tmp_path):
    from inspectsdk_ur3e import URDF

    with pytest.raises(RobotDescriptionError, match=r"no frame 'flange_link'.*tool0"):
        RobotDescription.from_urdf("mine", URDF, "base_link", "flange_link", 1.0)


def test_limits_missing_from_a_description(tmp_path):
    from inspectsdk_ur3e import URDF

    text = URDF.read_text().replace('velocity="3.141592653589793" ', "", 1)
    path = tmp_path / "nolimit.urdf"
    path.write_text(text)
    with pytest.raises(RobotDescriptionError, match="joint 'shoulder_pan_joint' has no velocity"):
        RobotDescription.from_urdf("mine", path, "base_link", "tool0", 1.0)
    with pytest.raises(RobotDescriptionError, match="acceleration limits must be > 0"):
        RobotDescription.from_urdf("mine", URDF, "base_link", "tool0", 0.0)


def test_nan_pose_in_plan():
    _, plan, T_bp = pen_holder_scene()
    T_bad = T_bp.copy()
    T_bad[0, 3] = np.nan
    with pytest.raises(isk.errors.PoseError, match="T_base_part"):
        load_robot("ur3e").solve(plan, T_bad)


def test_plugins_are_registered():
    assert {"pinocchio", "placo"} <= set(_plugins.available("inspectsdk.kinematics"))
    assert set(ROBOTS) <= set(_plugins.available("inspectsdk.robots"))


def test_car_door_on_a_fixture_is_reached_by_the_ur10():
    """The benchmark's placement: the outermost passes (the hardest) reach with no jump."""
    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    passes = isk.boustrophedon(door, sensor)
    plan = isk.plan_passes(door, [passes[0], passes[-1]], sensor, policy="straight")
    T_bp = np.eye(4)  # standing up 0.8 m in front of the base, centre 0.2 m up
    T_bp[:3, :3] = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T_bp[:3, 3] = [0.8, 0.0, 0.2]
    joints = load_robot("ur10", "pinocchio").solve(plan, T_bp)
    assert joints.ok, joints.report()
    assert all(len(p.q) > 2000 for p in joints)


def test_the_reach_report_gives_runs_of_failed_poses():
    from inspectsdk.robot.ik import JointPath, JointPaths, _ranges

    assert _ranges([0, 1, 2, 5, 7, 8]) == "0-2, 5, 7-8"
    failures = tuple((i, "out of reach") for i in (0, 1, 2, 40, 41))
    path = JointPath(np.full((50, 6), np.nan), np.zeros(50, bool), failures, 0, np.arange(50))
    report = JointPaths((path,), "ur3e", np.eye(4), np.eye(4)).report()
    assert report == "pass 0: 5 of 50 poses failed (out of reach): poses 0-2, 40-41"
