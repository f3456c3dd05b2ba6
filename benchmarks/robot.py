"""IK, timing, collision checking and placement search speed.

1. IK time per pose along a real plan (the pen holder's feedback plan, seeded pose to pose)
   for each kinematics plugin on the UR3e: median over poses, and the median of repeats.
2. The car-door raster (by default along ``raster_direction``, Y: 18 passes, ~39 000 poses of
   the feedback plan; ``--direction x``: along X, 13 passes) on the smallest shipped arm that
   reaches all of it, the door standing on a fixture in front of the arm at a few distances:
   total time of IK plus toppra timing, and the motion's duration.

3. Placement search (``find_placement``): the pen holder's default plan on the UR3e, and the
   door standing on its fixture (its orientation and height kept, its position and a turn
   about z searched) on the UR10: time, placements searched, the best.
4. Collision checking (``check_collisions``) of the door's whole timed trajectory on the
   UR10 at the best placement found (or the fixture pose of 2. if none works), 2 workers:
   the part's first check (its coal BVH and surface bound built), and a check after.

Targets: <= 50 µs per pose with the pinocchio plugin; <= 30 µs cold with the analytic one;
<= 2 s for the whole door's IK and timing, and for its collision check; <= 30 s for the pen
holder's placement search.

    python benchmarks/robot.py [--direction x] [--skip-ik]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import numpy as np
from _common import machine

import inspectsdk as isk
from inspectsdk.robot import load_robot
from inspectsdk.timing import time_parameterize


def ik_per_pose(plugin: str, repeats: int = 5) -> tuple[float, float]:
    """IK along a real plan: the pen holder's feedback pass, part in front of the UR3e.

    Returns (median µs of the plugin's ``inverse`` per pose, as ``robot.solve`` calls it:
    seeded by extrapolating the last two solutions; ``robot.solve``'s whole time / poses,
    the first pose's multi-start search and the checks included), medians of repeats."""
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="feedback")
    T_bp = np.eye(4)
    T_bp[:3, 3] = [-0.30, -0.13, 0.0]
    robot = load_robot("ur3e", plugin)
    inverse = robot.kinematics.inverse
    times: list[float] = []

    def timed(T, q_seed):
        t0 = time.perf_counter()
        out = inverse(T, q_seed)
        times.append(time.perf_counter() - t0)
        return out

    per_pose, whole = [], []
    for _ in range(repeats):
        times.clear()
        robot.kinematics.inverse = timed  # type: ignore[method-assign]
        try:
            t0 = time.perf_counter()
            joints = robot.solve(plan, T_bp)
            whole.append((time.perf_counter() - t0) / plan.n_profiles)
        finally:
            del robot.kinematics.inverse
        assert joints.ok, joints.report()
        per_pose.append(statistics.median(times))
    return statistics.median(per_pose) * 1e6, statistics.median(whole) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--direction", choices=["auto", "x"], default="auto", help="door raster")
    ap.add_argument("--skip-ik", action="store_true", help="only the placement and collisions")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    if args.skip_ik:
        placement_and_collisions(args.direction)
        return
    for plugin in ("pinocchio", "placo", "ur-analytic"):
        us, us_whole = ik_per_pose(plugin)
        extra = (
            f"  target <= 50 µs: {'met' if us <= 50 else 'NOT met'}"
            if plugin == "pinocchio"
            else ""
        )
        print(
            f"IK per pose, UR3e, {plugin:<11}: {us:6.1f} µs (median over a pen-holder pass, "
            f"median of 5; robot.solve in all {us_whole:6.1f} µs/pose){extra}"
        )
    cold_ik()

    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    direction = (1.0, 0.0, 0.0) if args.direction == "x" else isk.raster_direction(door)
    passes = isk.boustrophedon(door, sensor, direction=direction)
    # the paper's two-DOF plan: rolled ~25° on the door's outer passes, the UR10's damped
    # least-squares IK flips its wrist on two of them at these placements
    plan = isk.plan_passes(door, passes, sensor, policy="feedback", roll=False)
    print(
        f"car door raster along {direction}: {len(plan)} passes, {plan.n_profiles} poses "
        "(feedback plan, no roll)"
    )
    # The door stands on a vertical fixture facing the robot (its long side horizontal, its
    # outer surface towards the base): a UR's inner singular cylinder around joint 1 then
    # stays off the raster, which it does not with the door lying flat under an overhead arm.
    logging.disable(logging.WARNING)  # the failing arms' per-pass IK warnings
    for name in ("ur3e", "ur5", "panda", "ur10"):
        robot = load_robot(name, "pinocchio")
        # the smaller arms fail at any of these, and each failed pose costs a full IK search
        placements = ((0.8, 0.2), (0.7, 0.2), (0.9, 0.2)) if name == "ur10" else ((0.7, 0.2),)
        for distance, height in placements:
            T_bp = door_on_fixture(distance, height)
            t0 = time.perf_counter()
            joints = robot.solve(plan, T_bp)
            t_ik = time.perf_counter() - t0
            failed = sum(len(p.failures) for p in joints)
            line = (
                f"{name:<6}: door's back {distance:.1f} m in front, centre {height:.1f} m up: "
                f"IK {t_ik:.2f} s, {failed} of {plan.n_profiles} poses failed"
            )
            if joints.ok:
                t0 = time.perf_counter()
                traj = time_parameterize(joints, robot, sensor)
                t_time = time.perf_counter() - t0
                print(
                    f"{line}; timing {t_time:.2f} s; total {t_ik + t_time:.2f} s in one "
                    f"process; motion {traj.duration_s:.1f} s"
                )
                totals = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    par = robot.solve(plan, T_bp, workers=2)
                    t1 = time.perf_counter()
                    time_parameterize(par, robot, sensor, workers=2)
                    totals.append((t1 - t0, time.perf_counter() - t1))
                ik2, time2 = (statistics.median(x) for x in zip(*totals, strict=True))
                total = statistics.median(a + b for a, b in totals)
                print(
                    f"{name:<6}: 2 worker processes (passes shared): IK {ik2:.2f} s, timing "
                    f"{time2:.2f} s, total {total:.2f} s (median of 3; target <= 2 s: "
                    f"{'met' if total <= 2 else 'NOT met'})"
                )
                program_size(traj, robot)
                placement_and_collisions(args.direction)
                return
            print(line)


