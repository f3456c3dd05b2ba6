"""Can a robot run a coverage plan? Per held-out shape: the coverage plan (``plan_coverage``,
then ``plan_passes`` with the roll and the way chosen per pass, as ``inspectsdk plan --passes
coverage`` plans it), the passes whose sensor housing comes within the collision check's
10 mm of the table (the plane the part stands on), and the placement search
(``find_placement``, what ``inspectsdk plan --robot`` uses when no pose is given) on the UR5
and the UR3e: whether a placement works (every pose reached, timed, collision-free), its
motion time and clearance, or the closest candidate's failure.

The shapes: the first two held-out shapes of each kind of ``benchmarks/surface_coverage.py``
(seeds [20261217, k]), which the layout's settings were not tuned on, and the built-in parts
of ``--parts``.

With ``--setups [N]``, where no placement works for a whole plan, the plan is split in
setups (the part moved between them): in up to N (default 2) as ``inspectsdk plan --setups
N`` splits it (``split_setups``: the passes that the closest placement's IK reaches in full
and the rest, else the passes either side along the part's longer side, a side that fails
split again); in two by the sign of each pass's approach along the part's X; along its Y (a
pass that leans neither way, a top pass, goes with +). Each setup gets its own search, the
splits in that order until one works: the setups work where each finds a placement.

    python benchmarks/coverage_placement.py [--kinds box,bracket] [--shapes 2]
        [--parts pen_holder] [--robots ur5,ur3e] [--setups [N]]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine
from surface_coverage import HELD_OUT_SEED, below_table

import inspectsdk as isk
from inspectsdk import parts
from inspectsdk.placement import PlacementError, split_setups
from inspectsdk.plan import Plan
from inspectsdk.robot import load_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default=",".join(parts.CLOSED_SHAPES), help="shape kinds")
    ap.add_argument("--shapes", type=int, default=2, help="held-out shapes of each kind")
    ap.add_argument("--robots", default="ur5,ur3e")
    ap.add_argument("--parts", default="", help="built-in parts too, comma-separated")
    ap.add_argument(
        "--setups",
        type=int,
        nargs="?",
        const=2,
        default=0,
        help="where one placement fails, split in up to this many setups (default 2)",
    )
    args = ap.parse_args()
    sensor = isk.SensorSpec()
    robots = [(name, load_robot(name)) for name in args.robots.split(",") if name]
    print(f"# coverage plans on robots, {machine()}")
    works = {name: 0 for name, _ in robots}
    two = {name: 0 for name, _ in robots}
    total = 0
    shapes = [
        (f"{kind} {k}", parts.closed_shape(np.random.default_rng([HELD_OUT_SEED, k]), kind))
        for kind in (k for k in args.kinds.split(",") if k)
        for k in range(args.shapes)
    ] + [(name, parts.get(name)) for name in args.parts.split(",") if name]
    for label, part in shapes:
        passes = isk.plan_coverage(part, sensor)
        plan = isk.plan_passes(part, passes, sensor, roll="each", way="each")
        stopped = sum(t.status != "complete" for t in plan)
        low = below_table(part, plan, sensor)
        total += 1
        print(
            f"{label}: {len(plan)} passes, {stopped} stopped, "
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
                print(f"  {name}: no placement ({t:.0f} s search); closest: {closest}", flush=True)
                if args.setups:
                    two[name] += two_setups(
                        args.setups,
                        plan,
                        robot,
                        part,
                        sensor,
                        found.ranked[0] if found.ranked else None,
                    )
    for name, n in works.items():
        print(f"{name}: a placement works for {n} of {total} coverage plans")
        if args.setups:
            print(
                f"{name}: up to {args.setups} setups work for {two[name]} of the {total - n} others"
            )


def two_setups(most, plan, robot, part, sensor, closest) -> bool:
    """Whether a split of ``plan`` in setups finds a placement for each; prints each
    setup's search. The splits, in turn: ``split_setups`` in up to ``most`` setups (S1, S2,
    …, as ``inspectsdk plan --setups N`` splits, from the ``closest`` placement); in two by
    the sign of the passes' approach along the part's X, then its Y (X+ / X-, Y+ / Y-)."""
    a = np.array([t.scan_pass.approach_unit for t in plan])
    if closest is not None:
        t0 = time.perf_counter()
        try:
            halves = split_setups(plan, robot, part, sensor, closest, most=most)
        except PlacementError as e:
            print(f"    setup S: {e}", flush=True)
        else:
            t = time.perf_counter() - t0
            for k, h in enumerate(halves):
                print(f"    setup S{k + 1} ({len(h.passes)} passes, {t:.0f} s split and "
                      f"search): {_found(h.placements)}", flush=True)  # fmt: skip
            if all(h.best is not None for h in halves):
                return True
    for k, axis in enumerate("XY"):
        ok = True
        for sign, half in zip("+-", (a[:, k] >= 0, a[:, k] < 0), strict=True):
            sub = Plan(tuple(t for t, keep in zip(plan, half, strict=True) if keep),
                       plan.sensor, plan.planner)  # fmt: skip
            if len(sub) == 0:
                ok = False
                print(f"    setup {axis}{sign}: no passes", flush=True)
                continue
            t0 = time.perf_counter()
            found = isk.find_placement(sub, robot, part, sensor)
            t = time.perf_counter() - t0
            print(f"    setup {axis}{sign} ({len(sub)} passes, {t:.0f} s search): "
                  f"{_found(found)}", flush=True)  # fmt: skip
            ok &= found.best is not None
        if ok:
            return True
    return False


def _found(found) -> str:
    """A search's working placement, or its closest candidate."""
    if found.best is not None:
        return str(found.best)
    return f"none; closest: {found.ranked[0] if found.ranked else 'no candidate'}"


if __name__ == "__main__":
    main()
