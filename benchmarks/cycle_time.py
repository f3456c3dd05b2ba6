"""What limits a scan's cycle time: per part and robot, the motion time of each pass against the
sensor's floor (its profiles at the sensor's rate), and what binds it.

For each pass of the timed trajectory (``time_parameterize`` at the robot's limits): the peak
joint velocity and acceleration as shares of their limits and the joints that reach them, the
median share of the acceleration limit, where along the pass an acceleration limit binds
(profiles with a joint at >= 90 % of it), how often the sensor's profile rate binds
(consecutive profiles 1/rate apart); and the orientation's share of the motion: the same
positions timed with the orientation held at the pass's nominal one (no pitch, no roll).

Each plan twice: as the planner made it (today's default), and fitted to the robot
(``fit_to_robot``, kinematics-aware: each pass smoothed until its motion takes at most 2 × the
sensor's time, within 3 % of the planned distance error and 5 % of its orientation and
incidence errors, 1 % of its strip coverage), with the scan metrics of each (the full noisy
evaluation, seed 0) and their changes. Where the fitted plan misses the 2 × target, the
trade-off: every pass smoothed over one width, its motion against the metrics.

Plans: the pen holder on the UR3e at its default part pose and the drone on the UR5 where
examples/drone.py puts it, with the default planner (rolling); the door on the UR10 (the
paper's two-DOF plan, at the benchmark's fixture: rolled, it crosses wrist singularities
there; docs/results.md). Then the pen holder and the drone at the placement search's best
pose (``find_placement``, what ``inspectsdk plan --robot`` uses when no pose is given): the
pen holder and the drone on the UR3e, the drone on the UR5.

Then the same on four held-out procedural surfaces (``parts.random_surface``, seeds 101–104),
each on the UR3e at its best placement.

    python benchmarks/cycle_time.py
"""

from __future__ import annotations

import time

import numpy as np
from _common import machine

import inspectsdk as isk
from inspectsdk.plan import Plan
from inspectsdk.robot import load_robot
from inspectsdk.robot_fit import SMOOTHING_MM, fit_to_robot
from inspectsdk.timing import time_parameterize

NEAR_ACC = 0.9  # where an acceleration limit binds (time_parameterize uses 98 % of it)


def _runs(idx: np.ndarray, most: int = 3) -> str:
    if not len(idx):
        return "—"
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts, ends = np.r_[idx[0], idx[cuts + 1]], np.r_[idx[cuts], idx[-1]]
    order = np.argsort(ends - starts)[::-1][:most]
    return ", ".join(f"{starts[i]}-{ends[i]}" for i in sorted(order))


def translation_only(plan: Plan) -> Plan:
    """The plan's positions with every pose at its pass's nominal orientation."""
    from dataclasses import replace

    trajs = []
    for tr in plan:
        T = tr.T_part_sensor.copy()
        T[:, :3, :3] = tr.scan_pass.R_part_sensor
        trajs.append(
            replace(tr, T_part_sensor=T, pitch_rad=np.zeros_like(tr.pitch_rad), roll_rad=None)
        )
    return Plan(tuple(trajs), plan.sensor, plan.planner + " (translation only)")


def scan_motion(plan: Plan, robot, T_base_part: np.ndarray) -> tuple[float, float]:
    """(the passes' motion, the sensor's time) of a plan on a robot [s]."""
    joints = robot.solve(plan, T_base_part, workers=None)
    tr = time_parameterize(joints, robot, plan.sensor, workers=None)
    motion = sum(float(np.ptp(tr.t[tr.pass_index == k])) for k in range(len(plan)))
    floor = sum((len(t) - 1) / plan.sensor.max_profile_rate_hz for t in plan)
    return motion, floor


def metrics_line(m) -> str:
    return (
        f"distance MAE {m.distance_mae_mm:.3f} mm, incidence MAE {m.incidence_mae_deg:.3f}°, "
        f"orientation MAE {m.orientation_mae_deg:.3f}°, strip coverage {m.coverage:.1%}, "
        f"surface coverage {m.surface_coverage:.1%}"
    )