def placement_and_collisions(direction_arg: str) -> None:
    """3. and 4. of the module's docstring."""
    from inspectsdk.placement import find_placement

    logging.disable(logging.WARNING)
    sensor = isk.SensorSpec()
    pen = isk.parts.pen_holder()
    plan = isk.plan_passes(pen, isk.default_passes(pen, sensor), sensor)
    ur3e = load_robot("ur3e")
    t0 = time.perf_counter()
    found = find_placement(plan, ur3e, pen, sensor)
    dt = time.perf_counter() - t0
    print(
        f"placement search, pen holder on the UR3e ({type(ur3e.kinematics).__name__}): "
        f"{dt:.1f} s for {found.searched} placements (target <= 30 s: "
        f"{'met' if dt <= 30 else 'NOT met'}); best: {found.best}"
    )
    if found.best is not None:
        collision_timing(
            ur3e,
            found.best.trajectory,
            pen,
            found.best.T_base_part,
            sensor,
            0.0,
            "pen holder on the UR3e at the best placement",
        )
    door = isk.parts.car_door()
    direction = (1.0, 0.0, 0.0) if direction_arg == "x" else isk.raster_direction(door)
    passes = isk.boustrophedon(door, sensor, direction=direction)
    plan = isk.plan_passes(door, passes, sensor, policy="feedback", roll=False)
    ur10 = load_robot("ur10")
    T_fixture = door_on_fixture(0.8, 0.2)
    t0 = time.perf_counter()
    found = find_placement(plan, ur10, door, sensor, T_start=T_fixture, table_z_m=None)
    dt = time.perf_counter() - t0
    best = found.best
    print(
        f"placement search, door on its fixture on the UR10: {dt:.1f} s for {found.searched} "
        f"placements (no table: the fixture stands the door up); best: {best}"
    )
    if best is not None:
        traj, T_bp, where = best.trajectory, best.T_base_part, "the best placement"
    else:
        joints = ur10.solve(plan, T_fixture, workers=2)
        traj = time_parameterize(joints, ur10, sensor, workers=2) if joints.ok else None
        T_bp, where = T_fixture, "the fixture pose 0.8 m in front"
    if traj is None:
        print("collision check of the door: no timed trajectory to check")
        return
    collision_timing(ur10, traj, door, T_bp, sensor, None, f"door on the UR10 at {where}")


