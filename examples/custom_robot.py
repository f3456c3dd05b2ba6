"""Add a robot: your own description and your own kinematics plugin.

An integrator brings a robot inspectsdk does not ship. Here: a UR3e-sized arm described by
its DH table, with kinematics written from scratch in numpy (forward kinematics from DH,
inverse kinematics by damped least squares on a numeric Jacobian). It passes the same
contract check as the shipped plugins, then plans, solves and times a pen-holder scan.

To make it loadable by name (``load_robot("my_arm", kinematics="my_dls")``), register both in
your package's pyproject.toml:

    [project.entry-points."inspectsdk.robots"]
    my_arm = "my_package:description"
    [project.entry-points."inspectsdk.kinematics"]
    my_dls = "my_package:DLSKinematics"

    python examples/custom_robot.py      # writes out/examples/custom_robot/
"""

import math

import numpy as np
from _common import out_dir, sensor

import inspectsdk as isk
from inspectsdk.export import export
from inspectsdk.robot import Robot, RobotDescription
from inspectsdk.testing import check_kinematics
from inspectsdk.timing import time_parameterize

DH = {  # standard DH: d, a, alpha per joint
    "d": [0.15185, 0.0, 0.0, 0.13105, 0.08535, 0.0921],
    "a": [0.0, -0.24355, -0.2132, 0.0, 0.0, 0.0],
    "alpha": [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0],
}


def description() -> RobotDescription:
    """A description without a URDF file of its own: limits given directly."""
    from inspectsdk_ur3e import URDF  # only as the file a viewer would show

    mount = np.eye(4)
    mount[2, 3] = 0.06  # our sensor bracket is 60 mm long
    return RobotDescription(
        name="my_arm",
        urdf_path=URDF,
        base_frame="base_link",
        flange_frame="tool0",
        joint_names=tuple(f"j{i}" for i in range(1, 7)),
        lower=np.full(6, -2 * math.pi),
        upper=np.full(6, 2 * math.pi),
        velocity=np.array([1.0, 1.0, 1.5, 2.0, 2.0, 2.0]),
        acceleration=np.array([4.0, 4.0, 6.0, 8.0, 8.0, 8.0]),
        T_flange_sensor=mount,
        home=np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]),
    )


class DLSKinematics:
    """The Kinematics protocol: joint_names, forward(q), inverse(T, q_seed) -> q | None."""

    def __init__(self, desc: RobotDescription):
        self.description = desc
        self.joint_names = desc.joint_names

    def forward(self, q):
        T = np.eye(4)
        for qi, d, a, al in zip(q, DH["d"], DH["a"], DH["alpha"], strict=True):
            ct, st, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
            T = T @ np.array(
                [
                    [ct, -st * ca, st * sa, a * ct],
                    [st, ct * ca, -ct * sa, a * st],
                    [0.0, sa, ca, d],
                    [0.0, 0.0, 0.0, 1.0],
                ]
            )
        return T

    def _error(self, T, target):
        dp = target[:3, 3] - T[:3, 3]
        R = target[:3, :3] @ T[:3, :3].T  # rotation error in the base frame
        w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        return np.concatenate([dp, w])

    def inverse(self, T_base_flange, q_seed, iters=60, damping=1e-6):
        q = np.clip(np.asarray(q_seed, float), self.description.lower, self.description.upper)
        for _ in range(iters):
            e = self._error(self.forward(q), T_base_flange)
            if np.linalg.norm(e[:3]) < 1e-9 and np.linalg.norm(e[3:]) < 1e-9:
                return q
            J = np.empty((6, 6))
            for j in range(6):  # numeric Jacobian of the error
                dq = np.zeros(6)
                dq[j] = 1e-7
                J[:, j] = (self._error(self.forward(q + dq), T_base_flange) - e) / 1e-7
            step = -J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), e)
            step *= min(1.0, 0.3 / max(np.abs(step).max(), 1e-12))
            q = np.clip(q + step, self.description.lower, self.description.upper)
        return None


def main() -> None:
    out = out_dir("custom_robot")
    desc = description()
    kin = DLSKinematics(desc)
    check_kinematics(kin, desc)  # the contract every kinematics plugin passes
    print("DLSKinematics passes inspectsdk.testing.check_kinematics")
    robot = Robot(desc, kin)
    part, s = isk.parts.pen_holder(), sensor()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], s, policy="feedback")
    T_base_part = np.eye(4)
    T_base_part[:3, 3] = [-0.30, -0.13, -0.01]
    joints = robot.solve(plan, T_base_part)
    print(joints.report())
    traj = time_parameterize(joints, robot, s)
    export(traj, out / "my_arm.json")
    export(traj, out / "my_arm.yaml")
    print(f"my_arm motion {traj.duration_s:.1f} s; wrote {out}")


if __name__ == "__main__":
    main()
