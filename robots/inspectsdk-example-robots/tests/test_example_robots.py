"""The UR5, UR10 and Panda read from example-robot-data's URDFs, and the UR10 on the car door."""

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import _plugins
from inspectsdk.robot import load_robot


def test_registered_by_name():
    assert {"ur5", "ur10", "panda"} <= set(_plugins.available("inspectsdk.robots"))


def test_example_robot_data_is_read_in_place():
    from inspectsdk_example_robots import panda, ur5

    d = ur5()
    assert "example-robot-data" in str(d.urdf_path) and d.urdf_path.is_file()
    assert panda().dof == 7 and d.dof == 6


def test_car_door_on_a_fixture_is_reached_by_the_ur10():
    """The benchmark's placement: the outermost passes (the hardest) reach with no jump."""
    pytest.importorskip("inspectsdk_pinocchio", reason="the pinocchio kinematics plugin")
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