def collision_timing(robot, traj, part, T_bp, sensor, table_z_m, what: str) -> None:
    """check_collisions of a whole timed trajectory, 2 workers: the part's first check (its
    coal BVH and surface bound built) and a check after (them kept), median of 3 each."""
    from inspectsdk import collision
    from inspectsdk.collision import check_collisions

    times: dict[str, list[float]] = {"first": [], "after": []}
    report = None
    for _ in range(3):
        for when in ("first", "after"):
            if when == "first":
                collision._MODELS.clear()
            t0 = time.perf_counter()
            report = check_collisions(
                robot, traj, part, T_bp, sensor, table_z_m=table_z_m, workers=2
            )
            times[when].append(time.perf_counter() - t0)
    assert report is not None
    first, after = (statistics.median(times[k]) for k in ("first", "after"))
    print(
        f"collision check, {what}: {first:.2f} s for {len(traj.t):,} samples, the part's "
        f"first (its collision model built), {after:.2f} s after (median of 3 each, 2 workers; "
        f"{report.queries:,} exact distance queries; target <= 2 s: first "
        f"{'met' if first <= 2 else 'NOT met'}, after {'met' if after <= 2 else 'NOT met'}); "
        f"{'clear' if report.ok else f'{len(report.hits)} hits'}, closest "
        f"{report.smallest_text()}"
    )


def cold_ik(n: int = 200, seed: int = 0) -> None:
    """IK per pose from a cold seed, the same poses for every plugin: n configurations drawn
    within ±π on every UR3e joint, their FK poses solved from a seed 0.1 rad off on each
    joint; a solve counts if its FK is within 1e-6 m and 1e-5 rad of the pose."""
    rng = np.random.default_rng(seed)
    robots = {p: load_robot("ur3e", p) for p in ("pinocchio", "placo", "ur-analytic")}
    ref = robots["pinocchio"].kinematics
    qs = rng.uniform(-np.pi, np.pi, (n, 6))
    seeds = qs + rng.uniform(-0.1, 0.1, (n, 6))
    poses = [ref.forward(q) for q in qs]
    times = {}
    for name, robot in robots.items():
        kin, ok, dts = robot.kinematics, 0, []
        for T, s in zip(poses, seeds, strict=True):
            t0 = time.perf_counter()
            q = kin.inverse(T, s)
            dts.append(time.perf_counter() - t0)
            if q is not None:
                E = np.linalg.inv(T) @ ref.forward(q)
                angle = np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1))
                ok += int(np.linalg.norm(E[:3, 3]) < 1e-6 and angle < 1e-5)
        times[name] = statistics.median(dts) * 1e6
        target = ""
        if name == "ur-analytic":
            met = "met" if times[name] <= 30 else "NOT met"
            target = f"  target <= 30 µs: {met}; {times['pinocchio'] / times[name]:.1f}x pinocchio"
        print(
            f"cold IK per pose, UR3e, {name:<11}: {times[name]:7.1f} µs (median of {n}), "
            f"{ok}/{n} solved{target}"
        )


def program_size(traj, robot) -> None:
    """The door's URScript: waypoints and size at the export's joint tolerances."""
    import tempfile
    from pathlib import Path

    from inspectsdk.export import TOLERANCE, export

    with tempfile.TemporaryDirectory() as tmp:
        for tol in sorted({2e-5, TOLERANCE, 1e-4}):
            t0 = time.perf_counter()
            path = export(traj, Path(tmp) / "door.script", tolerance=tol)
            t_wp = time.perf_counter() - t0
            lines = path.read_text().splitlines()
            steps = sum(ln.startswith(("  tick(", "  step(")) for ln in lines)
            size = path.stat().st_size / 1e6
            print(
                f"  URScript at tolerance {tol:g} rad: {steps + 1:,} waypoints of "
                f"{len(traj.t):,} samples at {traj.rate_hz:g} Hz, {len(lines):,} lines, "
                f"{size:.2f} MB, written in {t_wp:.2f} s (target <= 2 MB: "
                f"{'met' if size <= 2 else 'NOT met'})"
            )


def door_on_fixture(distance: float, height: float) -> np.ndarray:
    """T_base_part of the door standing up in front of the base: part x (its length) along
    base −y, part y up, part z (out of its outer surface) towards the base (−x)."""
    T = np.eye(4)
    T[:3, :3] = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T[:3, 3] = [distance, 0.0, height]
    return T


if __name__ == "__main__":
    main()
