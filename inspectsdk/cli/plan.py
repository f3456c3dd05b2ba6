"""``inspectsdk plan``, in its stages: check the arguments, load the part, lay the passes,
check the reach, plan, score, solve and time, write."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .. import _plugins
from ..coverage_fill import fill_plan
from ..coverage_passes import ROLL_LIMIT_DEG, plan_coverage
from ..errors import InspectError
from ..export import export
from ..metrics import Metrics, evaluate
from ..outputs import OutputFolder, dumps
from ..part import Part
from ..passes import Pass, boustrophedon, centre_pass, default_passes, pass_list
from ..placement import PlacementError, Setup, find_placement, split_setups
from ..planner import Plan, plan_passes, rolls
from ..policy import load_policy
from ..report import write_report
from ..report_3d import SetupMotion
from ..robot import check_reach, check_reach_anywhere
from ..sensor import SensorSpec
from ..timing import time_parameterize
from .common import (
    EXIT_INCOMPLETE,
    EXIT_OK,
    check_profiles,
    cloud_formats,
    direction,
    load_part_argument,
    part_pose,
    policy_label,
    print_setup_tried,
    robot_argument,
    sensor_argument,
)

#: How far above the part's lowest point the table top may lie [m] (a mesh's rounding).
TABLE_TOLERANCE_M = 1e-3
#: Why a pass stops early, for the summary.
STOP_REASONS = {
    "blind": "the sensor saw no surface for several profiles (a gap in the part, or the "
    "pass leaves it)",
    "out_of_workspace": "the sensor left the planner's workspace (too far from the pass start "
    "in height or advance)",
    "step_cap": "the planner reached its step cap before the end of the pass",
    "stalled": "the sensor made no headway for half a line width's profiles (a policy "
    "pushing against its pitch limit or the housing's room)",
    "housing": "the sensor housing would have touched the part (a feature under the sensor "
    "taller than its depth of field)",
    "floor": "the sensor housing would have come near the table (a pass laid too low beside it)",
    "unreachable": "the robot cannot take some of its poses; they are kept out",
}


@dataclass
class _PlanJob:
    """What ``plan`` was asked to do, every argument checked."""

    sensor: SensorSpec
    out: OutputFolder
    robot: Any  # inspectsdk.robot.Robot, or None
    T_base_part: np.ndarray | None


def floor_z(table_z_m: float, T_base_part: np.ndarray | None, part: Part) -> float | None:
    """The table top as a part-frame height, where ``--part-pose`` stands the part upright
    (its z up) on it; None otherwise: the plane of the part's lowest point. Raises
    InspectError where that puts the table top above the part's lowest point."""
    T = T_base_part
    if T is None or not np.allclose(np.asarray(T)[:3, 2], (0.0, 0.0, 1.0), atol=1e-6):
        return None
    z = float(table_z_m - np.asarray(T)[2, 3])
    low = float(part.bounds[0, 2])
    if z > low + TABLE_TOLERANCE_M:
        raise InspectError(
            f"--table-z {table_z_m:g}: the table top lies {1e3 * (z - low):.0f} mm above the "
            f"part's lowest point (at z = {low + float(np.asarray(T)[2, 3]):.3f} m in the base "
            "frame with this --part-pose): the part would stand in it; give the height of "
            "the surface the part stands on"
        )
    return z


def _passes(
    args: argparse.Namespace, part: Part, sensor: SensorSpec, floor_z_m: float | None = None
) -> Sequence[Pass]:
    along = direction(args.direction)
    passes: Sequence[Pass]
    if args.passes == "boustrophedon":
        passes = boustrophedon(part, sensor, direction=along, overlap=args.overlap)
    elif args.passes == "centre":
        passes = [centre_pass(part, direction=along or (1.0, 0.0, 0.0))]
    elif along is not None:
        raise InspectError(f"--direction sets --passes boustrophedon or centre, not {args.passes}")
    elif args.passes == "coverage":
        rolled = rolls(args.policy, False if getattr(args, "no_roll", False) else None)
        laid = plan_coverage(
            part,
            sensor,
            overlap=args.overlap,
            roll_limit_deg=ROLL_LIMIT_DEG if rolled else None,
            floor_z_m=floor_z_m,
        )
        print(f"{part.name}: coverage passes: " + laid.report().replace("\n", "\n  "))
        passes = laid
    else:
        passes = default_passes(part, sensor)
    check_profiles(passes, sensor, args.max_profiles)
    return passes


