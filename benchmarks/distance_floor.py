"""How low can the distance MAE go on our parts? A bound for any height controller.

Distance MAE is taken over every valid point of every profile, so a profile whose points lie
at different depths (the part curves across the laser line, or along it within the line's
footprint) costs error that no choice of height along the pass removes. For each profile of
a plan this script takes the best height shift c, the median of the profile's e_d =
z_s - W_d (the minimiser of mean |e_d - c|), and reports the MAE that remains:

    floor = mean over all valid points of |e_d - median of its profile's e_d|

It is a first-order bound: it keeps each profile's pitch and valid points as planned and
shifts their depths rigidly. A planner can only beat it by also changing pitch (which moves
the across-line spread very little on these parts, the line being across the pitch axis).
The paper's RL figures are printed beside it.

    python benchmarks/distance_floor.py [--planner feedback] [--parts pen_holder ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import machine

import inspectsdk as isk

PAPER_RL_MAE = {"car_door": 2.234, "pen_holder": 2.438, "drone_body": 3.222}


def floor(part, plan, sensor, block: int = 256) -> tuple[float, float, float]:
    """(planned MAE, floor, mean within-profile spread) in mm over the plan's full scan."""
    total = np.zeros(3)
    n = 0
    for k, traj in enumerate(plan):
        for b in range(0, len(traj), block):
            prof = isk.simulate_profiles(
                part, traj.T_part_sensor[b : b + block], sensor, noise=True, seed=k
            )
            e = np.where(prof.valid, prof.depth - sensor.working_distance_m, np.nan)
            rows = prof.valid.any(axis=1)
            e = e[rows]
            med = np.nanmedian(e, axis=1, keepdims=True)
            mean = np.nanmean(e, axis=1, keepdims=True)
            total += [
                np.nansum(np.abs(e)),
                np.nansum(np.abs(e - med)),
                np.nansum(np.abs(e - mean)),
            ]
            n += int(prof.valid.sum())
    return tuple(1e3 * total / n)  # type: ignore[return-value]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", default="feedback")
    ap.add_argument("--parts", nargs="*", default=["pen_holder", "drone_body", "car_door"])
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    print(f"machine: {machine()}")
    for name in args.parts:
        part = isk.parts.get(name)
        plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor, args.planner)
        mae, fl, spread = floor(part, plan, sensor)
        paper = PAPER_RL_MAE.get(name)
        print(
            f"{name:<15} {args.planner}: distance MAE {mae:6.3f} mm; floor with each profile's "
            f"height shifted to its median {fl:6.3f} mm (to its mean {spread:6.3f} mm)"
            + (f"; paper RL {paper:.3f} mm" if paper else "")
        )


if __name__ == "__main__":
    main()
