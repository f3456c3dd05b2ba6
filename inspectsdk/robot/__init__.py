"""Robots: descriptions, the kinematics plugin protocol, IK along a plan, the reach check.

    robot = load_robot("ur3e")  # the UR arms' analytic kinematics; or kinematics="pinocchio"
    joints = robot.solve(plan, T_base_part)

Robot descriptions register in the ``inspectsdk.robots`` entry-point group (a callable that
returns a :class:`RobotDescription`), kinematics plugins in ``inspectsdk.kinematics`` (a class
built as ``Plugin(description)``). Both load lazily, by name.
"""

from .description import Kinematics, RobotDescription, RobotDescriptionError, axial_mount
from .ik import JointPath, JointPaths, Robot, load_robot
from .reach import ReachError, check_reach, check_reach_anywhere

__all__ = [
    "JointPath",
    "JointPaths",
    "Kinematics",
    "ReachError",
    "Robot",
    "RobotDescription",
    "RobotDescriptionError",
    "axial_mount",
    "check_reach",
    "check_reach_anywhere",
    "load_robot",
]
