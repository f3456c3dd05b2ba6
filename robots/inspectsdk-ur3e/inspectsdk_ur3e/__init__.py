"""The UR3e for inspectsdk: ``load_robot("ur3e")``.

Kinematics from Universal Robots' published DH parameters (see ``ur3e.urdf``); position and
velocity limits from the UR3e data sheet. The data sheet gives no joint acceleration limits;
ours: 2π rad/s² on the first three joints and 4π rad/s² on the wrists (change them with
``description(acceleration=...)``).
Default sensor mount: the sensor's optical axis along the flange's z (tool axis), its origin
0.05 m out from the flange, its laser line along the flange's x (``axial_mount``).
"""

from __future__ import annotations

import math
from pathlib import Path

from inspectsdk.robot import RobotDescription, axial_mount

URDF = Path(__file__).with_name("ur3e.urdf")
ACCELERATION = (2 * math.pi,) * 3 + (4 * math.pi,) * 3
#: Elbow up, wrist down: the flange 0.30 m above the base plane at (-0.30, -0.13) m, its z
#: axis straight down and its y axis along +X: a sensor mounted by axial_mount() then
#: scans along +X of the base. Parts go there by default (PART_POSITION_M).
HOME = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
PART_POSITION_M = (-0.30, -0.13, 0.0)
#: Kinematics plugins, best first: the closed form (all eight branches), else Pinocchio.
UR_KINEMATICS = ("ur-analytic", "pinocchio")


def description(acceleration=ACCELERATION, T_flange_sensor=None) -> RobotDescription:
    return RobotDescription.from_urdf(
        "ur3e",
        URDF,
        "base_link",
        "tool0",
        acceleration,
        axial_mount() if T_flange_sensor is None else T_flange_sensor,
        HOME,
        PART_POSITION_M,
        kinematics=UR_KINEMATICS,
    )
