"""What smoothing the planned pitch along each pass buys and costs.

A closed-loop planner's pitch zig-zags about the path it follows (each step answers one
profile's view of the surface), and the robot pays for every zig-zag: toppra is held by the
joints' accelerations. ``plan_passes(pitch_smoothing=σ)`` smooths each pass's pitch with a
Gaussian over σ profiles once it is planned (``planner.smooth_pitch``). For each closed-loop
planner and σ this prints the scan metrics on the held-out procedural surfaces (the
selection set of ``inspectsdk train``, 256 rays, points pooled; where σ is chosen: the
smallest worse-of-the-two ratio of distance and orientation MAE to σ = 0, over the planners),
on the three single-pass parts (full N, noise, seed 0), the pitch jitter (mean |Δ²θ| between
profiles) and the UR3e's motion time for the pen holder's pass.

    python benchmarks/smoothing.py [--sigmas 0 0.5 1 2 4]
"""

from __future__ import annotations

import argparse

from _common import machine, ur3e_motion_s

import inspectsdk as isk
from inspectsdk.metrics import pitch_jitter_deg
from inspectsdk.planner import PITCH_SMOOTHING
from inspectsdk.policy import load_policy
from inspectsdk.rl.selection import SELECTION_RAYS, validation_metrics, validation_surfaces

PLANNERS = ("feedback", "preview", "default")
PARTS = ("pen_holder", "drone_body", "training_piece")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigmas", type=float, nargs="*", default=[0.0, 0.5, 1.0, 2.0, 4.0])
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    surfaces = validation_surfaces()
    parts = {name: isk.parts.get(name) for name in PARTS}
    print(f"machine: {machine()}")
    print(
        "held-out: distance MAE mm / orientation MAE deg / jitter deg / coverage %; "
        "parts: distance / orientation / coverage; UR3e: the pen holder's pass"
    )
    worst: dict[float, float] = {}
    for planner in PLANNERS:
        policy = load_policy(planner, sensor)
        cfg = policy.env_config
        base = None
        for sigma in args.sigmas:
            v = validation_metrics(
                policy, surfaces, sensor, cfg, n_points=SELECTION_RAYS, pitch_smoothing=sigma
            )
            base = base or v
            ratio = max(
                v["distance_mae_mm"] / base["distance_mae_mm"],
                v["orientation_mae_deg"] / base["orientation_mae_deg"],
            )
            worst[sigma] = max(worst.get(sigma, 0.0), ratio)
            row = [
                f"  {planner:<9} σ {sigma:3.1f}: held-out {v['distance_mae_mm']:.3f} / "
                f"{v['orientation_mae_deg']:.3f} / {v['pitch_jitter_deg']:.3f} / "
                f"{v['coverage']:.1%}  ratio {ratio:.3f}"
            ]
            for name, part in parts.items():
                plan = isk.plan_passes(
                    part,
                    isk.default_passes(part, sensor),
                    sensor,
                    policy,
                    pitch_smoothing=sigma,
                    roll=False,  # the paper's task, as the held-out scores
                )
                m = isk.evaluate(part, plan, sensor, seed=0)
                row.append(
                    f"{name} {m.distance_mae_mm:.3f} / {m.orientation_mae_deg:.3f} / "
                    f"{m.coverage:.1%}"
                )
                if name == "pen_holder":
                    row.append(
                        f"jitter {pitch_jitter_deg(plan):.3f}  UR3e {ur3e_motion_s(plan):5.2f} s"
                    )
            print("  ".join(row), flush=True)
    pick = min(worst, key=lambda s: (worst[s], s))
    print(
        "worst ratio to σ 0 over the planners: "
        + ", ".join(f"σ {s:.1f} {r:.3f}" for s, r in worst.items())
        + f"; smallest at σ {pick:.1f} (plan_passes' default: {PITCH_SMOOTHING:.1f})"
    )


if __name__ == "__main__":
    main()
