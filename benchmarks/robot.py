"""IK and timing speed (issue 4).

1. IK time per pose along a real plan (the pen holder's feedback plan, seeded pose to pose)
   for each kinematics plugin on the UR3e: median over poses, and the median of repeats.
2. The car-door raster (13 passes, ~39 000 poses) on the smallest shipped arm that reaches
   all of it, over a few part placements: total time of IK plus toppra timing.

Targets: <= 50 µs per pose with the pinocchio plugin; <= 2 s for the whole door.

    python benchmarks/robot.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _common import machine

import inspectsdk as isk
from inspectsdk.robot import load_robot
from inspectsdk.timing import time_parameterize


def ik_per_pose(plugin: str, repeats: int = 3) -> float:
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="feedback")
    T_bp = np.eye(4)
    T_bp[:3, 3] = [-0.30, -0.13, 0.0]
    robot = load_robot("ur3e", plugin)
    T_sf = np.linalg.inv(robot.description.T_flange_sensor)
    targets = T_bp @ plan[0].T_part_sensor @ T_sf
    q0 = robot.solve(plan, T_bp)[0].q[0]
    runs = []
    for _ in range(repeats):
        q, times = q0, []
        for T in targets[1:]:
            t0 = time.perf_counter()
            q = robot.kinematics.inverse(T, q)
            times.append(time.perf_counter() - t0)
            assert q is not None
        runs.append(statistics.median(times))
    return statistics.median(runs)


def main() -> None:
    print(f"machine: {machine()}")
    for plugin in ("pinocchio", "placo"):
        us = ik_per_pose(plugin) * 1e6
        extra = (
            f"  target <= 50 µs: {'met' if us <= 50 else 'NOT met'}"
            if plugin == "pinocchio"
            else ""
        )
        print(
            f"IK per pose, UR3e, {plugin:<9}: {us:7.1f} µs (median over a pen-holder pass, "
            f"median of 3){extra}"
        )

    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    plan = isk.plan_passes(door, isk.boustrophedon(door, sensor), sensor, policy="feedback")
    print(f"car door raster: {len(plan)} passes, {plan.n_profiles} poses (feedback plan)")
    for name in ("ur3e", "panda", "ur5", "ur10"):
        robot = load_robot(name, "pinocchio")
        # the part's centre in front of the base at 60% of the arm's reach, on the table
        T_bp = np.eye(4)
        T_bp[:3, 3] = [-0.6 * robot.reach_m, 0.0, -0.1]
        t0 = time.perf_counter()
        joints = robot.solve(plan, T_bp)
        t_ik = time.perf_counter() - t0
        failed = sum(len(p.failures) for p in joints)
        line = (
            f"{name}: part at ({T_bp[0, 3]:.2f}, 0, -0.1) m: IK {t_ik:.2f} s for "
            f"{plan.n_profiles} poses, {failed} failed"
        )
        if joints.ok:
            t0 = time.perf_counter()
            traj = time_parameterize(joints, robot, sensor)
            t_time = time.perf_counter() - t0
            total = t_ik + t_time
            print(
                f"{line}; timing {t_time:.2f} s; total {total:.2f} s (target <= 2 s: "
                f"{'met' if total <= 2 else 'NOT met'}); motion {traj.duration_s:.1f} s"
            )
            break
        print(f"{line}: does not reach the whole door")


if __name__ == "__main__":
    main()