def _passes_line(passes: Sequence[Pass]) -> str:
    """The passes in a line: "N passes along (x, y, z)" where they share one direction, else
    "N passes in K directions"."""
    dirs = {tuple(np.round(p.direction, 3) + 0.0) for p in passes}
    if len(dirs) == 1:
        return f"{len(passes)} passes along ({', '.join(f'{v:g}' for v in dirs.pop())})"
    return f"{len(passes)} passes in {len(dirs)} directions"


def plan_roll(args: argparse.Namespace, policy: str) -> bool | str | None:
    """``plan_passes``' ``roll`` for ``policy``: False with ``--no-roll``; for coverage passes
    of a planner that rolls, ``"each"`` (each pass planned with the roll and without, the one
    that covers more kept); else None (the planner's own)."""
    if getattr(args, "no_roll", False):
        return False
    return "each" if args.passes == "coverage" and rolls(policy) else None


def plan_way(args: argparse.Namespace) -> str:
    """``plan_passes``' ``way``: for coverage passes ``"each"`` (each pass planned both ways,
    the one that covers more kept), else ``"given"``."""
    return "each" if args.passes == "coverage" else "given"


def _check_plan_arguments(args: argparse.Namespace) -> _PlanJob:
    """Every cheap check of ``plan``, before the part is loaded."""
    sensor = sensor_argument(args.n_points)
    _plugins.require("inspectsdk.simulators", args.backend, "simulator")
    args.cloud_formats = cloud_formats(args.cloud)
    if args.policy != "straight":
        load_policy(args.policy, sensor)  # a bad name or file fails here, not after planning
    direction(args.direction)
    if args.fill and args.passes != "coverage":
        raise InspectError(f"--fill fills a --passes coverage plan, not {args.passes}")
    name = Path(args.part).stem if Path(args.part).suffix else args.part
    out = OutputFolder(args.out or f"out/{name}", force=args.force)
    robot = T = None
    if args.robot != "none":
        robot = robot_argument(args)
        T = part_pose(args.part_pose, robot.description.T_base_part) if args.part_pose else None
    elif args.part_pose:
        raise InspectError("--part-pose places the part for a robot; --robot none has none")
    if args.setups is None:
        args.setups = 4 if robot is not None and T is None else 1
    if args.setups > 1 and robot is None:
        raise InspectError(
            "--setups splits the plan among a robot's placements; --robot none has none"
        )
    if args.setups > 1 and T is not None:
        raise InspectError(
            f"--setups {args.setups} splits the plan among searched placements; --part-pose "
            "gives the one placement"
        )
    return _PlanJob(sensor, out, robot, T)


def _stop_summary(plan: Plan) -> list[str]:
    """One line per pass that stopped early: where along it, and why."""
    lines = []
    for k, tr in enumerate(plan):
        if tr.status == "complete":
            continue
        p = tr.scan_pass
        if tr.fit is not None and tr.fit.kept_out:
            lines.append(
                f"pass {k}: the robot cannot take {tr.fit.kept_out_text()} of its "
                f"{tr.fit.profiles} profiles; kept out"
            )
            continue
        if len(tr) == 0:
            lines.append(f"pass {k} stopped at its start: {STOP_REASONS.get(tr.status, tr.status)}")
            continue
        # where the last profile's centre (the point at W_d on the optical axis, which
        # travels the pass) stopped; the sensor itself stands off it by its pitch
        T = tr.T_part_sensor[-1]
        centre = T[:3, 3] + plan.sensor.working_distance_m * T[:3, 2]
        u = float((centre - np.asarray(p.start)) @ p.direction)
        lines.append(
            f"pass {k} stopped after {len(tr)} profiles, {1e3 * u:.0f} of "
            f"{1e3 * p.length_m:.0f} mm along it: {STOP_REASONS.get(tr.status, tr.status)}"
        )
    return lines


