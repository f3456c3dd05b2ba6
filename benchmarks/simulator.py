"""Profile simulation throughput, N = 2048, camera occlusion included.

Prints profiles per second for each backend (median of repeats) and the ratio of our Embree
profile throughput to a bare trimesh + Embree query of the same primary rays (run in the same
process). Targets (issue 2): >= 1500 profiles/s on 2 cores, and >= 0.5 of the bare query.

Also the noisy throughput with the speckle's Perlin kernel in numpy (as where numba is
missing) against the compiled kernel, and with ``--door-evaluation`` the car door's full
evaluation (its 18-pass raster, straight planner) with each. With ``--baseline DIR`` (a
checkout of an earlier release: ``git worktree add DIR REV``) the same evaluation in that
release too, in a process of its own, taken in turns with this one's (medians of
``--door-repeats``): the speed-up of the release against it on the same machine.

    python benchmarks/simulator.py [--poses 1024] [--repeats 5] [--door-evaluation]
        [--baseline DIR] [--door-repeats 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np
from _common import machine, median_time

import inspectsdk as isk
from inspectsdk import _plugins

#: The door's noisy evaluation, timed in whichever inspectsdk the path gives.
_DOOR = """
import time, inspectsdk as isk
door, sensor = isk.parts.car_door(), isk.SensorSpec()
full = isk.plan_passes(door, isk.default_passes(door, sensor), sensor, policy="straight")
isk.evaluate(door, full[:1], sensor)  # warm: compiled kernels loaded
t0 = time.perf_counter()
m = isk.evaluate(door, full, sensor)
dt = time.perf_counter() - t0
print(dt, full.n_profiles, m.distance_mae_mm, getattr(m, "surface_coverage", "nan"), isk.__file__)
"""


def door_against(baseline: str, repeats: int) -> None:
    """The door's evaluation in the release at ``baseline`` and in this one, each in a
    process of its own, in turns; prints both medians, the ratio and that the figures
    agree."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(isk.__file__)))
    rev = subprocess.run(
        ["git", "-C", baseline, "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    runs: dict[str, list[list[str]]] = {"baseline": [], "this": []}
    for _ in range(repeats):
        for key, path in (("baseline", baseline), ("this", here)):
            # run in the checkout: its package first on the path (the editable one after it)
            path = os.path.abspath(path)
            env = dict(os.environ, PYTHONPATH=path)
            cmd = [sys.executable, "-c", _DOOR]
            out = subprocess.run(cmd, env=env, cwd=path, capture_output=True, text=True)
            if out.returncode:
                raise SystemExit(f"the door's evaluation in {path} failed:\n{out.stderr}")
            runs[key].append(out.stdout.split())
            if runs[key][-1][-1] != os.path.join(path, "inspectsdk", "__init__.py"):
                raise SystemExit(f"{path}: the evaluation imported {runs[key][-1][-1]}")
    t = {k: float(np.median([float(r[0]) for r in v])) for k, v in runs.items()}
    n, rev = runs["this"][0][1], rev or baseline
    label = f"door evaluation ({n} profiles, noise on)"
    print(f"{label}, release {rev}: {t['baseline']:.1f} s (median of {repeats})")
    print(f"{label}, this release: {t['this']:.1f} s (median of {repeats})")
    print(f"door evaluation: this release {t['baseline'] / t['this']:.2f}x faster than {rev}")
    for key, r in runs.items():
        d, c = float(r[0][2]), float(r[0][3])
        print(f"  {key}: distance MAE {d:.4f} mm, surface coverage {c:.4f}")


def pybullet_inputs(part, T, sensor, repeats: int) -> None:
    """The same rays into ``rayTestBatch`` as numpy rows (the plugin's way) and as Python
    lists (``.tolist()``, its way before), same process, same results checked."""
    from inspectsdk.simulate import get_raycaster

    caster = get_raycaster(part, "pybullet")
    pb, client = caster._pb, caster._client
    prof = isk.simulate_profiles(part, T, sensor)  # the primary rays' hits, for their ends
    o = np.repeat(T[:, :3, 3], sensor.n_points, axis=0) - caster._offset
    e = np.where(prof.valid.reshape(-1, 1), prof.points.reshape(-1, 3), o) - caster._offset
    o, e = o[:16383], e[:16383] + 0.01 * (e[:16383] - o[:16383])  # one call, just past
    ways = {"numpy rows": (lambda: (o, e)), "lists": (lambda: (o.tolist(), e.tolist()))}
    times, results = {}, {}
    for name, args in ways.items():
        times[name] = median_time(
            lambda a=args, name=name: results.__setitem__(
                name, pb.rayTestBatch(*a(), numThreads=0, physicsClientId=client)
            ),
            repeats,
        )
    assert results["numpy rows"] == results["lists"]
    n = len(o)
    print(
        f"pybullet rayTestBatch of {n} rays: numpy rows {n / times['numpy rows']:,.0f} rays/s, "
        f"lists {n / times['lists']:,.0f} rays/s (x{times['lists'] / times['numpy rows']:.2f}; "
        f"median of {repeats}, same results)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument(
        "--door-evaluation", action="store_true", help="time the door's full evaluation too"
    )
    ap.add_argument("--baseline", help="a checkout of an earlier release to time the door in")
    ap.add_argument("--door-repeats", type=int, default=2)
    args = ap.parse_args()

    sensor = isk.SensorSpec()
    door = isk.parts.car_door()
    plan = isk.plan_passes(door, isk.boustrophedon(door, sensor)[6:7], sensor)
    T = plan[0].T_part_sensor[: args.poses]
    n = len(T)
    print(f"machine: {machine()}")
    print(f"part: car_door ({len(door.faces):,} faces), {n} poses of a straight pass, N = 2048")

    # the bare query: trimesh's own Embree call on the same primary rays, first hits + points
    R, o = T[:, :3, :3], T[:, :3, 3]
    d = (sensor.ray_directions_sensor @ R.transpose(0, 2, 1)).reshape(-1, 3)
    origins = np.repeat(o, sensor.n_points, axis=0)
    bare = median_time(
        lambda: door.ray.intersects_id(origins, d, multiple_hits=False, return_locations=True),
        args.repeats,
    )
    print(
        f"bare trimesh+embree first-hit query:       {n / bare:8.0f} profiles/s "
        f"(median of {args.repeats})"
    )

    prof = isk.simulate_profiles(door, T, sensor)
    print(f"valid points per profile: {prof.valid.sum(axis=1).mean():.0f} of 2048")
    ours = {}
    for threads, noise in [(1, False), (None, False), (None, True)]:
        t = median_time(
            lambda threads=threads, noise=noise: isk.simulate_profiles(
                door, T, sensor, noise=noise, threads=threads
            ),
            args.repeats,
        )
        label = f"embree, threads={threads or 'all'}, noise={'on' if noise else 'off'}"
        ours[(threads, noise)] = n / t
        print(f"{label:<42} {n / t:8.0f} profiles/s (median of {args.repeats})")
    # the speckle's Perlin kernel in numpy (numba missing) against the compiled one, same run
    from inspectsdk.simulate import noise as noise_module

    compiled = noise_module._compiled
    noise_module._compiled = lambda: None  # the numpy kernel
    try:
        t = median_time(lambda: isk.simulate_profiles(door, T, sensor, noise=True), args.repeats)
    finally:
        noise_module._compiled = compiled
    label = "embree, threads=all, noise=on, numpy"
    print(f"{label:<42} {n / t:8.0f} profiles/s (median of {args.repeats})")
    print(f"noise on: compiled speckle / numpy speckle: {ours[(None, True)] * t / n:.2f}")
    best = ours[(None, False)]
    print(
        f"ratio embree profiles / bare query (occlusion included, noise off): {best * bare / n:.2f}"
    )
    print(
        f"ratio embree profiles (1 thread) / bare query (1 thread): "
        f"{ours[(1, False)] * bare / n:.2f}"
    )
    print(
        f"target >= 1500 profiles/s: {'met' if best >= 1500 else 'NOT met'}; "
        f"target ratio >= 0.5: {'met' if best * bare / n >= 0.5 else 'NOT met'}"
    )

    if args.baseline:
        door_against(args.baseline, args.door_repeats)

    if args.door_evaluation:
        full = isk.plan_passes(door, isk.default_passes(door, sensor), sensor, policy="straight")
        for label, kernel in (("numpy", lambda: None), ("compiled", compiled)):
            noise_module._compiled = kernel
            t0 = time.perf_counter()
            isk.evaluate(door, full, sensor)
            print(f"door evaluation ({full.n_profiles} profiles, noise on), {label} speckle: "
                  f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        noise_module._compiled = compiled

    if "pybullet" in _plugins.available("inspectsdk.simulators"):
        m = min(n, 128)
        t = median_time(
            lambda: isk.simulate_profiles(door, T[:m], sensor, backend="pybullet"),
            max(1, args.repeats // 2),
        )
        print(
            f"{'pybullet rayTestBatch, noise=off':<42} {m / t:8.0f} profiles/s "
            f"(median of {max(1, args.repeats // 2)}, {m} poses)"
        )
        pybullet_inputs(door, T[:8], sensor, max(1, args.repeats // 2))
    else:
        print("pybullet: plugin not installed (pip install plugins/inspectsdk-pybullet)")


if __name__ == "__main__":
    main()
