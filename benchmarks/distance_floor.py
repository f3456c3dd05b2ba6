"""How low can distance and orientation MAE go on our parts? Bounds for any planner that
sets height and pitch along the pass.

Distance MAE is taken over every valid point of every profile, so a profile whose points lie
at different depths (the part curves across the laser line, or along it within the line's
footprint) costs error that no choice of height along the pass removes. For each profile of
a plan this script takes the best height shift c, the median of the profile's e_d =
z_s - W_d (the minimiser of mean |e_d - c|), and reports the MAE that remains:

    floor = mean over all valid points of |e_d - median of its profile's e_d|

It is a first-order bound: it keeps each profile's pitch and valid points as planned and
shifts their depths rigidly. A planner can only beat it by also changing pitch (which moves
the across-line spread very little on these parts, the line being across the pitch axis).
The same holds for orientation: a pitch change Δθ shifts every point's pitch-plane angle e_α
of a profile by Δθ, so mean |e_α - its profile's median| bounds orientation MAE.
The paper's RL figures are printed beside them.

    python benchmarks/distance_floor.py [--planner feedback] [--parts pen_holder ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import machine

import inspectsdk as isk

# the paper's RL (distance MAE mm, orientation MAE deg)
PAPER_RL = {"car_door": (2.234, 2.256), "pen_holder": (2.438, 0.707), "drone_body": (3.222, None)}


def floor(part, plan, sensor, block: int = 256) -> dict[str, float]:
    """MAE of the plan's full scan and its per-profile floors, distance in mm, angle in deg."""
    sums = np.zeros(5)
    n = 0
    for k, traj in enumerate(plan):
        for b in range(0, len(traj), block):
            Tb = traj.T_part_sensor[b : b + block]
            prof = isk.simulate_profiles(part, Tb, sensor, noise=True, seed=k)
            rows = prof.valid.any(axis=1)
            v = prof.valid[rows]
            e = np.where(v, prof.depth[rows] - sensor.working_distance_m, np.nan)
            n_s = np.einsum("bji,bkj->bki", Tb[rows, :3, :3], prof.normals[rows])
            a = np.where(v, np.arctan2(n_s[..., 1], -n_s[..., 2]), np.nan)
            sums += [
                np.nansum(np.abs(e)),
                np.nansum(np.abs(e - np.nanmedian(e, axis=1, keepdims=True))),
                np.nansum(np.abs(e - np.nanmean(e, axis=1, keepdims=True))),
                np.nansum(np.abs(a)),
                np.nansum(np.abs(a - np.nanmedian(a, axis=1, keepdims=True))),
            ]
            n += int(v.sum())
    d_mae, d_med, d_mean, a_mae, a_med = sums / n
    return {
        "distance_mae_mm": 1e3 * d_mae,
        "distance_floor_mm": 1e3 * d_med,
        "distance_floor_mean_mm": 1e3 * d_mean,
        "orientation_mae_deg": float(np.degrees(a_mae)),
        "orientation_floor_deg": float(np.degrees(a_med)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", default="feedback")
    ap.add_argument("--parts", nargs="*", default=["pen_holder", "drone_body", "car_door"])
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    print(f"machine: {machine()}")
    for name in args.parts:
        part = isk.parts.get(name)
        layouts = {name: isk.default_passes(part, sensor)}
        if name == "car_door":  # also the raster along X, the long side: slopes across it
            layouts["car_door X"] = isk.boustrophedon(part, sensor, direction=(1.0, 0.0, 0.0))
        for label, passes in layouts.items():
            report(label, part, passes, sensor, args.planner, PAPER_RL.get(name, (None, None)))


def report(label, part, passes, sensor, planner, paper) -> None:
    plan = isk.plan_passes(part, passes, sensor, planner, roll=False)  # the two-DOF floor
    f = floor(part, plan, sensor)
    print(
        f"{label:<15} {planner}: distance MAE {f['distance_mae_mm']:6.3f} mm, floor "
        f"{f['distance_floor_mm']:6.3f} mm (each profile's median at W_d; its mean: "
        f"{f['distance_floor_mean_mm']:6.3f})"
        + (f", paper RL {paper[0]:.3f} mm" if paper[0] else "")
        + f"; orientation MAE {f['orientation_mae_deg']:6.3f}°, floor "
        f"{f['orientation_floor_deg']:6.3f}°" + (f", paper RL {paper[1]:.3f}°" if paper[1] else "")
    )


if __name__ == "__main__":
    main()
