"""The placo kinematics plugin keeps the inspectsdk kinematics contract on every robot."""

import pytest

from inspectsdk import _plugins
from inspectsdk.robot import load_robot
from inspectsdk.testing import check_kinematics


def test_registered_by_name():
    assert "placo" in _plugins.available("inspectsdk.kinematics")


@pytest.mark.parametrize("robot", ["ur3e", "ur5", "ur10", "panda"])
def test_contract_on_every_robot(robot):
    r = load_robot(robot, "placo")
    check_kinematics(r.kinematics, r.description)
