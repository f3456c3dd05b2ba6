"""The ``inspectsdk`` command line: ``inspectsdk plan pen_holder``, ``inspectsdk parts list``.

Every argument is checked before any heavy work. Exit codes:

- 0: done.
- 1: an internal error (a bug: please report it; ``-v`` prints the traceback).
- 2: bad input, or a failure the message explains; nothing is written.
- 3: the plan is incomplete (a pass stopped early) or its scan has no valid point: the
  metrics, the scan and the report are written for inspection, no robot program.
- 130: interrupted (Ctrl-C); 143: terminated (SIGTERM). Temporary files are removed and no
  output is changed.

``plan --out DIR`` writes into DIR file by file and never deletes or overwrites a file that
inspectsdk did not write there (:class:`~inspectsdk.outputs.OutputFolder`).
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import _plugins, parts
from .errors import InspectError, PassError, PoseError
from .metrics import Metrics, evaluate
from .outputs import OutputFolder, atomic_write, check_writable_file, dumps
from .part import FORMATS, UNITS_M, Part, load_part, size_problem
from .passes import Pass, boustrophedon, centre_pass, default_passes
from .planner import PITCH_SMOOTHING, Plan, check_pitch_smoothing, plan_passes
from .sensor import SensorSpec

log = logging.getLogger("inspectsdk.cli")

EXIT_OK, EXIT_INTERNAL, EXIT_ERROR, EXIT_INCOMPLETE = 0, 1, 2, 3
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
#: Planning refuses passes that add up to more profiles than this (``--max-profiles``).
MAX_PROFILES = 1_000_000
#: Why a pass stops early, for the summary.
STOP_REASONS = {
    "blind": "the sensor saw no surface for several profiles (a gap in the part, or the "
    "pass leaves it)",
    "out_of_workspace": "the sensor left the planner's workspace (too far from the pass start "
    "in height or advance)",
    "step_cap": "the planner reached its step cap before the end of the pass",
}


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` runs."""


def _load(spec: str, units: str | None, force_size: bool) -> Part:
    if spec in parts.BUILDERS:
        return parts.get(spec)
    if not Path(spec).suffix:
        return parts.get(spec)  # raises with the list of built-in names
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*that looks wrong", module="inspectsdk")
        part = load_part(spec, units=units or "mm")
    problem = size_problem(part, units or "mm")
    if problem and not (force_size and units is not None):
        how = (
            "if that size is right, pass --force-size"
            if units is not None
            else "give --units and, if that size is right, --force-size"
        )
        raise InspectError(f"{spec}: {problem}; {how}")
    return part


def _direction(text: str | None) -> tuple[float, float, float] | None:
    """--direction: "x", "y" or "dx,dy,dz" in the part frame; None: the layout's default."""
    if text is None:
        return None
    named = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0)}
    if text.lower() in named:
        return named[text.lower()]
    vals = _floats(text)
    if vals is None or len(vals) != 3 or np.linalg.norm(vals) == 0:
        raise InspectError(f"--direction wants x, y or dx,dy,dz (a non-zero vector), got {text!r}")
    return (vals[0], vals[1], vals[2])


def _floats(text: str) -> list[float] | None:
    """Comma-separated finite numbers, or None."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        return None
    return vals if all(math.isfinite(v) for v in vals) else None


def _part_pose(text: str | None, default: np.ndarray) -> np.ndarray:
    """--part-pose, or the robot description's default pose of a part."""
    T = np.array(default, dtype=float)
    if text:
        T = np.eye(4)
        vals = _floats(text)
        if vals is None or len(vals) not in (3, 6):
            raise PoseError(
                "--part-pose", f"wants x,y,z[,roll,pitch,yaw] in m and deg, got {text!r}"
            )
        T[:3, 3] = vals[:3]
        if len(vals) == 6:
            from scipy.spatial.transform import Rotation

            T[:3, :3] = Rotation.from_euler("xyz", vals[3:], degrees=True).as_matrix()
    return T


