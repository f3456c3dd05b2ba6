"""UR5, UR10 and Franka Panda for inspectsdk, from the URDFs that example-robot-data installs
(under ``<site-packages>/cmeel.prefix/share/example-robot-data/robots``; read in place, not
copied). Position and velocity limits are the URDFs'; the URDFs hold no acceleration limits,
so the ones here are ours (UR: 2π rad/s² on the first three joints, 4π on the wrists; Panda:
the lower bounds of Franka's published 15, 7.5, 10, 12.5, 15, 20, 20 rad/s², halved).
"""

from __future__ import annotations

import math
import site
import sys
from pathlib import Path

from inspectsdk.robot import RobotDescription, RobotDescriptionError, axial_mount

UR_ACCELERATION = (2 * math.pi,) * 3 + (4 * math.pi,) * 3
PANDA_ACCELERATION = (7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0)
UR_HOME = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
#: Where a part goes by default under a UR arm's home pose, in its base frame [m].
UR_PART_POSITION_M = (-0.30, -0.13, 0.0)
#: The controllers' servo rates: the CB-series UR5/UR10 that these URDFs describe run at 125 Hz,
#: Franka's FCI at 1 kHz.
UR_CB_RATE_HZ = 125.0
PANDA_RATE_HZ = 1000.0
#: Kinematics plugins for the UR arms, best first: the closed form, else Pinocchio.
UR_KINEMATICS = ("ur-analytic", "pinocchio")
PANDA_HOME = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, math.pi / 4)


def robots_dir() -> Path:
    """example-robot-data's robots folder."""
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    for r in roots:
        p = Path(r) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if p.is_dir():
            return p
    raise RobotDescriptionError(
        "example-robot-data",
        "its robots folder was not found; pip install example-robot-data==6.0.0",
    )


def ur5(acceleration=UR_ACCELERATION, T_flange_sensor=None) -> RobotDescription:
    return RobotDescription.from_urdf(
        "ur5",
        robots_dir() / "ur_description/urdf/ur5_robot.urdf",
        "base_link",
        "tool0",
        acceleration,
        axial_mount() if T_flange_sensor is None else T_flange_sensor,
        UR_HOME,
        UR_PART_POSITION_M,
        UR_CB_RATE_HZ,
        UR_KINEMATICS,
    )


def ur10(acceleration=UR_ACCELERATION, T_flange_sensor=None) -> RobotDescription:
    return RobotDescription.from_urdf(
        "ur10",
        robots_dir() / "ur_description/urdf/ur10_robot.urdf",
        "base_link",
        "tool0",
        acceleration,
        axial_mount() if T_flange_sensor is None else T_flange_sensor,
        UR_HOME,
        UR_PART_POSITION_M,
        UR_CB_RATE_HZ,
        UR_KINEMATICS,
    )


def panda(acceleration=PANDA_ACCELERATION, T_flange_sensor=None) -> RobotDescription:
    return RobotDescription.from_urdf(
        "panda",
        robots_dir() / "panda_description/urdf/panda.urdf",
        "panda_link0",
        "panda_link8",
        acceleration,
        axial_mount() if T_flange_sensor is None else T_flange_sensor,
        PANDA_HOME,
        None,
        PANDA_RATE_HZ,
    )