def fitted(name, part, plan, robot, T_bp, tradeoff: bool) -> None:
    """The kinematics-aware plan against the plan as made; the trade-off curve."""
    base = isk.evaluate(part, plan, plan.sensor, seed=0)
    t0 = time.perf_counter()
    fit = fit_to_robot(plan, robot, part, T_bp, workers=None)
    took = time.perf_counter() - t0
    m = isk.evaluate(part, fit, plan.sensor, seed=0)
    motion, floor = scan_motion(fit, robot, T_bp)
    widths = sorted({tr.fit.smoothing_mm for tr in fit})
    ok = motion / floor <= 2
    d = m.distance_mae_mm / base.distance_mae_mm - 1
    i = m.incidence_mae_deg / base.incidence_mae_deg - 1
    o = m.orientation_mae_deg / base.orientation_mae_deg - 1
    quality = d <= 0.03 and i <= 0.05 and o <= 0.05
    print(
        f"{name} kinematics-aware on the {robot.description.name}: scan motion {motion:.2f} s, "
        f"floor {floor:.2f} s, ratio {motion / floor:.2f} (target <= 2: "
        f"{'met' if ok else 'NOT met'}); fitted in {took:.1f} s, smoothing {widths} mm; "
        f"{metrics_line(m)}; vs as planned: distance {d:+.1%}, incidence {i:+.1%}, "
        f"orientation {o:+.1%} (targets +3 %, +5 %, +5 %: {'met' if quality else 'NOT met'}), "
        f"strip coverage {m.coverage - base.coverage:+.1%}, surface coverage "
        f"{m.surface_coverage - base.surface_coverage:+.1%}"
    )
    if ok or not tradeoff:
        return
    print(f"  trade-off, {name}: every pass smoothed over one width (no error bounds)")
    for w in SMOOTHING_MM:
        one = fit_to_robot(
            plan, robot, part, T_bp, time_factor=1.0001, smoothing_mm=(w,),
            distance_slack=1e9, angle_slack=1e9, cover_slack=1.0, workers=None,
        )  # fmt: skip
        mw = isk.evaluate(part, one, plan.sensor, seed=0)
        mo, fl = scan_motion(one, robot, T_bp)
        print(f"    {w:4g} mm: ratio {mo / fl:.2f}; {metrics_line(mw)}")


def held_out(seeds=(101, 102, 103, 104)) -> None:
    """The fit on procedural surfaces nobody tuned it on (``parts.random_surface``), the
    default planner on the UR3e at each one's best placement."""
    sensor, ur3e = isk.SensorSpec(), load_robot("ur3e")
    for seed in seeds:
        part = isk.parts.random_surface(np.random.default_rng(seed))
        plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
        best = isk.find_placement(plan, ur3e, part, sensor).best
        if best is None:
            print(f"random surface {seed}: no placement on the UR3e")
            continue
        fit = fit_to_robot(plan, ur3e, part, best.T_base_part)
        rows = []
        for p in (plan, fit):
            m = isk.evaluate(part, p, sensor, seed=0)
            motion, floor = scan_motion(p, ur3e, best.T_base_part)
            e = (m.distance_mae_mm, m.orientation_mae_deg, m.incidence_mae_deg)
            rows.append((motion, motion / floor, *e, m.surface_coverage))
        a, b = rows
        print(
            f"random surface {seed} on the ur3e: motion {a[0]:.2f} -> {b[0]:.2f} s, ratio "
            f"{a[1]:.2f} -> {b[1]:.2f}; distance MAE {a[2]:.3f} -> {b[2]:.3f} mm "
            f"({b[2] / a[2] - 1:+.1%}), orientation {a[3]:.3f} -> {b[3]:.3f}° "
            f"({b[3] / a[3] - 1:+.1%}), incidence {a[4]:.2f} -> {b[4]:.2f}° "
            f"({b[4] / a[4] - 1:+.1%}), surface coverage {a[5]:.1%} -> {b[5]:.1%}; smoothing "
            f"{sorted({t.fit.smoothing_mm for t in fit})} mm"
        )


