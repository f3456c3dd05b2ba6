"""The paper's results table (docs/method.md §7) next to ours, on the built-in parts.

Every row is a full-resolution (N = 2048), noisy simulated scan of a plan, scored by
``inspectsdk.evaluate``. Planners: the straight baseline (fixed height and pitch, W_d above the
highest point under each pass), the feedback controller (proportional on D - W_d and α, on the
paper's state; its gains tuned on held-out surfaces), the same controller holding the
profile's median depth at W_d instead of its mean ("feedback+median",
``EnvConfig(depth_statistic="median")``), that controller also looking 5 mm ahead at the CAD
surface ("feedback+preview", the "preview" planner, ``control.PREVIEW_CONFIG``, its pitch
by ``control.lever_pitch``), the shipped "paper" RL policy (PPO, ONNX), a residual on the last,
in the paper's two-DOF task (height and pitch), and the shipped "default" RL policy, the same
run with the roll (docs/method.md §5). Each closed-loop plan's pitch is smoothed along its
pass, as ``plan_passes`` does by default (``pitch_smoothing``, σ = 1 profile); the "σ0" rows
are a policy's own pitch (and roll).
The car door is scanned with a boustrophedon raster along ``raster_direction`` (Y, its height:
18 passes; the paper does not say which way it rastered), the other parts with one centre pass
along X.

    python benchmarks/paper_tables.py [--parts car_door pen_holder ...] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

from _common import machine, ur3e_motion_s

import inspectsdk as isk
from inspectsdk.control import Controller
from inspectsdk.metrics import pitch_jitter_deg
from inspectsdk.scan import EnvConfig

# (distance MAE mm, distance median mm, orientation MAE deg, orientation median deg)
PAPER = {
    ("car_door", "rl"): (2.234, -0.080, 2.256, 0.636),
    ("car_door", "straight"): (37.862, 7.850, 13.028, 13.028),
    ("pen_holder", "rl"): (2.438, 2.835, 0.707, 0.373),
    ("pen_holder", "straight"): (6.574, 3.415, 11.460, 10.942),
    ("drone_body", "rl"): (3.222, 0.325, None, 7.269),
    ("drone_body", "straight"): (22.205, 17.426, None, 8.977),
}
# every closed-loop row with plan_passes' pitch smoothing (planner.PITCH_SMOOTHING) but the
# σ0 rows: a shipped policy's own pitch, unsmoothed
PLANNERS = [
    "straight",
    "feedback",
    "feedback+median",
    "feedback+preview",
    "paper",
    "paper σ0",
    "default",
    "default σ0",
]
MEDIAN = EnvConfig(depth_statistic="median")  # the state of feedback+median


def planner_args(planner: str, sensor: isk.SensorSpec) -> dict:
    """plan_passes' policy and config for a row of the table."""
    if planner == "feedback+median":
        return {"policy": Controller(sensor, MEDIAN), "config": MEDIAN, "roll": False}
    if planner.endswith(" σ0"):
        return {"policy": planner.split()[0], "pitch_smoothing": 0.0}
    if planner in ("feedback", "feedback+preview"):  # the paper's two-DOF task
        return {"policy": "preview" if planner == "feedback+preview" else planner, "roll": False}
    return {"policy": planner}


def fmt(x: float | None) -> str:
    return "—" if x is None else f"{x:8.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--parts", nargs="*", default=["car_door", "pen_holder", "drone_body", "training_piece"]
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    print(f"machine: {machine()}")
    print("N = 2048, noise on (Gaussian σ 10 µm + Perlin speckle), seed", args.seed)
    head = (
        f"{'part':<15}{'planner':<17}{'dist MAE':>9}{'dist med':>9}{'ori MAE':>9}"
        f"{'ori med':>9}{'coverage':>9}{'spacing':>9}{'jitter':>8}{'points':>12}{'time':>7}"
        f"{'inc MAE':>9}{'across':>9}"
    )
    print(head)
    print("-" * len(head))
    pen_plans = {}
    for name in args.parts:
        part = isk.parts.get(name)
        passes = isk.default_passes(part, sensor)
        for planner in PLANNERS:
            t0 = time.perf_counter()
            plan = isk.plan_passes(part, passes, sensor, **planner_args(planner, sensor))
            if name == "pen_holder":
                pen_plans[planner] = plan
            m = isk.evaluate(part, plan, sensor, seed=args.seed)
            dt = time.perf_counter() - t0
            print(
                f"{name:<15}{planner:<17}{fmt(m.distance_mae_mm):>9}"
                f"{fmt(m.distance_median_mm):>9}{fmt(m.orientation_mae_deg):>9}"
                f"{fmt(m.orientation_median_deg):>9}{100 * m.coverage:8.1f}%"
                f"{m.spacing_mean_mm:9.3f}{pitch_jitter_deg(plan):8.3f}{m.n_points:12,d}{dt:6.0f}s"
                f"{fmt(m.incidence_mae_deg):>9}{fmt(m.across_tilt_mae_deg):>9}"
            )
            ref = PAPER.get((name, planner))
            if ref:
                print(f"{'':<15}{'paper ' + planner:<17}" + "".join(f"{fmt(v):>9}" for v in ref))
        for planner in ("rl",):
            ref = PAPER.get((name, planner))
            if ref:
                print(f"{'':<15}{'paper RL':<17}" + "".join(f"{fmt(v):>9}" for v in ref))
    print(
        "units: distance mm, orientation degrees (signed median; ours: pitch-plane angle, "
        "docs/method.md §7); spacing mm on the surface; jitter: mean |Δ²θ| between profiles, deg;"
        " inc MAE: mean 3-D angle of normal and optical axis, across: its across-line part, deg"
    )
    if pen_plans:
        motion_cost(pen_plans)


def motion_cost(plans: dict[str, isk.Plan]) -> None:
    """What each plan of the pen holder's pass costs the robot: the UR3e's motion time
    (:func:`_common.ur3e_motion_s`)."""
    print("pen holder pass on the UR3e (pinocchio IK, toppra):")
    for planner, plan in plans.items():
        print(f"  {planner:<17} profiles {plan.n_profiles:5d}  motion {ur3e_motion_s(plan):6.2f} s")


if __name__ == "__main__":
    main()