def _sensor(n_points: int | None) -> SensorSpec:
    return SensorSpec() if n_points is None else SensorSpec(n_points=n_points)


def _passes(args: argparse.Namespace, part: Part, sensor: SensorSpec) -> list[Pass]:
    direction = _direction(args.direction)
    if args.passes == "boustrophedon":
        passes = boustrophedon(part, sensor, direction=direction, overlap=args.overlap)
    elif args.passes == "centre":
        passes = [centre_pass(part, direction=direction or (1.0, 0.0, 0.0))]
    elif direction is not None:
        raise InspectError("--direction sets --passes boustrophedon or centre, not default")
    else:
        passes = default_passes(part, sensor)
    _check_profiles(passes, sensor, args.max_profiles)
    return passes


def _check_profiles(passes: list[Pass], sensor: SensorSpec, cap: int) -> None:
    n = sum(p.length_m for p in passes) / sensor.profile_spacing_m
    if n > cap:
        raise PassError(
            None,
            f"{len(passes)} passes of {sum(p.length_m for p in passes):.1f} m in all would "
            f"take about {n:,.0f} profiles, above --max-profiles {cap:,}; check the part's "
            "--units, scan a region, or raise --max-profiles",
        )


def _policy_label(policy: str) -> str:
    return Path(policy).stem if Path(policy).suffix else policy


@dataclass
class _PlanJob:
    """What ``plan`` was asked to do, every argument checked."""

    sensor: SensorSpec
    out: OutputFolder
    robot: Any  # inspectsdk.robot.Robot, or None
    T_base_part: np.ndarray | None


def _check_plan_arguments(args: argparse.Namespace) -> _PlanJob:
    """Every cheap check of ``plan``, before the part is loaded."""
    sensor = _sensor(args.n_points)
    if args.units is not None and args.units not in UNITS_M:
        raise InspectError(f"--units {args.units!r}: use one of {', '.join(UNITS_M)}")
    if args.policy != "straight":
        from .policy import load_policy

        load_policy(args.policy, sensor)  # a bad name or file fails here, not after planning
    _direction(args.direction)
    name = Path(args.part).stem if Path(args.part).suffix else args.part
    out = OutputFolder(args.out or f"out/{name}", force=args.force)
    robot = T = None
    if args.robot != "none":
        _plugins.require("inspectsdk.robots", args.robot, "robot")
        _plugins.require("inspectsdk.kinematics", args.kinematics, "kinematics plugin")
        _part_pose(args.part_pose, np.eye(4))  # a bad pose fails before the robot loads
        from .robot import load_robot

        robot = load_robot(args.robot, args.kinematics)
        T = _part_pose(args.part_pose, robot.description.T_base_part)
    elif args.part_pose:
        raise InspectError("--part-pose places the part for a robot; --robot none has none")
    return _PlanJob(sensor, out, robot, T)


def _stop_summary(plan: Plan) -> list[str]:
    """One line per pass that stopped early: where along it, and why."""
    lines = []
    for k, tr in enumerate(plan):
        if tr.status == "complete":
            continue
        p = tr.scan_pass
        u = float((tr.T_part_sensor[-1, :3, 3] - np.asarray(p.start)) @ p.direction)
        lines.append(
            f"pass {k} stopped after {len(tr)} profiles, {1e3 * u:.0f} of "
            f"{1e3 * p.length_m:.0f} mm along it: {STOP_REASONS.get(tr.status, tr.status)}"
        )
    return lines


