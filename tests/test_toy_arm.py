"""IK, timing and export through the core alone, on the toy arm of inspectsdk.testing."""

import numpy as np

import inspectsdk as isk
from inspectsdk.testing import ToyArmKinematics, check_kinematics, toy_robot


def test_the_toy_arm_keeps_the_kinematics_contract():
    robot = toy_robot()
    check_kinematics(robot.kinematics, robot.description)
    assert isinstance(robot.kinematics, ToyArmKinematics)


def test_plan_solve_time_and_export_without_plugins(tmp_path):
    part = isk.parts.pen_holder()
    sensor = isk.SensorSpec(n_points=64)
    plan = isk.plan_passes(part, [isk.centre_pass(part)], sensor, policy="feedback")
    robot = toy_robot()
    joints = robot.solve(plan, robot.description.T_base_part)
    assert joints.ok, joints.report()
    # the gantry's joints are the flange's position: the sensor origin less the mount offset
    T = plan[0].T_part_sensor
    flange = T[:, :3, 3] - 0.05 * T[:, :3, 2]
    np.testing.assert_allclose(joints[0].q[:, :3], flange, atol=1e-9)
    traj = isk.time_parameterize(joints, robot, sensor)
    assert traj.duration_s >= (len(plan[0]) - 1) / sensor.max_profile_rate_hz
    assert np.all(np.abs(traj.qd) <= robot.description.velocity * (1 + 1e-6))
    path = isk.export(traj, tmp_path / "scan.csv")
    assert path.read_text().splitlines()[0] == "t_s,x_m,y_m,z_m,yaw_rad,pitch_rad,roll_rad,pass"


def test_a_pass_that_stopped_at_once_is_stepped_over():
    """A pass with no pose (the planner stopped it at its first profile) between two
    others: the move runs from the first to the third, and the timing has their poses."""
    from inspectsdk.testing import box_part

    part = box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.025))
    sensor = isk.SensorSpec(n_points=64)
    passes = [isk.Pass((-0.11, y, 0.05), (0.11, y, 0.05)) for y in (-0.03, 0.0, 0.03)]
    plan = isk.plan_passes(part, passes, sensor, policy="feedback")
    middle = plan[1].take(slice(0, 0), status="housing")
    plan = isk.Plan((plan[0], middle, plan[2]), sensor, plan.planner)
    robot = toy_robot()
    joints = robot.solve(plan, robot.description.T_base_part)
    traj = isk.time_parameterize(joints, robot, sensor)
    assert set(np.unique(traj.pass_index)) == {-1, 0, 2}
    assert np.all(np.abs(traj.qd) <= robot.description.velocity * (1 + 1e-6))


def test_a_move_whose_retracts_are_out_of_reach_is_timed(monkeypatch):
    """Where the retract poses have no IK solution the move runs straight from one pass's
    end to the next one's start (a segment of no length made toppra fail)."""
    part = isk.parts.pen_holder()
    sensor = isk.SensorSpec(n_points=64)
    there = isk.centre_pass(part)
    plan = isk.plan_passes(part, [there, there.reversed()], sensor, policy="feedback")
    robot = toy_robot()
    joints = robot.solve(plan, robot.description.T_base_part)
    assert joints.ok, joints.report()
    monkeypatch.setattr(robot.kinematics, "inverse", lambda T, q0=None: None)
    traj = isk.time_parameterize(joints, robot, sensor)
    move = traj.q[traj.pass_index == -1]
    assert len(move) > 2 and np.all(np.abs(traj.qd) <= robot.description.velocity * (1 + 1e-6))
    # the move lies on the straight line in joint space between the two passes' ends
    a, b = joints[0].q[-1], joints[1].q[0]
    s = (move - a) @ (b - a) / ((b - a) @ (b - a))
    np.testing.assert_allclose(move, a + s[:, None] * (b - a), atol=1e-6)
