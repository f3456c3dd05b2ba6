"""Shared helpers of the benchmark scripts."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """Median wall-clock seconds of ``fn()`` over ``repeats`` runs, after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def ur3e_motion_s(plan) -> float:
    """Seconds of UR3e motion for a plan (pinocchio IK with the part at the robot's default
    pose for parts, toppra at the robot's limits): what a plan costs the robot, which a
    jittery pitch lengthens."""
    from inspectsdk.robot import load_robot
    from inspectsdk.timing import time_parameterize

    robot = load_robot("ur3e", "pinocchio")
    joints = robot.solve(plan, robot.description.T_base_part, workers=1)
    return time_parameterize(joints, robot, plan.sensor, workers=1).duration_s


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