def _print_metrics(plan: Plan, metrics: Metrics) -> None:
    rows = [
        ("distance MAE", f"{metrics.distance_mae_mm:.3f} mm"),
        ("distance median", f"{metrics.distance_median_mm:.3f} mm"),
        (
            "merged cloud",
            f"distance MAE {metrics.merged_distance_mae_mm:.3f} mm, "
            f"{100 * metrics.cloud_merged.mean() if len(metrics.cloud_merged) else 0:.0f} % of "
            "the cloud's points (where passes overlap, those nearest the standoff)",
        ),
        ("orientation MAE", f"{metrics.orientation_mae_deg:.3f}°"),
        ("orientation median", f"{metrics.orientation_median_deg:.3f}°"),
        (
            "incidence MAE",
            f"{metrics.incidence_mae_deg:.3f}° (across the line "
            f"{metrics.across_tilt_mae_deg:.3f}°)",
        ),
        ("profile spacing", f"{metrics.spacing_mean_mm:.3f} ± {metrics.spacing_std_mm:.3f} mm"),
        ("strip coverage", f"{100 * metrics.coverage:.1f} %"),
        ("surface coverage", metrics.coverage_map.report().replace("\n", "\n" + " " * 22)),
        ("points", f"{metrics.n_points:,}"),
        ("blind recovery", f"{sum(t.fallback_steps for t in plan)} steps"),
        ("passes complete", f"{sum(t.status == 'complete' for t in plan)} of {len(plan)}"),
    ]
    for k, v in rows:
        print(f"  {k:<20}{v}")


def _placed(
    job: _PlanJob, part: Part, plan: Plan, args: argparse.Namespace
) -> tuple[Any, tuple[Setup, ...] | None]:
    """The placement search; its best placement (where none works, with ``--setups N``,
    up to N setups that work; else with ``--allow-incomplete``, the closest) becomes the job's
    part pose. Returns the search and the setups (None: one placement)."""
    print(f"  searching where the part goes for the {args.robot} …")
    found = find_placement(plan, job.robot, part, job.sensor, table_z_m=args.table_z)
    best = found.best
    if best is None:
        # the closest: the finalists first, then by reach; none where nothing is reached
        closest = found[0] if len(found) and found[0].reachable > 0 else None
        split = ""
        if closest is not None and args.setups > 1:
            setups, split = _split(job, part, plan, args, found, closest)
            if setups is not None:
                return found, setups
        if closest is None or not args.allow_incomplete:
            hint = "" if closest is None else _CLOSEST_HINT
            if closest is not None and args.setups == 1 and len(plan) > 1:
                hint += _SETUPS_HINT
            raise InspectError(
                f"no placement on the table lets the {args.robot} scan the plan:\n"
                f"{found.report()}{split}{hint}"
            )
        best = closest
        print(
            f"  no placement lets the {args.robot} scan the whole plan "
            f"({found.searched} searched); --allow-incomplete: the closest, {best} "
            f"(--part-pose {best.part_pose_argument}); the poses it cannot take are kept out"
        )
    else:
        print(
            f"  placement: {best} (best of {found.searched} searched; "
            f"--part-pose {best.part_pose_argument})"
        )
    job.T_base_part = best.T_base_part
    return found, None


_CLOSEST_HINT = (
    "\n--allow-incomplete takes the closest and keeps out the poses the robot cannot take"
)
_SETUPS_HINT = (
    "\n--setups 2 splits the plan in two setups (3, 4: up to that many), the part moved "
    "between them"
)


def _split(
    job: _PlanJob, part: Part, plan: Plan, args: argparse.Namespace, found: Any, closest: Any
) -> tuple[tuple[Setup, ...] | None, str]:
    """The plan in at most ``--setups`` setups (:func:`~inspectsdk.placement.split_setups`)
    that all work; else None and why, for the error."""
    n = args.setups
    print(
        f"  no placement lets the {args.robot} scan the whole plan ({found.searched} "
        f"searched); --setups {n}: its passes in up to {n} setups, each searched …"
    )
    try:
        setups = split_setups(
            plan,
            job.robot,
            part,
            job.sensor,
            closest,
            most=n,
            on_setup=print_setup_tried,
            table_z_m=args.table_z,
        )
    except PlacementError as e:
        return None, f"\n--setups {n}: {e}"
    lines = [f"  setup {k}, {s}" for k, s in enumerate(setups, 1)]
    if any(s.best is None for s in setups):
        return None, (
            f"\n--setups {n}: no split in up to {n} setups finds a placement for each; the "
            "first split tried:\n" + "\n".join(lines)
        )
    print("\n".join(lines))
    return setups, ""


