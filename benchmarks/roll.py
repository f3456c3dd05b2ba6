"""Roll against the paper's two-DOF task: on held-out procedural surfaces shaped across the
pass (tilted 20–35°, twisted, saddles) and on the four built-in parts, the distance MAE, the
incidence MAE (the full 3-D angle between normal and optical axis), the pitch-plane
orientation MAE and the coverage of straight / feedback and paper (the shipped policy in the
paper's two-DOF task) / feedback+roll and default (the same with the controller's roll law) /
a policy trained with the roll (its 4 actions its own), where one is given.

Full-resolution noisy scans (N = 2048 unless --n-points, noise on, seed k per surface); the
held-out surfaces are drawn from their own seed (neither the training's nor the checkpoint
selection's) and their points are pooled per shape. Targets (issue 17): with roll, distance
and incidence MAE each <= 0.5x the two-DOF planner's on the tilted surfaces; no worse than the
two-DOF planner on the built-in parts (ratio <= 1.01: 1 % for the noise of a re-planned
scan). A trained roll policy is compared with the paper mode too.

    python benchmarks/roll.py [--policy runs/roll/policy.onnx] [--parts car_door,...]
        [--surfaces 4] [--n-points 2048]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from _common import machine

from inspectsdk import evaluate, parts, plan_passes
from inspectsdk.passes import centre_pass, default_passes
from inspectsdk.sensor import SensorSpec

SEED = 20_261_216  # the held-out surfaces' own seed
SHAPES = ("tilt", "twist", "saddle")
LENGTHS_M = (0.4, 1.2)


def planners(policy: str | None) -> list[tuple[str, str, bool | None]]:
    """(label, policy, roll) of each row."""
    rows = [
        ("straight", "straight", None),
        ("feedback", "feedback", False),
        ("feedback+roll", "feedback", True),
        ("paper", "default", False),
        ("default", "default", True),
    ]
    if policy:
        rows.append(("trained roll", policy, None))
    return rows


def score(part_plans: list[tuple[object, object]], sensor: SensorSpec) -> dict[str, float]:
    """Pooled distance / incidence / pitch-plane MAE, mean coverage, complete share."""
    d = i = o = 0.0
    n = complete = passes = 0
    coverage = []
    for k, (part, plan) in enumerate(part_plans):
        m = evaluate(part, plan, sensor, seed=k)
        d += float(np.abs(m.distance_errors_m.astype(np.float64)).sum())
        i += float(np.abs(m.incidence_rad.astype(np.float64)).sum())
        o += float(np.abs(m.orientation_errors_rad.astype(np.float64)).sum())
        n += m.n_points
        coverage.append(m.coverage)
        complete += sum(t.status == "complete" for t in plan)
        passes += len(plan)
    n = max(n, 1)
    return {
        "distance": d / n * 1e3,
        "incidence": float(np.degrees(i / n)),
        "orientation": float(np.degrees(o / n)),
        "coverage": float(np.mean(coverage)),
        "complete": complete / max(passes, 1),
    }


def line(label: str, row: str, s: dict[str, float], seconds: float) -> str:
    return (
        f"{label:<16}{row:<15}{s['distance']:9.3f}{s['incidence']:10.3f}{s['orientation']:9.3f}"
        f"{100 * s['coverage']:9.1f}%{100 * s['complete']:9.0f}%{seconds:7.0f}s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", help="a policy trained with the roll (.onnx), as a fifth row")
    ap.add_argument("--parts", default="training_piece,pen_holder,drone_body,car_door")
    ap.add_argument("--surfaces", type=int, default=4, help="held-out surfaces per shape")
    ap.add_argument("--n-points", type=int, default=2048)
    args = ap.parse_args()
    sensor = replace(SensorSpec(), n_points=args.n_points)
    print(f"machine: {machine()}")
    print(f"N = {sensor.n_points}, noise on; held-out surfaces: seed {SEED}, {args.surfaces} per")
    head = (
        f"{'surface':<16}{'planner':<15}{'dist MAE':>9}{'incidence':>10}{'ori MAE':>9}"
        f"{'coverage':>10}{'complete':>10}{'time':>8}"
    )
    print(head + "\n" + "-" * len(head))
    rng = np.random.default_rng(SEED)
    results: dict[tuple[str, str], dict[str, float]] = {}
    for shape in SHAPES:
        surfaces = [
            parts.random_surface(rng, LENGTHS_M[k % len(LENGTHS_M)], across=shape)
            for k in range(args.surfaces)
        ]
        for label, policy, roll in planners(args.policy):
            t0 = time.perf_counter()
            plans = [
                (s, plan_passes(s, [centre_pass(s)], sensor, policy=policy, roll=roll))
                for s in surfaces
            ]
            results[shape, label] = score(plans, sensor)
            print(line(shape, label, results[shape, label], time.perf_counter() - t0), flush=True)
    for name in args.parts.split(","):
        part = parts.get(name)
        passes = default_passes(part, sensor)
        for label, policy, roll in planners(args.policy):
            t0 = time.perf_counter()
            plan = plan_passes(part, passes, sensor, policy=policy, roll=roll)
            results[name, label] = score([(part, plan)], sensor)
            print(line(name, label, results[name, label], time.perf_counter() - t0), flush=True)
    print("units: distance mm, incidence and pitch-plane orientation degrees (MAE, pooled)")
    rolled = ["feedback+roll", "default"] + (["trained roll"] if args.policy else [])
    print("ratios to the two-DOF planner (distance / incidence; feedback's for feedback+roll,")
    print("else the paper mode's, the shipped policy without the roll):")
    for label in rolled:
        two = "feedback" if label == "feedback+roll" else "paper"
        tilt = results["tilt", label]
        base = results["tilt", two]
        rd, ri = tilt["distance"] / base["distance"], tilt["incidence"] / base["incidence"]
        met = "met" if rd <= 0.5 and ri <= 0.5 else "NOT met"
        text = [f"tilt {rd:.3f} / {ri:.3f} (target <= 0.5: {met})"]
        for shape in ("twist", "saddle"):
            r, b = results[shape, label], results[shape, two]
            text.append(
                f"{shape} {r['distance'] / b['distance']:.3f} / "
                f"{r['incidence'] / b['incidence']:.3f}"
            )
        worst = 0.0
        for name in args.parts.split(","):
            r, b = results[name, label], results[name, two]
            worst = max(worst, r["distance"] / b["distance"], r["incidence"] / b["incidence"])
        ok = "met" if worst <= 1.01 else "NOT met"
        text.append(f"built-in parts worst {worst:.3f} (target <= 1.01: {ok})")
        print(f"  {label:<14} " + "; ".join(text))


if __name__ == "__main__":
    main()