def report(name: str, plan: Plan, robot, T_base_part: np.ndarray) -> None:
    sensor = plan.sensor
    d = robot.description
    joints = robot.solve(plan, T_base_part, workers=None)
    if not joints.ok:
        print(f"{name}: not reached on the {d.name}:\n{joints.report()}")
        return
    tr = time_parameterize(joints, robot, sensor, workers=None)
    flat = robot.solve(translation_only(plan), T_base_part, workers=None)
    t_flat = None
    if flat.ok:
        t_flat = time_parameterize(flat, robot, sensor, workers=None)
    scan_t = floor_t = flat_total = 0.0
    for k in range(len(plan)):
        m = tr.pass_index == k
        t = tr.t[m]
        vel = np.abs(tr.qd[m]) / d.velocity  # (samples, dof) shares of the limits
        acc = np.abs(tr.qdd[m]) / d.acceleration
        pt = tr.profile_t[tr.profile_pass == k]
        rate = np.diff(pt) <= 1 / sensor.max_profile_rate_hz * 1.001
        dur = float(t[-1] - t[0])
        floor = (len(pt) - 1) / sensor.max_profile_rate_hz
        scan_t += dur
        floor_t += floor
        jv, ja = int(np.argmax(vel.max(axis=0))), int(np.argmax(acc.max(axis=0)))
        near = acc.max(axis=1) >= NEAR_ACC  # where an acceleration limit binds
        prof = np.unique(np.searchsorted(pt, t[near]).clip(0, len(pt) - 1))
        flat_s = ""
        if t_flat is not None:
            mf = t_flat.pass_index == k
            flat_k = float(t_flat.t[mf][-1] - t_flat.t[mf][0])
            flat_total += flat_k
            flat_s = f"; translation only {flat_k:.2f} s"
        if k < 3 or k == len(plan) - 1:
            print(
                f"  pass {k:2d}: {len(pt):5d} profiles, motion {dur:6.2f} s, floor {floor:5.2f} s "
                f"(x{dur / floor:4.1f}); peak velocity {vel.max():.2f} of the limit "
                f"({d.joint_names[jv]}), peak acceleration {acc.max():.2f} ({d.joint_names[ja]}), "
                f"median {np.median(acc.max(axis=1)):.2f}; >= {NEAR_ACC:g} at profiles "
                f"{_runs(prof)}; profile rate binds {rate.mean() if len(rate) else 0:.0%} of "
                f"steps{flat_s}"
            )
        elif k == 3:
            print("  ...")
    total = f"{name} on the {d.name}: scan motion {scan_t:.2f} s over {len(plan)} passes, "
    total += f"floor {floor_t:.2f} s, ratio {scan_t / floor_t:.2f} (target <= 2: "
    total += f"{'met' if scan_t / floor_t <= 2 else 'NOT met'}); program {tr.duration_s:.1f} s"
    if t_flat is not None:
        share = 1 - flat_total / max(scan_t, 1e-9)
        total += f"; the orientation's share of the scan motion {share:.0%}"
    print(total)


def main() -> None:
    print(f"machine: {machine()}")
    sensor = isk.SensorSpec()
    ur3e = load_robot("ur3e")
    drone_pose = np.eye(4)
    drone_pose[:3, 3] = [-0.45, -0.11, 0.0]  # examples/drone.py's
    arms = (
        ("pen_holder", ur3e, ur3e.description.T_base_part),
        ("drone_body", load_robot("ur5"), drone_pose),
    )
    for name, robot, T_bp in arms:
        part = isk.parts.get(name)
        plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
        m = isk.evaluate(part, plan, sensor, seed=0)
        print(
            f"{name} (default planner): distance MAE {m.distance_mae_mm:.3f} mm, incidence MAE "
            f"{m.incidence_mae_deg:.3f}°, orientation MAE {m.orientation_mae_deg:.3f}°"
        )
        report(name, plan, robot, T_bp)
        fitted(name, part, plan, robot, T_bp, tradeoff=True)
    from robot import door_on_fixture

    door = isk.parts.car_door()
    plan = isk.plan_passes(door, isk.default_passes(door, sensor), sensor, policy="paper")
    print("car_door (paper, two-DOF):")
    ur10, T_door = load_robot("ur10"), door_on_fixture(0.8, 0.2)
    report("car_door", plan, ur10, T_door)
    fitted("car_door", door, plan, ur10, T_door, tradeoff=False)
    at_best_placement(sensor, ur3e)
    held_out()


def at_best_placement(sensor, ur3e) -> None:
    """The fitted plan at the placement search's best pose, per part and robot."""
    for name, robot in (
        ("pen_holder", ur3e),
        ("drone_body", ur3e),
        ("drone_body", load_robot("ur5")),
    ):
        part = isk.parts.get(name)
        plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
        best = isk.find_placement(plan, robot, part, sensor).best
        where = f"{name} at the best placement on the {robot.description.name}"
        if best is None:
            print(f"{where}: none found")
            continue
        print(f"{where}: {best}")
        fitted(name, part, plan, robot, best.T_base_part, tradeoff=True)


if __name__ == "__main__":
    main()