def _fitted(
    job: _PlanJob,
    part: Part,
    plan: Plan,
    args: argparse.Namespace,
    passes: Sequence[int] | None = None,
) -> Plan:
    """The plan fitted to the robot at the job's part pose, each pass's fit printed (as
    ``passes``, their numbers in the whole plan; by default 0, 1, …)."""
    from ..robot.reach import ReachError
    from ..robot_fit import fit_to_robot

    assert job.T_base_part is not None
    try:
        fitted = fit_to_robot(
            plan, job.robot, part, job.T_base_part, time_factor=args.time_factor, workers=None
        )
    except ReachError:
        joints = job.robot.solve(plan, job.T_base_part, workers=None)
        raise InspectError(
            f"the plan is not reachable by the {args.robot} with the part "
            f"at --part-pose:\n{joints.report()}{_nearest(job, part, plan, args)}"
        ) from None
    fits = [tr.fit for tr in fitted]
    motion, floor = sum(f.motion_s for f in fits), sum(f.floor_s for f in fits)
    planned = [f.planned_motion_s for f in fits]
    before = ""
    if all(t is not None for t in planned):
        before = f" (as planned {sum(t for t in planned if t is not None):.1f} s)"
    ratio = f"{motion / floor:.2f}" if floor > 0 else "-"
    print(
        f"  fitted to the {args.robot}: scan motion {motion:.1f} s{before}, {ratio} × "
        f"the sensor's {floor:.1f} s (--no-robot-fit keeps the plan as planned)"
    )
    for k, f in zip(passes or range(len(fits)), fits, strict=True):
        if len(fits) <= 12 or f.ratio > args.time_factor or f.kept_out:
            print(f"    pass {k}: {f}")
    return fitted


@dataclass
class _SetupRun:
    """One setup of a plan split in setups: its passes' plan (fitted), motion and check."""

    setup: Setup
    plan: Plan
    traj: Any = None
    collisions: Any = None

    @property
    def T_base_part(self) -> np.ndarray:
        assert self.setup.best is not None
        return self.setup.best.T_base_part


def _fitted_setups(
    job: _PlanJob, part: Part, plan: Plan, args: argparse.Namespace, setups: Sequence[Setup]
) -> tuple[Plan, list[_SetupRun]]:
    """Each setup's passes fitted to the robot at its placement (unless --no-robot-fit),
    and the whole plan of them, in its passes' order."""
    trajs = list(plan)
    runs = []
    for k, s in enumerate(setups):
        sub = s.plan(plan)
        run = _SetupRun(s, sub)
        if not args.no_robot_fit:
            job.T_base_part = run.T_base_part
            print(f"  setup {k + 1}:")
            run.plan = _fitted(job, part, sub, args, s.passes)
        for i, tr in zip(s.passes, run.plan, strict=True):
            trajs[i] = tr
        runs.append(run)
    job.T_base_part = None
    planner = runs[0].plan.planner if runs else plan.planner  # "…, fitted to the <robot>"
    return Plan(tuple(trajs), plan.sensor, planner), runs


def _solve_setups(
    job: _PlanJob, part: Part, runs: Sequence[_SetupRun], args: argparse.Namespace
) -> None:
    """IK, timing and the collision check of each setup (the search's own where the plan
    was not fitted)."""
    for k, run in enumerate(runs):
        job.T_base_part = run.T_base_part
        passes = pass_list(run.setup.passes)
        print(f"  setup {k + 1} ({passes}, numbered from 0 in its program):")
        run.traj, run.collisions = _solve_and_time(
            job, part, run.plan, args, run.setup.placements, reuse=args.no_robot_fit
        )
    job.T_base_part = None


def _solve_and_time(
    job: _PlanJob, part: Part, plan: Plan, args: argparse.Namespace, found: Any, reuse: bool
) -> tuple[Any, Any]:
    """IK along the plan, toppra timing and the collision check of the timed motion (the
    placement search's own, where it chose the pose and ``reuse``: the plan is the one it
    timed); raises if any pose is unreachable."""
    if found is not None and found.best is not None and reuse:
        traj, collisions = found.best.trajectory, found.best.collisions
    else:
        joints = job.robot.solve(plan, job.T_base_part, workers=None)
        if not joints.ok:
            raise InspectError(
                f"the plan is not reachable by the {args.robot} with the part "
                f"at --part-pose:\n{joints.report()}{_nearest(job, part, plan, args)}"
            )
        traj = time_parameterize(
            joints, job.robot, job.sensor, workers=None, part=part, table_z_m=args.table_z
        )
        collisions = traj.collisions
    print(
        f"  {args.robot} motion: {traj.duration_s:.1f} s, {len(traj.t)} samples at "
        f"{traj.rate_hz:g} Hz"
    )
    print("  " + collisions.report().replace("\n", "\n  "))
    if found is None and not collisions.ok:
        print(_nearest(job, part, plan, args).strip())
    return traj, collisions