def _print_metrics(plan: Plan, metrics: Metrics) -> None:
    rows = [
        ("distance MAE", f"{metrics.distance_mae_mm:.3f} mm"),
        ("distance median", f"{metrics.distance_median_mm:.3f} mm"),
        ("orientation MAE", f"{metrics.orientation_mae_deg:.3f}°"),
        ("orientation median", f"{metrics.orientation_median_deg:.3f}°"),
        ("profile spacing", f"{metrics.spacing_mean_mm:.3f} ± {metrics.spacing_std_mm:.3f} mm"),
        ("coverage", f"{100 * metrics.coverage:.1f} %"),
        ("points", f"{metrics.n_points:,}"),
        ("blind recovery", f"{sum(t.fallback_steps for t in plan)} steps"),
        ("passes complete", f"{sum(t.status == 'complete' for t in plan)} of {len(plan)}"),
    ]
    for k, v in rows:
        print(f"  {k:<20}{v}")


def _solve_and_time(job: _PlanJob, plan: Plan, args: argparse.Namespace) -> Any:
    """IK along the plan and toppra timing; raises if any pose is unreachable."""
    from .timing import time_parameterize

    joints = job.robot.solve(plan, job.T_base_part, workers=None)
    if not joints.ok:
        raise InspectError(
            f"the plan is not reachable by the {args.robot} with the part "
            f"at --part-pose:\n{joints.report()}"
        )
    traj = time_parameterize(joints, job.robot, job.sensor, workers=None)
    print(
        f"  {args.robot} motion: {traj.duration_s:.1f} s, {len(traj.t)} samples at "
        f"{traj.rate_hz:g} Hz"
    )
    return traj


def cmd_plan(args: argparse.Namespace) -> int:
    job = _check_plan_arguments(args)
    part = _load(args.part, args.units, args.force_size)
    passes = _passes(args, part, job.sensor)
    if job.robot is not None and job.T_base_part is not None:
        from .robot import check_reach

        check_reach(job.robot, part, passes, job.T_base_part, job.sensor)
    smooth = args.pitch_smoothing
    plan = plan_passes(
        part, passes, job.sensor, policy=args.policy, pitch_smoothing=smooth, progress=True
    )
    along = ", ".join(f"{v:g}" for v in np.round(passes[0].direction, 3) + 0.0)
    print(
        f"{part.name}: {len(plan)} passes along ({along}), {plan.n_profiles} profiles "
        f"({args.policy})"
    )
    metrics = evaluate(
        part, plan, job.sensor, seed=args.seed, progress=True, cloud_stride=args.ply_stride
    )
    _print_metrics(plan, metrics)
    stops = _stop_summary(plan)
    for line in stops:
        print(f"  {line}")
    incomplete = bool(stops) or metrics.n_points == 0
    if metrics.n_points == 0:
        print("  the scan has no valid point: check the part's --units and the passes")
    traj = None
    if job.robot is not None and not incomplete:
        traj = _solve_and_time(job, plan, args)
    label = _policy_label(args.policy)
    results = {label: (plan, metrics)}
    if not args.no_report and not args.no_compare:
        for other in ("feedback", "straight"):
            if other != args.policy:
                p_other = plan_passes(
                    part, passes, job.sensor, policy=other, pitch_smoothing=smooth
                )
                results[other] = (
                    p_other,
                    evaluate(part, p_other, job.sensor, seed=args.seed, progress=True),
                )
    _write_plan_outputs(job, args, part, plan, metrics, results, traj, stops)
    if incomplete:
        what = "robot program" if job.robot is not None else "result"
        print(
            f"inspectsdk: the plan is incomplete; no {what} is ready (exit {EXIT_INCOMPLETE})",
            file=sys.stderr,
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
) -> None:
    from .export import export

    summary: dict[str, Any] = {
        "part": part.name,
        "planner": args.policy,
        "passes": len(plan),
        "status": "complete" if not stops and metrics.n_points else "incomplete",
        "pass_status": [t.status for t in plan],
        "stopped": stops,
    }
    summary.update(metrics.summary())
    if traj is not None:
        summary["robot"] = args.robot
        summary["motion_s"] = traj.duration_s
    with job.out.staging() as stage:
        (stage / "metrics.json").write_text(dumps(summary))
        export(metrics, stage / "scan.ply")
        if not args.no_report:
            from .report import write_report

            extra = {"passes": str(len(plan)), "profiles": str(plan.n_profiles)}
            if traj is not None:
                extra["robot motion"] = f"{args.robot}, {traj.duration_s:.1f} s"
            for i, line in enumerate(stops):
                extra[f"stopped ({i + 1})"] = line
            write_report(stage, part, results, main=_policy_label(args.policy), extra=extra)
        if traj is not None:
            export(traj, stage / "program.script")
            export(traj, stage / "trajectory.csv")
            export(traj, stage / "trajectory.json")
        names = sorted(p.name for p in stage.iterdir())
    thinned = "" if args.ply_stride == 1 else f"; scan.ply thinned to every {args.ply_stride}th ray"
    print(
        f"wrote {', '.join(names)} to {job.out.path}/ ({len(metrics.cloud_points):,} points in "
        f"scan.ply{thinned})"
    )


