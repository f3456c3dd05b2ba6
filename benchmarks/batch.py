"""``inspectsdk batch``: 8 parts one after another (``--no-ray``: a ``plan`` process each) against
the same 8 as Ray tasks on a local Ray with 2 CPUs, in the same run; and Ray's overhead per task
(8 parts that fail at once, a broken mesh each: Ray's time less the other's, per task).

The parts: the pen holder, the drone body, and 6 procedural closed shapes
(``parts.closed_shape``, the first of each kind) written as STL; each planned with
``--robot none --no-report --no-compare`` (plan, score). Target (issue 21): ratio >= 1.6.

    python benchmarks/batch.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine

from inspectsdk import parts
from inspectsdk.batch import run_batch

PLAN = ["--robot", "none", "--no-report", "--no-compare"]


def part_files(folder: Path) -> list[str]:
    out = ["pen_holder", "drone_body"]
    for kind in parts.CLOSED_SHAPES[: 8 - len(out)]:
        p = parts.closed_shape(np.random.default_rng([7, 0]), kind)
        path = folder / f"{kind}_0.stl"
        p.export(path)  # metres in the file: planned with --units m
        out.append(str(path))
    return out


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    print(f"# batch, {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        specs = part_files(folder)
        plan = [*PLAN, "--units", "m"]
        one, ray, busy = [], [], []
        for k in range(args.repeats):
            cpu0 = _children_cpu_s()
            t0 = time.perf_counter()
            run_batch(specs, folder / f"one{k}", plan, use_ray=False)
            one.append(time.perf_counter() - t0)
            busy.append((_children_cpu_s() - cpu0) / one[-1])
            t0 = time.perf_counter()
            results = run_batch(specs, folder / f"ray{k}", plan, use_ray=True, workers=2)
            ray.append(time.perf_counter() - t0)
            done = sum(r.exit_code == 0 for r in results)
            partial = sum(r.exit_code == 3 for r in results)
            print(
                f"run {k}: one process {one[-1]:.1f} s, Ray {ray[-1]:.1f} s "
                f"({done} of {len(specs)} done, {partial} incomplete)"
            )
        t1, t2 = statistics.median(one), statistics.median(ray)
        print(
            f"{len(specs)} parts: one process {t1:.1f} s, local Ray (2 CPUs) {t2:.1f} s: "
            f"ratio {t1 / t2:.2f}"
        )
        b = statistics.median(busy)
        print(
            f"one process: its plans kept {b:.2f} cores busy on average (CPU time / wall); "
            f"{os.cpu_count()} cores allow at most {(os.cpu_count() or 1) / b:.2f}x before Ray's "
            "own costs"
        )
        broken = folder / "broken.stl"
        broken.write_text("solid nothing\nendsolid\n")
        bad = [str(broken)] * 8
        t0 = time.perf_counter()
        run_batch(bad, folder / "bad1", PLAN, use_ray=False)
        t_one = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_batch(bad, folder / "bad2", PLAN, use_ray=True, workers=2)
        t_ray = time.perf_counter() - t0
        print(
            f"overhead: 8 instant failures, one process {t_one:.2f} s, Ray {t_ray:.2f} s "
            f"(start and stop included): {(t_ray - t_one) / 8:.2f} s per task"
        )


if __name__ == "__main__":
    main()