def _nearest(job: _PlanJob, part: Part, plan: Plan, args: argparse.Namespace) -> str:
    """Where a search finds the working placement nearest the given --part-pose."""
    assert job.T_base_part is not None
    found = find_placement(
        plan, job.robot, part, job.sensor, T_start=job.T_base_part, table_z_m=args.table_z
    )
    near = found.nearest(job.T_base_part)
    if near is None:
        return "\nno placement on the table works either"
    pose = near.part_pose_argument
    return f"\nthe nearest placement that works: --part-pose {pose} ({near})"


def _mark_colliding(path: Path, hits: int) -> None:
    """Open a program that the collision check refused with a warning."""
    text = path.read_text()
    path.write_text(
        f"# WARNING: inspectsdk's collision check found {hits} hits in this motion (see "
        "collisions.txt); written with --allow-collisions\n" + text
    )


def _mark_incomplete(path: Path, stops: Sequence[str]) -> None:
    """Open the program of an incomplete plan with a warning."""
    text = path.read_text()
    path.write_text(
        f"# WARNING: the plan is incomplete ({len(stops)} of its passes not in full, see "
        "metrics.json: each is scanned where it was planned and reached); written with "
        "--allow-incomplete\n" + text
    )


def cmd_plan(args: argparse.Namespace) -> int:
    job = _check_plan_arguments(args)
    part = load_part_argument(args.part, args.units, args.force_size, args.step_tolerance)
    floor = floor_z(args.table_z, job.T_base_part, part)
    passes = _passes(args, part, job.sensor, floor)
    if job.robot is not None and job.T_base_part is not None:
        check_reach(job.robot, part, passes, job.T_base_part, job.sensor)
    elif job.robot is not None:
        check_reach_anywhere(job.robot, part, passes, job.sensor)
    smooth = args.pitch_smoothing
    planning: dict[str, Any] = dict(
        policy=args.policy,
        backend=args.backend,
        pitch_smoothing=smooth,
        roll=plan_roll(args, args.policy),
        way=plan_way(args),
        floor_z_m=floor,
    )
    plan = plan_passes(part, passes, job.sensor, progress=True, **planning)
    if args.fill:
        n = len(plan)
        plan = fill_plan(part, plan, job.sensor, rounds=args.fill, **planning)
        passes = [t.scan_pass for t in plan]
        print(f"{part.name}: {len(plan) - n} fill passes over what the scan left uncovered")
    print(f"{part.name}: {_passes_line(passes)}, {plan.n_profiles} profiles ({plan.planner})")
    complete = all(t.status == "complete" for t in plan)
    found = setups = None
    if job.robot is not None and job.T_base_part is None and (complete or args.allow_incomplete):
        found, setups = _placed(job, part, plan, args)  # before the scan is scored: fails fast
    runs: list[_SetupRun] = []
    fit = job.robot is not None and job.T_base_part is not None and not args.no_robot_fit
    if setups is not None:
        plan, runs = _fitted_setups(job, part, plan, args, setups)
        found = None  # each setup has its own search
    elif fit:
        planned, plan = plan, _fitted(job, part, plan, args)
        if args.part_pose and any(t.status == "unreachable" for t in plan):
            print(_nearest(job, part, planned, args).strip())
    metrics = evaluate(
        part,
        plan,
        job.sensor,
        seed=args.seed,
        progress=True,
        cloud_stride=args.ply_stride,
        backend=args.backend,
    )
    _print_metrics(plan, metrics)
    stops = _stop_summary(plan)
    for line in stops:
        print(f"  {line}")
    incomplete = bool(stops) or metrics.n_points == 0
    if metrics.n_points == 0:
        print("  the scan has no valid point: check the part's --units and the passes")
    traj = collisions = None
    if job.robot is not None and metrics.n_points > 0 and (not stops or args.allow_incomplete):
        if runs:
            _solve_setups(job, part, runs, args)
        else:
            traj, collisions = _solve_and_time(job, part, plan, args, found, reuse=not fit)
    label = policy_label(args.policy)
    results = {label: (plan, metrics)}
    if not args.no_report and not args.no_compare:
        for other in ("feedback", "straight"):
            if other != args.policy:
                p_other = plan_passes(
                    part,
                    passes,
                    job.sensor,
                    policy=other,
                    backend=args.backend,
                    pitch_smoothing=smooth,
                    roll=plan_roll(args, other),
                    way=plan_way(args),
                    floor_z_m=floor,
                )
                m_other = evaluate(
                    part, p_other, job.sensor, seed=args.seed, progress=True, backend=args.backend
                )
                results[other] = (p_other, m_other)
    _write_plan_outputs(
        job, args, part, plan, metrics, results, traj, stops, collisions, found, runs
    )
    checks = [collisions] if collisions is not None else [r.collisions for r in runs]
    hits = sum(len(c.hits) for c in checks if c is not None)
    if hits:
        what = (
            "wrote it anyway (--allow-collisions)"
            if args.allow_collisions
            else ("wrote no robot program (--allow-collisions writes it anyway)")
        )
        print(
            f"inspectsdk: the robot's motion collides ({hits} hits, see "
            f"{'collisions.txt' if runs == [] else 'setup*_collisions.txt'}); {what} "
            f"(exit {EXIT_INCOMPLETE})",
            file=sys.stderr,
        )
        return EXIT_INCOMPLETE
    if incomplete:
        if traj is not None or any(r.traj is not None for r in runs):
            what = "wrote the robot program anyway (--allow-incomplete)"
        elif job.robot is not None and metrics.n_points > 0:
            what = "no robot program is ready (--allow-incomplete writes it for what was planned)"
        else:
            what = f"no {'robot program' if job.robot is not None else 'result'} is ready"
        print(
            f"inspectsdk: the plan is incomplete; {what} (exit {EXIT_INCOMPLETE})", file=sys.stderr
        )
        return EXIT_INCOMPLETE
    return EXIT_OK