def cmd_evaluate(args: argparse.Namespace) -> int:
    sensor = _sensor(args.n_points)
    if args.json:
        check_writable_file(args.json, "--json file")
    policies = args.policy or ["default", "feedback", "preview", "straight"]
    for policy in policies:
        if policy != "straight":
            from .policy import load_policy

            load_policy(policy, sensor)
    part = _load(args.part, args.units, args.force_size)
    passes = default_passes(part, sensor)
    _check_profiles(passes, sensor, args.max_profiles)
    print(f"{part.name}: {len(passes)} passes; N = {sensor.n_points}, noise on, seed {args.seed}")
    head = (
        f"{'planner':<22}{'dist MAE':>10}{'dist med':>10}{'ori MAE':>9}{'ori med':>9}"
        f"{'coverage':>10}{'spacing':>9}{'complete':>10}"
    )
    print(head + "\n" + "-" * len(head))
    summary = {}
    incomplete = False
    for policy in policies:
        plan = plan_passes(
            part, passes, sensor, policy=policy, pitch_smoothing=args.pitch_smoothing
        )
        m = evaluate(part, plan, sensor, seed=args.seed, progress=True, cloud_stride=64)
        done = sum(t.status == "complete" for t in plan)
        incomplete |= done < len(plan) or m.n_points == 0
        summary[policy] = {**m.summary(), "passes_complete": done, "passes": len(plan)}
        print(
            f"{policy:<22}{m.distance_mae_mm:10.3f}{m.distance_median_mm:10.3f}"
            f"{m.orientation_mae_deg:9.3f}{m.orientation_median_deg:9.3f}"
            f"{100 * m.coverage:9.1f}%{m.spacing_mean_mm:9.3f}{f'{done}/{len(plan)}':>10}"
        )
    print("(distance mm, orientation degrees, spacing mm)")
    if args.json:
        atomic_write(Path(args.json), lambda f: f.write(dumps(summary)))
    if incomplete:
        print(
            f"inspectsdk: a plan is incomplete or its scan empty (exit {EXIT_INCOMPLETE})",
            file=sys.stderr,
        )
        return EXIT_INCOMPLETE
    return EXIT_OK


