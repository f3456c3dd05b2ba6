"""Can a robot run a coverage plan? Per held-out shape: the coverage plan (``plan_coverage``,
then ``plan_passes`` with the roll and the way chosen per pass, as ``inspectsdk plan --passes
coverage`` plans it), the passes whose sensor housing comes within the collision check's
10 mm of the table (the plane the part stands on), and the placement search
(``find_placement``, what ``inspectsdk plan --robot`` uses when no pose is given) on the UR5
and the UR3e: whether a placement works (every pose reached, timed, collision-free), its
motion time and clearance, or the closest candidate's failure.

The shapes: the first two held-out shapes of each kind of ``benchmarks/surface_coverage.py``
(seeds [20261217, k]), which the layout's settings were not tuned on.

    python benchmarks/coverage_placement.py [--kinds box,bracket] [--shapes 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine
from surface_coverage import HELD_OUT_SEED, below_table

import inspectsdk as isk
from inspectsdk import parts
from inspectsdk.robot import load_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default=",".join(parts.CLOSED_SHAPES), help="shape kinds")
    ap.add_argument("--shapes", type=int, default=2, help="held-out shapes of each kind")
    ap.add_argument("--robots", default="ur5,ur3e")
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    robots = [(name, load_robot(name)) for name in args.robots.split(",") if name]
    print(f"# coverage plans on robots, {machine()}")
    works = {name: 0 for name, _ in robots}
    total = 0
    for kind in (k for k in args.kinds.split(",") if k):
        for k in range(args.shapes):
            part = parts.closed_shape(np.random.default_rng([HELD_OUT_SEED, k]), kind)
            passes = isk.plan_coverage(part, sensor)
            plan = isk.plan_passes(part, passes, sensor, roll="each", way="each")
            stopped = sum(t.status != "complete" for t in plan)
            low = below_table(part, plan, sensor)
            total += 1
            print(
                f"{kind} {k}: {len(plan)} passes, {stopped} stopped, "
                f"{low} with the housing within 10 mm of the table",
                flush=True,
            )
            for name, robot in robots:
                t0 = time.perf_counter()
                found = isk.find_placement(plan, robot, part, sensor)
                t = time.perf_counter() - t0
                best = found.best
                if best is not None:
                    works[name] += 1
                    print(f"  {name}: works ({t:.0f} s search): {best}", flush=True)
                else:
                    closest = found.ranked[0] if found.ranked else "no candidate"
                    print(
                        f"  {name}: no placement ({t:.0f} s search); closest: {closest}", flush=True
                    )
    for name, n in works.items():
        print(f"{name}: a placement works for {n} of {total} coverage plans")


if __name__ == "__main__":
    main()