def _write_plan_outputs(
    job: _PlanJob,
    args: argparse.Namespace,
    part: Part,
    plan: Plan,
    metrics: Metrics,
    results: dict[str, tuple[Plan, Metrics]],
    traj: Any,
    stops: list[str],
    collisions: Any = None,
    found: Any = None,
    runs: Sequence[_SetupRun] = (),
) -> None:
    summary: dict[str, Any] = {
        "part": part.name,
        "planner": plan.planner,
        "backend": args.backend,
        "passes": len(plan),
        "status": "complete" if not stops and metrics.n_points else "incomplete",
        "pass_status": [t.status for t in plan],
        "stopped": stops,
    }
    summary.update(metrics.summary())
    summary["uncovered_m2"] = metrics.coverage_map.uncovered_m2
    if traj is not None:
        summary["robot"] = args.robot
        summary["motion_s"] = traj.duration_s
    if any(t.fit is not None for t in plan):
        summary["robot_fit"] = [t.fit.summary() for t in plan if t.fit is not None]
    if collisions is not None:
        summary["collisions"] = collisions.summary()
    if job.T_base_part is not None:
        summary["T_base_part"] = np.asarray(job.T_base_part).tolist()
    if runs:
        summary["robot"] = args.robot
        summary["setups"] = [_setup_summary(r) for r in runs]
        if all(r.traj is not None for r in runs):
            summary["motion_s"] = sum(r.traj.duration_s for r in runs)
    with job.out.staging() as stage:
        (stage / "metrics.json").write_text(dumps(summary))
        for fmt in args.cloud_formats:
            export(metrics, stage / f"scan.{fmt}", plan=plan)
        if not args.no_report:
            extra = {"passes": str(len(plan)), "profiles": str(plan.n_profiles)}
            if traj is not None:
                extra["robot motion"] = f"{args.robot}, {traj.duration_s:.1f} s"
            for i, line in enumerate(stops):
                extra[f"stopped ({i + 1})"] = line
            if found is not None:
                taken = found.best or f"none works; --allow-incomplete: the closest, {found[0]}"
                extra["placement"] = f"{taken} (searched {found.searched})"
            for k, r in enumerate(runs):
                motion = "" if r.traj is None else f"; motion {r.traj.duration_s:.1f} s"
                check = "" if r.collisions is None else f"; {r.collisions.report().splitlines()[0]}"
                pose = r.setup.best.part_pose_argument if r.setup.best is not None else "-"
                extra[f"setup {k + 1}"] = (
                    f"{pass_list(r.setup.passes)}, the part at --part-pose {pose}{motion}{check}"
                )
            if collisions is not None:
                extra["collision check"] = collisions.report().splitlines()[0]
                for k in sorted(collisions.clearance_m):
                    where = "moves" if k < 0 else f"pass {k}"
                    text = collisions.clearance_text(k)
                    extra[f"clearance, {where}"] = f"{text} ({collisions.closest[k][0]})"
            figures = []
            if found is not None:
                title = "Where the part can go (placement search)"
                figures.append(("reachability.png", title, lambda p: found.plot(p, part)))
            for k, r in enumerate(runs):
                title = f"Where the part can go for setup {k + 1} ({pass_list(r.setup.passes)})"
                draw = partial(r.setup.placements.plot, part=part)
                figures.append((f"setup{k + 1}_reachability.png", title, draw))
            write_report(
                stage,
                part,
                results,
                main=policy_label(args.policy),
                extra=extra,
                figures=figures,
                robot=job.robot if traj is not None or runs else None,
                trajectory=traj,
                T_base_part=job.T_base_part,
                setups=[SetupMotion(r.setup.passes, r.traj, r.T_base_part) for r in runs],
            )
        if found is not None and args.no_report:
            found.plot(stage / "reachability.png", part)
        _write_robot_files(stage, "", job, args, traj, collisions, stops)
        for k, r in enumerate(runs):
            prefix = f"setup{k + 1}_"
            if args.no_report:
                r.setup.placements.plot(stage / f"{prefix}reachability.png", part)
            _write_robot_files(stage, prefix, job, args, r.traj, r.collisions, stops)
            program = stage / f"{prefix}program.script"
            if program.exists():
                assert r.setup.best is not None
                program.write_text(
                    f"# setup {k + 1} of {len(runs)}: the plan's {pass_list(r.setup.passes)} "
                    f"(numbered from 0 below), the part at --part-pose "
                    f"{r.setup.best.part_pose_argument} (x,y,z,roll,pitch,yaw; m, deg)\n"
                    + program.read_text()
                )
        names = sorted(p.name for p in stage.iterdir())
    clouds = ", ".join(f"scan.{f}" for f in args.cloud_formats)
    thinned = "" if args.ply_stride == 1 else f"; thinned to every {args.ply_stride}th ray"
    print(
        f"wrote {', '.join(names)} to {job.out.path}/ ({len(metrics.cloud_points):,} points in "
        f"{clouds}{thinned})"
    )


