"""What the passes' merged cloud costs (``merge_passes``, ``Metrics.cloud_merged``): on a
part's default plan evaluated at a cloud stride (1: every valid point, as ``inspectsdk plan``
scores and writes it), the merge's seconds, median of 3 after a warm-up, beside the whole
evaluation's (which runs it once), and the points kept.

    python benchmarks/merge.py [--part car_door] [--stride 1]
"""

from __future__ import annotations

import argparse
import time

from _common import machine, median_time

from inspectsdk import SensorSpec, evaluate, merge_passes, parts, plan_passes
from inspectsdk.passes import default_passes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="car_door")
    ap.add_argument("--stride", type=int, default=1, help="the cloud's stride (evaluate)")
    args = ap.parse_args()
    part, sensor = parts.get(args.part), SensorSpec()
    plan = plan_passes(part, default_passes(part, sensor), sensor)
    t0 = time.perf_counter()
    m = evaluate(part, plan, sensor, cloud_stride=args.stride)
    t_eval = time.perf_counter() - t0

    def merge():
        return merge_passes(m.cloud_points, m.cloud_distance_errors_m, m.cloud_pass)

    t = median_time(merge, repeats=3)
    print(f"# merge, {machine()}")
    print(
        f"{args.part}, {len(plan)} passes, stride {args.stride}: {len(m.cloud_points):,} points; "
        f"merge {t:.1f} s (median of 3), the evaluation with it {t_eval:.1f} s "
        f"({100 * t / t_eval:.0f}%); kept {100 * m.cloud_merged.mean():.1f}%"
    )


if __name__ == "__main__":
    main()
