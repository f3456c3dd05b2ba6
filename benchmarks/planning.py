"""Planning time of the whole car-door raster (13 passes, ~39 000 profiles), and what the
observation's ray count and noise cost in accuracy.

Target (issue 3): <= 5 s on 2 cores with the default policy (median of repeats).

    python benchmarks/planning.py [--repeats 3] [--policy default]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from _common import machine, median_time

import inspectsdk as isk
from inspectsdk.env import EnvConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--policy", default="default")
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    door = isk.parts.car_door()
    passes = isk.boustrophedon(door, sensor)
    print(f"machine: {machine()}")
    for policy in (args.policy, "feedback", "straight"):
        plan = isk.plan_passes(door, passes, sensor, policy=policy)
        t = median_time(
            lambda p=policy: isk.plan_passes(door, passes, sensor, policy=p), args.repeats, warmup=0
        )
        print(
            f"car door raster, {len(passes)} passes, {plan.n_profiles} profiles, "
            f"policy={policy:<9}: {t:6.2f} s (median of {args.repeats})"
            + (
                "  target <= 5 s: " + ("met" if t <= 5 else "NOT met")
                if policy == args.policy
                else ""
            )
        )

    print("observation noise and rays vs accuracy (full-resolution noisy evaluation of each plan):")
    for name in ("pen_holder", "drone_body", "car_door"):
        part = isk.parts.get(name)
        ps = isk.default_passes(part, sensor)[:3]
        for noise in (False, True):
            t = median_time(
                lambda p=part, q=ps, z=noise: isk.plan_passes(
                    p, q, sensor, policy=args.policy, noise=z
                ),
                1,
                warmup=0,
            )
            plan = isk.plan_passes(part, ps, sensor, policy=args.policy, noise=noise)
            m = isk.evaluate(part, plan, sensor, seed=0)
            print(
                f"  {name:<11} {len(ps)} pass(es)  obs noise {'on ' if noise else 'off'}: "
                f"plan {t:6.2f} s  distance MAE {m.distance_mae_mm:6.3f} mm  orientation MAE "
                f"{m.orientation_mae_deg:6.3f}°"
            )
    for name in ("pen_holder", "car_door"):
        part = isk.parts.get(name)
        ps = isk.default_passes(part, sensor)[:3]
        for n in (32, 64, 256, 2048):
            cfg = replace(EnvConfig(), obs_points=n)
            t = median_time(
                lambda c=cfg, p=part, q=ps: isk.plan_passes(
                    p, q, sensor, policy=args.policy, config=c
                ),
                1,
                warmup=0,
            )
            plan = isk.plan_passes(part, ps, sensor, policy=args.policy, config=cfg)
            m = isk.evaluate(part, plan, sensor, seed=0)
            print(
                f"  {name:<11} {len(ps)} pass(es)  obs rays {n:5d}: plan {t:6.2f} s  "
                f"distance MAE {m.distance_mae_mm:6.3f} mm  orientation MAE "
                f"{m.orientation_mae_deg:6.3f}°"
            )


if __name__ == "__main__":
    main()
