"""``inspectsdk evaluate``, ``robots``, ``train`` and ``parts``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import _plugins, parts
from ..errors import InspectError
from ..metrics import evaluate
from ..outputs import atomic_write, check_writable_file, dumps
from ..part import FORMATS
from ..passes import default_passes
from ..planner import plan_passes
from ..policy import load_policy
from .common import EXIT_INCOMPLETE, EXIT_OK, check_profiles, load_part_argument, sensor_argument


def cmd_evaluate(args: argparse.Namespace) -> int:
    sensor = sensor_argument(args.n_points)
    _plugins.require("inspectsdk.simulators", args.backend, "simulator")
    if args.json:
        check_writable_file(args.json, "--json file")
    policies = args.policy or ["default", "paper", "feedback", "preview", "straight"]
    for policy in policies:
        if policy != "straight":
            load_policy(policy, sensor)
    part = load_part_argument(args.part, args.units, args.force_size)
    passes = default_passes(part, sensor)
    check_profiles(passes, sensor, args.max_profiles)
    print(
        f"{part.name}: {len(passes)} passes; N = {sensor.n_points}, noise on, seed {args.seed}, "
        f"{args.backend}"
    )
    head = (
        f"{'planner':<22}{'dist MAE':>10}{'dist med':>10}{'ori MAE':>9}{'ori med':>9}"
        f"{'inc MAE':>9}{'coverage':>10}{'spacing':>9}{'complete':>10}"
    )
    print(head + "\n" + "-" * len(head))
    summary = {}
    incomplete = False
    for policy in policies:
        plan = plan_passes(
            part,
            passes,
            sensor,
            policy=policy,
            backend=args.backend,
            pitch_smoothing=args.pitch_smoothing,
            roll=False if args.no_roll else None,
        )
        m = evaluate(
            part, plan, sensor, seed=args.seed, progress=True, cloud_stride=64, backend=args.backend
        )
        done = sum(t.status == "complete" for t in plan)
        incomplete |= done < len(plan) or m.n_points == 0
        summary[policy] = {**m.summary(), "passes_complete": done, "passes": len(plan)}
        print(
            f"{policy:<22}{m.distance_mae_mm:10.3f}{m.distance_median_mm:10.3f}"
            f"{m.orientation_mae_deg:9.3f}{m.orientation_median_deg:9.3f}"
            f"{m.incidence_mae_deg:9.3f}"
            f"{100 * m.coverage:9.1f}%{m.spacing_mean_mm:9.3f}{f'{done}/{len(plan)}':>10}"
        )
    print(
        "(distance mm; orientation degrees in the pitch plane; inc: the 3-D angle of normal "
        "and optical axis; spacing mm)"
    )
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
        from ..rl import TrainConfig, train
    except ImportError as exc:
        raise InspectError(
            f"training needs the train extra: pip install 'inspectsdk[train]' ({exc})"
        ) from exc
    check_writable_file(Path(args.out) / "policy.json", "run folder")
    _plugins.require("inspectsdk.simulators", args.backend, "simulator")
    cfg = TrainConfig()
    try:
        if args.timesteps:
            cfg = replace(cfg, total_timesteps=args.timesteps)
        if args.seed is not None:
            cfg = replace(cfg, seed=args.seed)
        if args.selection is not None:
            cfg = replace(cfg, selection=args.selection)
        if args.roll:
            cfg = replace(cfg, env=replace(cfg.env, roll=True))
        if args.backend != cfg.backend:
            cfg = replace(cfg, backend=args.backend)
    except ValueError as exc:
        raise InspectError(str(exc)) from exc
    if args.seeds is None:
        if args.address or args.no_ray:
            raise InspectError("--address and --no-ray go with --seeds")
        path = train(cfg, args.out, progress=True, evaluate_parts=not args.no_eval)
        print(f"wrote {path} and {path.with_suffix('.json')}")
        return EXIT_OK
    from ..rl import train_seeds

    try:
        path = train_seeds(
            cfg,
            args.seeds,
            args.out,
            evaluate_parts=not args.no_eval,
            use_ray=False if args.no_ray else None,
            address=args.address,
        )
    except ValueError as exc:
        raise InspectError(str(exc)) from exc
    except RuntimeError as exc:
        raise InspectError(f"train --seeds: {exc}") from exc
    runs = json.loads((Path(args.out) / "runs.json").read_text())
    for r in runs["runs"]:
        mark = "picked" if Path(r["dir"]).name == runs["picked"] else ""
        what = r.get("error") or f"{r['selected']} {_score_text(r['score'])}"
        print(f"  seed {r['seed']:<4} {what}  {mark}")
    print(f"wrote {path} and {path.with_suffix('.json')} (from {runs['picked']}); runs.json")
    return EXIT_OK


def _score_text(score: dict) -> str:
    """A run's selection score in a few words."""
    if "reward_per_step" in score:
        return f"reward/step {score['reward_per_step']:.4f}"
    return (
        f"complete {100 * score['complete']:.0f}%, worst ratio {score['worst_ratio']:.3f}"
        f"{'' if score['smooth'] else ', jittery'}"
    )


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


def cmd_batch(args: argparse.Namespace) -> int:
    """``inspectsdk batch``: plan each part; exit 0 if all are done, else the worst part's code
    (3 incomplete, 2 failed, 1 internal error), after the whole batch."""
    import shlex

    from ..batch import run_batch

    plan_args = shlex.split(args.plan_args)
    results = run_batch(
        args.parts,
        args.out,
        plan_args,
        use_ray=False if args.no_ray else None,
        address=args.address,
        workers=args.workers,
    )
    width = max(len(r.name) for r in results)
    for r in results:
        why = f"  {r.error}" if r.error and r.exit_code else ""
        print(f"  {r.name:<{width}}  {r.status:<10} {r.seconds:6.1f} s{why}")
    done = sum(r.exit_code == 0 for r in results)
    print(f"batch: {done} of {len(results)} parts done; summary in {args.out}/batch.csv, .html")
    codes = [r.exit_code for r in results if r.exit_code]
    return 0 if not codes else (3 if set(codes) == {3} else min(c for c in codes if c != 3))
