"""Planning time of the whole car-door raster (18 passes, ~40 000 profiles), and what the
observation's ray count and noise cost in accuracy.

Target (issue 3): <= 5 s on 2 cores with the default policy (median of repeats).

    python benchmarks/planning.py [--repeats 3] [--policy default]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from _common import machine, median_time

import inspectsdk as isk
from inspectsdk.scan import EnvConfig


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
        for noise in (False, True):
            accuracy_row(name, f"obs noise {'on ' if noise else 'off'}", args.policy, noise=noise)
    from inspectsdk.policy import load_policy

    base = getattr(load_policy(args.policy), "env_config", None) or EnvConfig()
    for name in ("pen_holder", "car_door"):
        for n in (32, 64, 256, 2048):
            cfg = replace(base, obs_points=n)  # the policy's own state, with n rays
            accuracy_row(name, f"obs rays {n:5d}", args.policy, config=cfg)


def accuracy_row(name: str, label: str, policy: str, **plan_args) -> None:
    """Plan the part's first 3 default passes with ``plan_args`` (timed once), then score
    the plan with a full-resolution noisy scan."""
    sensor = isk.SensorSpec()
    part = isk.parts.get(name)
    ps = isk.default_passes(part, sensor)[:3]

    def plan():
        return isk.plan_passes(part, ps, sensor, policy=policy, **plan_args)

    t = median_time(plan, 1, warmup=0)
    m = isk.evaluate(part, plan(), sensor, seed=0)
    print(
        f"  {name:<11} {len(ps)} pass(es)  {label}: plan {t:6.2f} s  distance MAE "
        f"{m.distance_mae_mm:6.3f} mm  orientation MAE {m.orientation_mae_deg:6.3f}°"
    )


if __name__ == "__main__":
    main()
