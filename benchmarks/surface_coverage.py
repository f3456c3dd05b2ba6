"""Surface coverage of today's default passes and of plan_coverage, on the built-in parts and
on held-out procedural closed shapes (box, cylinder, blob, cup, pocket, bracket;
``parts.closed_shape``).

The region is what the sensor can see within its limits from any candidate view
(``coverage_passes.candidate_views``: top, tilted 30/60/75° and level, 8 azimuths each,
turned to face the part's sides, ``part_heading_deg``): a
surface sample is in it where its normal is within the sensor's incidence limit of a view,
the laser's and the camera's lines of sight are clear and the housing has room. Both rows of
a part are scored on that same region (``surface_coverage(points, views)``):
``cov`` is its covered share. Also: passes, profiles, distance and incidence MAE of the
whole scan (default planner, full-resolution noisy scan, seed 0; the coverage passes with
the roll and the way chosen per pass, ``plan_passes(..., roll="each", way="each")``, as
``inspectsdk plan --passes coverage`` plans them), planning seconds (layout +
plan_passes), ``on shared``: the distance MAE of the cloud points (every 8th ray) that lie
within the coverage radius of the default scan's cloud, the error on the surface both
layouts scanned, ``merged`` and ``m. shared``: the same two of the merged clouds (where
passes overlap, the points measured nearest the standoff, ``Metrics.cloud_merged``), and
for the coverage plan what stays uncovered and why, and the merged cloud's coverage. The
``fill`` row is the coverage plan with 3 rounds of fill passes over what its scan left
uncovered (``coverage_fill.fill_plan``, as ``inspectsdk plan --passes coverage --fill 3``);
its planning seconds include the coverage plan's.

Target (issue 18): plan_coverage >= 95 % of the region, distance MAE no worse than the
default passes'.

The procedural shapes are drawn from their own seed; the layout's settings were tuned on
seeds 0-1 of each kind (``--tune``), never on the held-out ones. ``--primitives`` adds solids
of other kinds, which nothing was tuned on (:func:`primitives`: a torus, a cone, a capsule on
its side, a ring, spheres Ø 200 and 400 mm).

    python benchmarks/surface_coverage.py [--parts pen_holder,drone_body,car_door] [--shapes 3]
        [--kinds box,cylinder,...] [--tune] [--primitives] [--no-fill]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine

from inspectsdk import SensorSpec, evaluate, parts, plan_coverage, plan_passes
from inspectsdk.coverage import coverage_radius_m, surface_coverage
from inspectsdk.coverage_fill import fill_plan
from inspectsdk.coverage_passes import candidate_views, part_heading_deg
from inspectsdk.passes import default_passes

HELD_OUT_SEED = 20_261_217
FILL_ROUNDS = 3  # as `inspectsdk plan --passes coverage --fill 3`


def shared_mae_mm(m, default, merged: bool = False) -> float:
    """Distance MAE [mm] of the scan ``m``'s cloud points that lie within the coverage radius
    of a point of the ``default`` scan's cloud: the error on the surface both scanned
    (``merged``: of each merged cloud, ``Metrics.cloud_merged``)."""
    from scipy.spatial import cKDTree

    mine = m.cloud_merged if merged else slice(None)
    theirs = default.cloud_merged if merged else slice(None)
    p, e, q = m.cloud_points[mine], m.cloud_distance_errors_m[mine], default.cloud_points[theirs]
    if len(q) == 0 or len(p) == 0:
        return float("nan")
    r = coverage_radius_m(SensorSpec())
    dist, _ = cKDTree(q).query(p, distance_upper_bound=r, workers=-1)
    near = np.isfinite(dist)
    return float(1e3 * np.abs(e[near]).mean()) if near.any() else np.nan


def below_table(part, plan, sensor: SensorSpec, margin_m: float = 0.01) -> int:
    """Passes of ``plan`` whose sensor housing comes within ``margin_m`` (the collision
    check's margin) of the table, the plane of the part's lowest point: a robot program
    of such a plan fails its collision check."""
    floor = float(part.bounds[0, 2]) + margin_m
    corners = sensor.housing_corners
    return sum(
        bool(
            len(t)
            and (t.T_part_sensor[:, 2, :3] @ corners.T + t.T_part_sensor[:, 2, 3:] < floor).any()
        )
        for t in plan
    )


def row(name: str, part, sensor: SensorSpec, layout: str, default=None, laid=None):
    """The table's line for one part and layout ("default", "coverage", or "fill": the
    coverage plan ``laid`` = (passes, plan, planning seconds) with fill passes), its
    evaluation (``default``: the default layout's evaluation, for the error on the surface
    both scanned) and (passes, plan, planning seconds)."""
    t0 = time.perf_counter()
    each = layout != "default"  # as `inspectsdk plan --passes coverage` plans them
    kw = dict(roll="each" if each else None, way="each" if each else "given")
    if layout == "fill":
        _, plan, t_laid = laid
        plan = fill_plan(part, plan, sensor, rounds=FILL_ROUNDS, **kw)
        passes = [t.scan_pass for t in plan]
        t_plan = t_laid + time.perf_counter() - t0
    else:
        passes = plan_coverage(part, sensor) if each else default_passes(part, sensor)
        plan = plan_passes(part, passes, sensor, **kw)
        t_plan = time.perf_counter() - t0
    m = evaluate(part, plan, sensor, seed=0)
    views = candidate_views(turn_deg=part_heading_deg(part))
    trajectories = [(t.T_part_sensor, t.scan_pass) for t in plan]
    cov = surface_coverage(part, m.cloud_points, views, sensor, trajectories=trajectories)
    stopped = sum(t.status != "complete" for t in plan)
    base = m if default is None else default
    line = (
        f"{name:<18}{layout:<10}{len(passes):>7}{m.n_profiles:>9}{100 * cov.share:>8.1f}%"
        f"{1e4 * cov.region_m2:>10.1f}{m.distance_mae_mm:>10.3f}{m.incidence_mae_deg:>10.2f}"
        f"{stopped:>8}{below_table(part, plan, sensor):>6}{t_plan:>8.1f}s"
        f"{shared_mae_mm(m, base):>10.3f}{m.merged_distance_mae_mm:>8.3f}"
        f"{shared_mae_mm(m, base, merged=True):>10.3f}"
    )
    if each:
        why = [f"{r} {100 * a / cov.region_m2:.1f}%" for r, a in cov.uncovered_m2.items() if a > 0]
        line += "\n" + " " * 18 + "uncovered: " + ("; ".join(why) or "none")
        line += "\n" + " " * 18 + by_view(m, passes)
        merged = surface_coverage(
            part, m.cloud_points[m.cloud_merged], views, sensor, trajectories=trajectories
        )
        line += (
            "\n" + " " * 18 + f"merged cloud: {100 * m.cloud_merged.mean():.0f}% of the points, "
            f"coverage {100 * merged.share:.1f}%"
        )
    return line, m, (passes, plan, t_plan)


def by_view(m, passes) -> str:
    """The distance MAE of the cloud's points (every ``cloud_stride``-th ray) of the passes
    seen from straight above and of those from tilted or level views, and each share of
    the summed error: where the whole scan's error comes from."""
    top = np.array([float(-np.asarray(p.approach)[2]) > 0.999 for p in passes], dtype=bool)
    e = np.abs(m.cloud_distance_errors_m) * 1e3
    parts_ = []
    for name, mine in (("top", top), ("tilted", ~top)):
        sel = mine[m.cloud_pass]
        if sel.any():
            parts_.append(
                f"{name} {mine.sum()} passes {e[sel].mean():.3f} mm "
                f"({100 * e[sel].sum() / e.sum():.0f}%)"
            )
    return "distance MAE of the cloud by view: " + ("; ".join(parts_) or "no points")


