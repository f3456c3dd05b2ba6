"""The two ray casters side by side: the shipped policy's plan of each built-in part, scored
by the full noisy evaluation (N = 2048, seed 0) with Embree (built in) and with PyBullet (the
plugin), the metrics of each and their differences, and each evaluation's time.

The casters differ by construction in small ways: Embree casts in float32, PyBullet in
float64; PyBullet reports the hit triangle's normal facing the ray (Embree the mesh's outward
normal) and no face index. Scores that differ by more than the noise are a bug in one of them.

    python benchmarks/backends.py [--parts pen_holder,drone_body]
"""

from __future__ import annotations

import argparse
import time

from _common import machine

import inspectsdk as isk

FIGURES = (
    ("distance_mae_mm", "distance MAE", "mm"),
    ("orientation_mae_deg", "orientation MAE", "°"),
    ("incidence_mae_deg", "incidence MAE", "°"),
    ("coverage", "strip coverage", ""),
    ("surface_coverage", "surface coverage", ""),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="training_piece,pen_holder,drone_body,car_door")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sensor = isk.SensorSpec()
    for name in args.parts.split(","):
        part = isk.parts.get(name)
        plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
        scores, seconds = {}, {}
        for backend in ("embree", "pybullet"):
            t0 = time.perf_counter()
            scores[backend] = isk.evaluate(part, plan, sensor, seed=0, backend=backend)
            seconds[backend] = time.perf_counter() - t0
        e, p = scores["embree"], scores["pybullet"]
        parts_ = []
        for attr, label, unit in FIGURES:
            a, b = getattr(e, attr), getattr(p, attr)
            if unit:
                parts_.append(f"{label} {a:.3f} / {b:.3f} {unit} ({b - a:+.4f})")
            else:
                parts_.append(f"{label} {a:.1%} / {b:.1%} ({100 * (b - a):+.2f} pt)")
        print(
            f"{name} ({plan.n_profiles} profiles), embree / pybullet: " + "; ".join(parts_)
            + f"; points {e.n_points:,} / {p.n_points:,} ({p.n_points / e.n_points - 1:+.3%}); "
            f"evaluation {seconds['embree']:.1f} / {seconds['pybullet']:.1f} s"
        )  # fmt: skip


if __name__ == "__main__":
    main()
