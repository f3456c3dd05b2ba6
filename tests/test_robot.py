"""Robot descriptions, IK along plans and the reach report through the core, on the toy arm of
inspectsdk.testing. The shipped arms' own tests live beside them (robots/*/tests), the
kinematics plugins' beside the plugins (plugins/*/tests)."""

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.errors import PluginNotFoundError
from inspectsdk.robot import RobotDescription, RobotDescriptionError, load_robot
from inspectsdk.robot.ik import JointPath, JointPaths, _ranges, _turned
from inspectsdk.testing import toy_robot

URDF = """<robot name="two">
  <link name="base"/><link name="a"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <limit lower="-1" upper="1" velocity="2"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="tip"/>
    <limit lower="0" upper="0.5" {velocity}/></joint>
</robot>"""


def write(tmp_path, velocity='velocity="0.3"'):
    path = tmp_path / "two.urdf"
    path.write_text(URDF.format(velocity=velocity))
    return path


def test_a_urdf_chain_and_its_limits(tmp_path):
    d = RobotDescription.from_urdf(
        "two", write(tmp_path), "base", "tip", [3.0, 1.0], None, None, (0.1, 0.2, 0.0)
    )
    assert d.joint_names == ("j1", "j2") and d.joint_units == ("rad", "m")
    np.testing.assert_allclose(d.lower, [-1, 0])
    np.testing.assert_allclose(d.velocity, [2, 0.3])
    np.testing.assert_allclose(d.T_base_part[:3, 3], [0.1, 0.2, 0.0])


def test_bad_descriptions_are_named(tmp_path):
    path = write(tmp_path)
    with pytest.raises(RobotDescriptionError, match=r"no frame 'flange'.*a, base, tip"):
        RobotDescription.from_urdf("two", path, "base", "flange", 1.0)
    with pytest.raises(RobotDescriptionError, match="'base' is not below 'tip'"):
        RobotDescription.from_urdf("two", path, "tip", "base", 1.0)
    with pytest.raises(RobotDescriptionError, match="acceleration limits must be > 0"):
        RobotDescription.from_urdf("two", path, "base", "tip", 0.0)
    with pytest.raises(RobotDescriptionError, match="joint 'j2' has no velocity limit"):
        RobotDescription.from_urdf("two", write(tmp_path, ""), "base", "tip", 1.0)
    with pytest.raises(RobotDescriptionError, match="does not exist"):
        RobotDescription.from_urdf("two", tmp_path / "none.urdf", "base", "tip", 1.0)
    (tmp_path / "bad.urdf").write_text("<robot")
    with pytest.raises(RobotDescriptionError, match="not valid XML"):
        RobotDescription.from_urdf("two", tmp_path / "bad.urdf", "base", "tip", 1.0)


def test_unknown_robot_name():
    with pytest.raises(PluginNotFoundError, match=r"'no_such_arm'"):
        load_robot("no_such_arm")


@pytest.mark.needs("inspectsdk_ur3e")
def test_unknown_names_get_close_matches():
    with pytest.raises(PluginNotFoundError, match=r"'ur3'.*Installed: .*ur3e.*Did you mean: ur3e"):
        load_robot("ur3")
    with pytest.raises(PluginNotFoundError, match=r"'pinochio'"):
        load_robot("ur3e", "pinochio")


def test_ik_along_a_plan_reaches_every_pose():
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="feedback")
    robot = toy_robot()
    T_bp = robot.description.T_base_part
    joints = robot.solve(plan, T_bp)
    assert joints.ok, joints.report()
    T_fs = robot.description.T_flange_sensor
    for i in range(0, len(plan[0]), 7):
        got = robot.kinematics.forward(joints[0].q[i]) @ T_fs
        np.testing.assert_allclose(got, T_bp @ plan[0].T_part_sensor[i], atol=1e-9)


def test_passes_are_turned_by_whole_turns_to_start_near_the_last_end():
    lower, upper = np.array([-2 * np.pi, -np.pi, -1.0]), np.array([2 * np.pi, np.pi, 1.0])
    revolute = np.array([True, True, False])  # the third joint prismatic [m]
    a = np.array([[0.0, 0.0, 0.0], [0.4, 3.0, 0.5]])
    b = np.array([[np.nan] * 3, [-3.3, -2.9, -0.5], [-3.0, -2.8, -0.4]])
    c = np.array([[-3.1, 0.0, 0.0], [-2.0, 0.0, 0.0]])
    out = _turned([a, b, c], lower, upper, revolute)
    np.testing.assert_array_equal(out[0], a)  # the first pass as solved (near home)
    assert np.isnan(out[1][0]).all()  # unsolved stays unsolved
    # joint 0: -3.3 + 2π = 2.98 is 2.58 from 0.4 (3.7 unturned), and the pass fits its range;
    # the next pass follows it: -3.1 + 2π = 3.18 is 0.2 from where it ends (-3.0 + 2π)
    np.testing.assert_allclose(out[1][1:, 0], b[1:, 0] + 2 * np.pi)
    np.testing.assert_allclose(out[2][:, 0], c[:, 0] + 2 * np.pi)
    # joint 1: +2π leaves its range (±π) though it would be nearer; joint 2 is prismatic
    np.testing.assert_array_equal(out[1][1:, 1:], b[1:, 1:])
    np.testing.assert_array_equal(out[2][:, 1:], c[:, 1:])
    # one pass alone: as it is
    np.testing.assert_array_equal(_turned([b], lower, upper, revolute)[0], b)


def test_poses_out_of_reach_are_reported_by_index():
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="straight")
    robot = toy_robot()
    T_far = robot.description.T_base_part.copy()
    T_far[0, 3] += 5.0  # beyond the gantry's travel
    joints = robot.solve(plan, T_far)
    assert not joints.ok
    assert all(not ok for ok in joints[0].reachable)
    assert f"pass 0: {len(plan[0])} of {len(plan[0])} poses failed" in joints.report()


def test_nan_pose_in_plan():
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="straight")
    T_bad = np.eye(4)
    T_bad[0, 3] = np.nan
    with pytest.raises(isk.errors.PoseError, match="T_base_part"):
        toy_robot().solve(plan, T_bad)


def test_the_reach_report_gives_runs_of_failed_poses():
    assert _ranges([0, 1, 2, 5, 7, 8]) == "0-2, 5, 7-8"
    failures = tuple((i, "out of reach") for i in (0, 1, 2, 40, 41))
    path = JointPath(np.full((50, 6), np.nan), np.zeros(50, bool), failures, 0, np.arange(50))
    report = JointPaths((path,), "ur3e", np.eye(4), np.eye(4)).report()
    assert report == "pass 0: 5 of 50 poses failed (out of reach): poses 0-2, 40-41"