def primitives() -> list[tuple[str, object]]:
    """Solids of kinds ``parts.closed_shape`` does not make, each resting on z = 0 centred on
    x = y = 0: a torus (Ø 210 mm, tube Ø 50 mm) lying flat, a cone (Ø 120 mm, 120 mm tall),
    a capsule (Ø 80 mm, 230 mm long) on its side, a ring (Ø 140 / 60 mm, 40 mm tall), and
    spheres of Ø 200 and 400 mm (their lower half overhangs the table)."""
    import trimesh

    from inspectsdk.part import from_arrays

    def on_table(m: trimesh.Trimesh, name: str):
        m.apply_translation([-m.bounds[:, 0].mean(), -m.bounds[:, 1].mean(), -m.bounds[0, 2]])
        return name, from_arrays(m.vertices, m.faces, name=name)

    capsule = trimesh.creation.capsule(0.15, 0.04)
    capsule.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    return [
        on_table(trimesh.creation.torus(0.08, 0.025), "torus"),
        on_table(trimesh.creation.cone(0.06, 0.12, sections=64), "cone"),
        on_table(capsule, "capsule"),
        on_table(trimesh.creation.annulus(0.03, 0.07, 0.04), "ring"),
        on_table(trimesh.creation.icosphere(4, 0.1), "sphere 200"),
        on_table(trimesh.creation.icosphere(4, 0.2), "sphere 400"),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="pen_holder,drone_body,car_door")
    ap.add_argument("--shapes", type=int, default=3, help="held-out shapes of each kind")
    ap.add_argument("--kinds", default=",".join(parts.CLOSED_SHAPES), help="shape kinds")
    ap.add_argument("--tune", action="store_true", help="the tuning shapes (seeds 0-1) instead")
    ap.add_argument("--primitives", action="store_true", help="a torus, a cone... too")
    ap.add_argument("--no-fill", action="store_true", help="no coverage plan with fill passes")
    args = ap.parse_args()
    sensor = SensorSpec()
    print(f"# coverage, {machine()}")
    print(
        f"{'part':<18}{'passes':<10}{'passes':>7}{'profiles':>9}{'cov':>9}{'cm²':>10}"
        f"{'dist MAE':>10}{'inc MAE':>10}{'stopped':>8}{'low':>6}{'plan':>9}{'on shared':>10}"
        f"{'merged':>8}{'m. shared':>10}"
    )
    shapes = []
    for kind in (k for k in args.kinds.split(",") if k):
        for k in range(2 if args.tune else args.shapes):
            rng = np.random.default_rng(k if args.tune else [HELD_OUT_SEED, k])
            shapes.append((f"{kind} {k}", parts.closed_shape(rng, kind)))
    builtin = [(n, parts.get(n)) for n in args.parts.split(",") if n]
    if args.primitives:
        builtin += primitives()
    for name, part in shapes + builtin:
        line, default, _ = row(name, part, sensor, "default")
        print(line, flush=True)
        line, _, laid = row(name, part, sensor, "coverage", default)
        print(line, flush=True)
        if not args.no_fill:
            print(row(name, part, sensor, "fill", default, laid)[0], flush=True)


if __name__ == "__main__":
    main()