def _setup_summary(run: _SetupRun) -> dict[str, Any]:
    """metrics.json's entry of one setup."""
    out: dict[str, Any] = {
        "passes": list(run.setup.passes),
        "T_base_part": np.asarray(run.T_base_part).tolist(),
        "placement": str(run.setup.best),
    }
    if run.traj is not None:
        out["motion_s"] = run.traj.duration_s
    if run.collisions is not None:
        out["collisions"] = run.collisions.summary()
    return out


def _write_robot_files(
    stage: Path,
    prefix: str,
    job: _PlanJob,
    args: argparse.Namespace,
    traj: Any,
    collisions: Any,
    stops: Sequence[str],
) -> None:
    """The collision check's report and, where it passed (or --allow-collisions), the robot
    program and the trajectory in each format, their names after ``prefix``."""
    if collisions is not None:
        (stage / f"{prefix}collisions.txt").write_text(collisions.report(most=10_000) + "\n")
    if traj is None or not (collisions is None or collisions.ok or args.allow_collisions):
        return
    mount = job.robot.description.T_flange_sensor
    program = stage / f"{prefix}program.script"
    export(traj, program, T_flange_sensor=mount)
    if collisions is not None and not collisions.ok:
        _mark_colliding(program, len(collisions.hits))
    if stops:
        _mark_incomplete(program, stops)
    export(traj, stage / f"{prefix}trajectory.csv")
    export(traj, stage / f"{prefix}trajectory.json")
    export(traj, stage / f"{prefix}trajectory.yaml")  # ROS 2, at the program's waypoints
    export(traj, stage / f"{prefix}trajectory_goal.yaml", "ros-goal")