def cmd_robots(args: argparse.Namespace) -> int:
    from . import _plugins

    for group, what in (
        ("inspectsdk.robots", "robots"),
        ("inspectsdk.kinematics", "kinematics plugins"),
        ("inspectsdk.simulators", "simulators"),
    ):
        names = _plugins.available(group)
        print(f"{what + ':':<20}{', '.join(names) or '(none installed)'}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    try:
        from .rl import TrainConfig, train
    except ImportError as exc:
        raise InspectError(
            f"training needs the train extra: pip install 'inspectsdk[train]' ({exc})"
        ) from exc
    check_writable_file(Path(args.out) / "policy.json", "run folder")
    cfg = TrainConfig()
    try:
        if args.timesteps:
            cfg = replace(cfg, total_timesteps=args.timesteps)
        if args.seed is not None:
            cfg = replace(cfg, seed=args.seed)
        if args.selection is not None:
            cfg = replace(cfg, selection=args.selection)
    except ValueError as exc:
        raise InspectError(str(exc)) from exc
    path = train(cfg, args.out, progress=True, evaluate_parts=not args.no_eval)
    print(f"wrote {path} and {path.with_suffix('.json')}")
    return EXIT_OK


def cmd_parts(args: argparse.Namespace) -> int:
    if args.action == "list":
        for name in parts.names():
            part = parts.get(name)
            dims = " × ".join(f"{1e3 * e:.0f}" for e in part.extents)
            print(f"{name:<16}{dims} mm, {len(part.faces):,} faces")
        return EXIT_OK
    if not args.name or not args.file:
        raise InspectError("usage: inspectsdk parts export NAME FILE")
    ext = Path(args.file).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise InspectError(
            f"{args.file}: format {ext or '(none)'!r} is not supported; use one of "
            f"{', '.join(FORMATS)}"
        )
    check_writable_file(args.file)
    part = parts.get(args.name)
    mesh = part.copy()
    mesh.apply_scale(1000.0)  # files in millimetres, as load_part expects by default
    data = mesh.export(file_type=ext)
    binary = isinstance(data, bytes)
    atomic_write(Path(args.file), lambda f: f.write(data), binary=binary)
    print(f"wrote {args.file} (millimetres)")
    return EXIT_OK


def _sigma(text: str) -> float:
    """--pitch-smoothing: a finite number of profiles >= 0 (:func:`check_pitch_smoothing`)."""
    try:
        value = float(text)
        check_pitch_smoothing(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"want a number of profiles >= 0, got {text!r}") from None
    return value


def _count(low: int) -> Callable[[str], int]:
    """An argparse type: an int >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"want an integer >= {low}, got {text!r}")
        return value

    return parse


def _part_arguments(p: argparse.ArgumentParser) -> None:
    """The part and scan-sampling arguments that plan and evaluate share."""
    p.add_argument("part", help="a mesh file (STL, OBJ, PLY) or a built-in part name")
    p.add_argument(
        "--units",
        choices=list(UNITS_M),
        help="units of a mesh file (default mm); a part outside 5 mm..5 m is refused unless "
        "--units is given with --force-size",
    )
    p.add_argument(
        "--force-size", action="store_true", help="accept a part outside 5 mm..5 m (with --units)"
    )
    p.add_argument("--n-points", type=_count(2), help="rays per profile (default 2048)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument(
        "--pitch-smoothing",
        type=_sigma,
        default=PITCH_SMOOTHING,
        help="sigma in profiles of the Gaussian that smooths each closed-loop pass's pitch "
        f"(default {PITCH_SMOOTHING:g}; 0: the policy's own pitch)",
    )
    p.add_argument(
        "--max-profiles",
        type=_count(1),
        default=MAX_PROFILES,
        help=f"refuse passes that add up to more profiles (default {MAX_PROFILES:,})",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="inspectsdk", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = p.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan and evaluate a scan of a part")
    _part_arguments(plan)
    plan.add_argument(
        "--policy",
        default="default",
        help="default (shipped RL policy), feedback, preview (feedback looking 5 mm ahead, "
        "on the median depth, its advance making up for pitch steps), straight, or a "
        ".onnx/.zip",
    )
    plan.add_argument("--robot", default="ur3e", help="robot name, or none (default ur3e)")
    plan.add_argument("--kinematics", default="pinocchio", help="kinematics plugin")
    plan.add_argument("--part-pose", help="part in the robot base frame: x,y,z[,r,p,y] m, deg")
    plan.add_argument(
        "--passes",
        choices=["default", "boustrophedon", "centre"],
        default="default",
        help="how to lay the scan passes",
    )
    plan.add_argument(
        "--direction",
        help="scan direction of a boustrophedon or centre pass: x, y or dx,dy,dz (part frame;"
        " default: the raster's raster_direction, X for a centre pass)",
    )
    plan.add_argument("--overlap", type=float, default=0.2, help="raster overlap, 0..1")
    plan.add_argument(
        "--out",
        help="output folder (default out/PART): new, empty, or an earlier inspectsdk output; "
        "files inspectsdk did not write are never deleted or overwritten",
    )
    plan.add_argument(
        "--force",
        action="store_true",
        help="write into a folder that holds other files (still never replacing them)",
    )
    plan.add_argument(
        "--ply-stride",
        type=_count(1),
        default=1,
        help="keep the points of every k-th ray in scan.ply (default 1: every valid point)",
    )
    plan.add_argument("--no-report", action="store_true", help="skip the figures and HTML")
    plan.add_argument(
        "--no-compare",
        action="store_true",
        help="report the chosen policy only (no feedback/straight baselines)",
    )
    plan.set_defaults(func=cmd_plan)
    ev = sub.add_parser("evaluate", help="score planners on a part (full-resolution noisy scan)")
    _part_arguments(ev)
    ev.add_argument(
        "--policy",
        action="append",
        help="planner to score; repeat for several (default: default, feedback, preview, straight)",
    )
    ev.add_argument("--json", help="also write the figures to this JSON file (strict JSON)")
    ev.set_defaults(func=cmd_evaluate)
    rb = sub.add_parser("robots", help="list installed robots, kinematics and simulators")
    rb.set_defaults(func=cmd_robots)
    tr = sub.add_parser("train", help="train a PPO policy with the shipped config")
    tr.add_argument("--out", default="runs/default", help="run folder (default runs/default)")
    tr.add_argument("--timesteps", type=_count(1), help="override total timesteps")
    tr.add_argument("--seed", type=int, default=None, help="override the seed")
    tr.add_argument(
        "--selection",
        help="override how the exported checkpoint is chosen on held-out surfaces: metrics, "
        "reward or none",
    )
    tr.add_argument("--no-eval", action="store_true", help="skip measuring the built-in parts")
    tr.set_defaults(func=cmd_train)
    pp = sub.add_parser("parts", help="list or export the built-in parts")
    pp.add_argument("action", choices=["list", "export"])
    pp.add_argument("name", nargs="?")
    pp.add_argument("file", nargs="?", help=f"a {', '.join(FORMATS)} file (millimetres)")
    pp.set_defaults(func=cmd_parts)
    return p


@contextmanager
def _cli_signals_and_warnings(verbose: bool) -> Iterator[None]:
    """SIGTERM raised as :class:`_Terminated` (so every cleanup runs), and warnings printed
    as one ``inspectsdk: warning:`` line each; both restored on exit."""

    def on_term(signum: int, frame: object) -> None:
        raise _Terminated

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        where = f" ({category.__name__}, {filename}:{lineno})" if verbose else ""
        print(f"inspectsdk: warning: {message}{where}", file=sys.stderr)

    in_main = _is_main_thread()
    old_term = signal.signal(signal.SIGTERM, on_term) if in_main else None
    old_show = warnings.showwarning
    warnings.showwarning = show
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="hppfcl")
            yield
    finally:
        warnings.showwarning = old_show
        if in_main:
            signal.signal(signal.SIGTERM, old_term)


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        with _cli_signals_and_warnings(args.verbose):
            return int(args.func(args))
    except InspectError as exc:
        print(f"inspectsdk: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:  # a disk that fills up, a folder removed under us
        print(f"inspectsdk: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("inspectsdk: interrupted; no output was changed", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        print("inspectsdk: terminated; no output was changed", file=sys.stderr)
        return EXIT_TERMINATED
    except Exception as exc:
        if args.verbose:
            traceback.print_exc()
        print(
            f"inspectsdk: internal error: {type(exc).__name__}: {exc} (a bug: please report "
            "it, with the output of -v)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
