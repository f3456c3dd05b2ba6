"""Scan quality of a plan (docs/method.md §7): a full-resolution, noisy simulated scan, scored."""

from __future__ import annotations

import logging
import numbers
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ._jit import compiled
from .coverage import SurfaceCoverage, coverage_radius_m, select_faces, surface_coverage
from .merge import merge_passes
from .part import Part
from .passes import Pass, surface_heights
from .plan import Plan, SensorTrajectory
from .sensor import SensorSpec
from .simulate import RayCaster, simulate_profiles

log = logging.getLogger(__name__)

#: Poses simulated at once while scoring (bounds memory on large rasters).
_BLOCK_POSES = 512


@dataclass(frozen=True)
class Metrics:
    """Quality figures of a simulated scan; arrays keep the per-point data for plots.

    Errors are over all valid points of all passes. Distance error e_d = z_s - W_d;
    orientation error e_α = signed angle, in the sensor's pitch plane (y_s–z_s), from -z_s to
    the point's surface normal, positive when the normal leans towards +y_s (the scan
    direction).

    Attributes:
        distance_mae_mm, distance_median_mm: mean absolute and signed median e_d [mm].
        orientation_mae_deg, orientation_median_deg: mean absolute and signed median e_α [deg].
        incidence_mae_deg, incidence_median_deg: mean and median of each point's incidence,
            the full 3-D angle between its surface normal and the optical axis (-z_s) [deg]:
            what the pitch-plane e_α does not see, a surface tilted across the laser line.
        across_tilt_mae_deg, across_tilt_median_deg: the across-line component of the
            incidence: mean absolute and signed median of the angle, in the x_s–z_s plane,
            from -z_s to the normal, positive when the normal leans towards +x_s [deg].
        spacing_mean_mm, spacing_std_mm: profile spacing on the surface: advance of each
            profile's centroid along the pass since the previous profile [mm].
        spacing_within_50pct: share of spacings within ±50% of Δs_opt.
        coverage: strip coverage: share of the target strips' area (line width × pass length,
            where the part is) in which at least one valid point fell, on a ``cell_mm`` grid.
        surface_coverage: share of the target region's area that has a cloud point within
            :func:`~inspectsdk.coverage.coverage_radius_m` (``evaluate(region=)``; by
            default what the sensor can see from the passes' approach directions).
        density_per_mm2: valid points per mm² over the covered cells.
        n_points, n_profiles: valid points and profiles scored.
        distance_errors_m, orientation_errors_rad: (n_points,) float32 per-point errors.
        incidence_rad: (n_points,) float32 per-point incidence.
        cloud_stride: The cloud holds the valid points of every ``cloud_stride``-th ray of
            each profile (1: every valid point).
        cloud_points: (k, 3) float32 the cloud's points, part frame [m].
        cloud_normals: (k, 3) float32 their unit surface normals, part frame.
        cloud_pass: (k,) uint16 the pass of each point.
        cloud_profile: (k,) uint32 the profile of each point within its pass.
        cloud_distance_errors_m: (k,) float32 their distance errors [m].
        cloud_orientation_errors_rad: (k,) float32 their orientation errors [rad].
        cloud_merged: (k,) bool the points the passes' merged cloud keeps: where passes
            overlap, those measured nearest the standoff
            (:func:`~inspectsdk.merge.merge_passes`).
        merged_distance_mae_mm: mean absolute e_d of the merged cloud's points [mm].
        density_maps: per pass, (n_u, n_w) int counts of points per cell (NaN-free), with -1
            marking target cells that hold no part.
        coverage_map: the region's samples, which are covered, each face's covered share and
            the uncovered area by reason (:class:`~inspectsdk.coverage.SurfaceCoverage`).
    """

    distance_mae_mm: float
    distance_median_mm: float
    orientation_mae_deg: float
    orientation_median_deg: float
    incidence_mae_deg: float
    incidence_median_deg: float
    across_tilt_mae_deg: float
    across_tilt_median_deg: float
    spacing_mean_mm: float
    spacing_std_mm: float
    spacing_within_50pct: float
    coverage: float
    surface_coverage: float
    density_per_mm2: float
    n_points: int
    n_profiles: int
    cell_mm: float
    distance_errors_m: np.ndarray = field(repr=False)
    orientation_errors_rad: np.ndarray = field(repr=False)
    incidence_rad: np.ndarray = field(repr=False)
    cloud_stride: int
    cloud_points: np.ndarray = field(repr=False)
    cloud_normals: np.ndarray = field(repr=False)
    cloud_pass: np.ndarray = field(repr=False)
    cloud_profile: np.ndarray = field(repr=False)
    cloud_distance_errors_m: np.ndarray = field(repr=False)
    cloud_orientation_errors_rad: np.ndarray = field(repr=False)
    cloud_merged: np.ndarray = field(repr=False)
    merged_distance_mae_mm: float
    density_maps: tuple[np.ndarray, ...] = field(repr=False)
    coverage_map: SurfaceCoverage = field(repr=False)

    def summary(self) -> dict[str, float]:
        """The scalar figures, for tables and JSON."""
        keys = (
            "distance_mae_mm",
            "distance_median_mm",
            "orientation_mae_deg",
            "orientation_median_deg",
            "incidence_mae_deg",
            "incidence_median_deg",
            "across_tilt_mae_deg",
            "across_tilt_median_deg",
            "spacing_mean_mm",
            "spacing_std_mm",
            "spacing_within_50pct",
            "coverage",
            "surface_coverage",
            "merged_distance_mae_mm",
            "density_per_mm2",
            "n_points",
            "n_profiles",
        )
        return {k: getattr(self, k) for k in keys}


def pitch_jitter_deg(plan: Plan | Sequence[SensorTrajectory]) -> float:
    """Mean absolute second difference (Δ²θ) of the pitch between consecutive profiles,
    over every pass of ``plan`` [deg]: 0 for a pitch that is constant or turns at a steady
    rate. What a jittery pitch costs the robot (toppra slows down for it), which the scan
    metrics do not show; passes with fewer than three profiles add nothing."""
    d2 = [np.abs(np.diff(np.asarray(t.pitch_rad, np.float64), 2)) for t in plan if len(t) > 2]
    if not d2:
        return 0.0
    return float(np.degrees(np.concatenate(d2).mean()))


def _as_trajectories(
    plan: Plan | Sequence[np.ndarray] | Sequence[SensorTrajectory], passes: Sequence[Pass] | None
) -> list[tuple[np.ndarray, Pass]]:
    if isinstance(plan, Plan):
        return [(t.T_part_sensor, t.scan_pass) for t in plan]
    out = []
    for i, item in enumerate(plan):
        if isinstance(item, SensorTrajectory):
            out.append((item.T_part_sensor, item.scan_pass))
            continue
        T = np.asarray(item, dtype=np.float64)
        if passes is None:
            # the pass is the line the poses' standoff points travel
            raise ValueError(f"plan item {i} is a pose array: pass `passes` to score it")
        out.append((T, passes[i]))
    return out


def evaluate(
    part: Part,
    plan: Plan | Sequence[np.ndarray] | Sequence[SensorTrajectory],
    sensor: SensorSpec | None = None,
    seed: int = 0,
    *,
    passes: Sequence[Pass] | None = None,
    backend: str | RayCaster = "embree",
    noise: bool = True,
    cell_mm: float = 1.0,
    cloud_stride: int = 8,
    progress: bool = False,
    region: Sequence[int] | np.ndarray | None = None,
) -> Metrics:
    """Simulate the plan's full scan (all N rays, with noise) and score it.

    Args:
        part: The part.
        plan: A :class:`Plan`, or one (n, 4, 4) pose array per pass with ``passes``.
        sensor: The sensor; the plan's by default.
        seed: Noise seed.
        passes: The passes of a plan given as bare pose arrays.
        cell_mm: Grid cell of the coverage and density maps [mm].
        cloud_stride: Keep the valid points of every k-th ray of each profile in the cloud
            (``cloud_points`` and the arrays beside it; 1: every valid point).
        progress: Show a progress bar (tqdm) over the profiles.
        region: The faces whose coverage ``surface_coverage`` measures (ids or a boolean
            mask, :func:`~inspectsdk.coverage.select_faces`); None: what the sensor can see,
            within its incidence limit, from the passes' approach directions.

    Raises:
        RegionError: ``region`` is malformed or selects no face.
    """
    from tqdm import tqdm

    if isinstance(cloud_stride, bool) or not isinstance(cloud_stride, numbers.Integral):
        raise ValueError(f"cloud_stride must be an int >= 1, got {cloud_stride!r}")
    if cloud_stride < 1:
        raise ValueError(f"cloud_stride must be an int >= 1, got {cloud_stride!r}")
    cloud_stride = int(cloud_stride)
    if region is not None:
        select_faces(part, faces=region)  # a bad region fails before the scan
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if sensor is None:
        sensor = plan.sensor if isinstance(plan, Plan) else SensorSpec()
    items = _as_trajectories(plan, passes)
    cell = cell_mm * 1e-3
    e_d, e_a, e_i, e_x, maps, spacing = [], [], [], [], [], []
    cloud: dict[str, list[np.ndarray]] = {k: [] for k in ("p", "n", "pass", "profile", "d", "a")}
    covered = target = 0
    n_profiles = 0
    bar = tqdm(
        total=sum(len(T) for T, _ in items),
        unit="profile",
        desc="scan",
        disable=not progress,
        leave=False,
    )
    scans = _Scans(part, items, sensor, backend, noise, seed)
    for k, (T, scan_pass) in enumerate(items):
        d, a = scan_pass.direction, scan_pass.approach_unit
        x = np.cross(d, a)
        start = np.asarray(scan_pass.start)
        half = sensor.line_width_m / 2
        nu = max(1, int(np.ceil(scan_pass.length_m / cell)))
        nw = max(1, int(np.ceil(2 * half / cell)))
        counts = np.zeros(nu * nw, dtype=np.int64)
        centroid_u = np.full(len(T), np.nan)
        for b0, Tb, prof in scans.of(k):
            errors, sub = _score_block(
                prof, Tb, sensor, (d, x, start), (cell, nu, nw), cloud_stride, counts
            )
            centroid_u[b0 : b0 + len(Tb)] = errors["centroid_u"]
            e_d.append(errors["d"])
            e_a.append(errors["a"])
            e_i.append(errors["i"])
            e_x.append(errors["x"])
            for key in ("p", "n", "d", "a"):
                cloud[key].append(sub[key])
            cloud["profile"].append(sub["profile"] + np.uint32(b0))
            cloud["pass"].append(np.full(len(sub["profile"]), k, dtype=np.uint16))
            bar.update(len(Tb))
        n_profiles += len(T)
        cu = centroid_u[np.isfinite(centroid_u)]
        spacing.append(np.diff(cu))
        # target cells: cell centres with part below them
        gu, gw = np.meshgrid(
            (np.arange(nu) + 0.5) * cell, (np.arange(nw) + 0.5) * cell - half, indexing="ij"
        )
        centres = start + gu.reshape(-1, 1) * d + gw.reshape(-1, 1) * x
        on_part = np.isfinite(surface_heights(part, centres, a))
        target += int(on_part.sum())
        covered += int((on_part & (counts > 0)).sum())
        m = counts.reshape(nu, nw).copy()
        m[~on_part.reshape(nu, nw) & (m == 0)] = -1
        maps.append(m)
    scans.close()
    bar.close()
    cloud_points = _join(cloud["p"], np.float32, (3,))
    # points closer along the line than a quarter of the profile spacing add (almost) nothing
    along = sensor.line_width_m / sensor.n_points * cloud_stride
    thin = max(1, int(sensor.profile_spacing_m / along / 4))
    # the surface coverage on a thread of its own while the errors are joined and summed
    with ThreadPoolExecutor(1) as coverage_pool:
        cov_of_cloud = coverage_pool.submit(
            surface_coverage,
            part,
            cloud_points[::thin],
            [p.approach for _, p in items],
            sensor,
            region,
            coverage_radius_m(sensor, cloud_stride),
            items,
        )
        ed = np.concatenate(e_d) if e_d else np.zeros(0, np.float32)
        ea = np.concatenate(e_a) if e_a else np.zeros(0, np.float32)
        inc = _join(e_i, np.float32)
        ex = _join(e_x, np.float32)
        sp = np.concatenate(spacing) if spacing else np.zeros(0)
        opt = sensor.profile_spacing_m
        n_pts = len(ed)
        cov_cells = sum(int((m > 0).sum()) for m in maps)
        if n_pts == 0:
            log.warning("the scan has no valid point: every metric is NaN")
        deg = 180 / np.pi
        distance, orientation = _mae_median(ed, 1e3), _mae_median(ea, deg)
        incidence, across = _mae_median(inc, deg, absolute=False), _mae_median(ex, deg)
        cloud_pass = _join(cloud["pass"], np.uint16)
        cloud_d = ed if cloud_stride == 1 else _join(cloud["d"], np.float32)
        kept = merge_passes(cloud_points, cloud_d, cloud_pass)
        merged = _mae_median(cloud_d[kept], 1e3)[0]
        cov = cov_of_cloud.result()
    return Metrics(
        distance_mae_mm=distance[0],
        distance_median_mm=distance[1],
        orientation_mae_deg=orientation[0],
        orientation_median_deg=orientation[1],
        incidence_mae_deg=incidence[0],
        incidence_median_deg=incidence[1],
        across_tilt_mae_deg=across[0],
        across_tilt_median_deg=across[1],
        spacing_mean_mm=_stat(np.mean, sp, 1e3),
        spacing_std_mm=_stat(np.std, sp, 1e3),
        spacing_within_50pct=_stat(lambda s: np.mean(np.abs(s - opt) <= 0.5 * opt), sp, 1.0),
        coverage=covered / target if target else float("nan"),
        surface_coverage=cov.share,
        density_per_mm2=n_pts / (cov_cells * cell_mm**2) if cov_cells else 0.0,
        n_points=n_pts,
        n_profiles=n_profiles,
        cell_mm=cell_mm,
        distance_errors_m=ed,
        orientation_errors_rad=ea,
        incidence_rad=inc,
        cloud_stride=cloud_stride,
        cloud_points=cloud_points,
        cloud_normals=_join(cloud["n"], np.float32, (3,)),
        cloud_pass=cloud_pass,
        cloud_profile=_join(cloud["profile"], np.uint32),
        cloud_distance_errors_m=cloud_d,
        cloud_orientation_errors_rad=ea if cloud_stride == 1 else _join(cloud["a"], np.float32),
        cloud_merged=kept,
        merged_distance_mae_mm=merged,
        density_maps=tuple(maps),
        coverage_map=cov,
    )


def _stat(fn, arr: np.ndarray, scale: float) -> float:
    """``fn`` of ``arr`` in float64, scaled; NaN for an empty array."""
    return float(fn(arr.astype(np.float64))) * scale if len(arr) else float("nan")


def _mae_median(arr: np.ndarray, scale: float, absolute: bool = True) -> tuple[float, float]:
    """(mean of |arr| (of arr where not ``absolute``), median), scaled; summed in float64
    without a float64 copy of the (float32) errors; NaNs for an empty array."""
    if not len(arr):
        return float("nan"), float("nan")
    mean = float(np.mean(np.abs(arr) if absolute else arr, dtype=np.float64))
    return mean * scale, median(arr) * scale


def _score_block(prof, Tb, sensor: SensorSpec, frame, grid, cloud_stride: int, counts):
    """Score one block of profiles of a pass in one compiled loop over its points.

    ``frame``: the pass's (direction, across, start); ``grid``: its map's (cell [m], cells
    along, cells across). Adds each valid point to its map cell in ``counts``. Returns the
    valid points' errors ({"d", "a", "i", "x"}: float32 e_d [m], e_α, incidence and
    across-tilt [rad]; "centroid_u": each profile's mean coordinate along the pass [m]) and
    the cloud's points (the valid points of every ``cloud_stride``-th ray: {"p", "n", "d",
    "a", "profile"}, profile counted from the block's first).
    """
    d, x, start = frame
    cell, nu, nw = grid
    v = prof.valid
    n_valid, n_sub = int(v.sum()), int(v[:, ::cloud_stride].sum())
    e: dict[str, np.ndarray] = {k: np.empty(n_valid, np.float32) for k in ("d", "a", "i", "x")}
    e["centroid_u"] = np.empty(len(Tb))
    shared = cloud_stride == 1  # the cloud is every valid point: share the error arrays
    c: dict[str, np.ndarray] = {k: np.empty((n_sub, 3), np.float32) for k in ("p", "n")}
    if shared:
        c["d"], c["a"] = e["d"], e["a"]
    else:
        c["d"], c["a"] = np.empty(n_sub, np.float32), np.empty(n_sub, np.float32)
    c["profile"] = np.empty(n_sub, np.uint32)
    compiled(_block_loop)(
        prof.depth, prof.points, prof.normals, v, np.ascontiguousarray(Tb[:, :3, :3]),
        sensor.working_distance_m, np.asarray(d, np.float64), np.asarray(x, np.float64),
        float(np.dot(start, d)), float(np.dot(start, x)), cell, sensor.line_width_m / 2,
        nu, nw, cloud_stride, shared, counts, e["centroid_u"], e["d"], e["a"], e["i"],
        e["x"], c["p"], c["n"], c["d"], c["a"], c["profile"],
    )  # fmt: skip
    return e, c


def _block_loop(
    depth, points, normals, valid, R, wd, d, x, sd, sx, cell, half, nu, nw, stride, shared,
    counts, centroid, ed, ea, inc, ex, cp, cn, cd, ca, crow,
):  # fmt: skip
    """:func:`_score_block`'s loop (compiled: :func:`inspectsdk._jit.compiled`)."""
    B, N = valid.shape
    k = c = 0
    for b in range(B):
        su, cnt = 0.0, 0
        for i in range(N):
            if not valid[b, i]:
                continue
            n0, n1, n2 = normals[b, i, 0], normals[b, i, 1], normals[b, i, 2]
            # the normal in the sensor frame: R^T n
            s0 = n0 * R[b, 0, 0] + n1 * R[b, 1, 0] + n2 * R[b, 2, 0]
            s1 = n0 * R[b, 0, 1] + n1 * R[b, 1, 1] + n2 * R[b, 2, 1]
            s2 = n0 * R[b, 0, 2] + n1 * R[b, 1, 2] + n2 * R[b, 2, 2]
            e_d = np.float32(depth[b, i] - wd)
            e_a = np.float32(np.arctan2(s1, -s2))
            ed[k], ea[k] = e_d, e_a
            inc[k] = np.float32(np.arccos(min(max(-s2, -1.0), 1.0)))
            ex[k] = np.float32(np.arctan2(s0, -s2))
            k += 1
            p0, p1, p2 = points[b, i, 0], points[b, i, 1], points[b, i, 2]
            u = p0 * d[0] + p1 * d[1] + p2 * d[2] - sd
            w = p0 * x[0] + p1 * x[1] + p2 * x[2] - sx
            su += u
            cnt += 1
            iu, iw = np.floor(u / cell), np.floor((w + half) / cell)
            if iu >= 0 and iu < nu and iw >= 0 and iw < nw:
                counts[np.int64(iu) * nw + np.int64(iw)] += 1
            if i % stride == 0:
                cp[c, 0], cp[c, 1], cp[c, 2] = p0, p1, p2
                cn[c, 0], cn[c, 1], cn[c, 2] = n0, n1, n2
                if not shared:
                    cd[c], ca[c] = e_d, e_a
                crow[c] = b
                c += 1
        centroid[b] = su / cnt if cnt else np.nan


class _Scans:
    """The plan's profiles, block by block (:data:`_BLOCK_POSES` poses): each block simulated
    on a thread while the one before is scored (the scoring holds one core; the simulator's
    threads use what is left). Each block's noise seed is its own: the profiles do not
    depend on the order. ``of(k)``: (first pose, poses, profiles) of pass k's blocks, in
    order, the passes taken in turn."""

    def __init__(self, part, items, sensor, backend, noise: bool, seed: int):
        from concurrent.futures import ThreadPoolExecutor

        self._blocks = [
            (k, b0, T[b0 : b0 + _BLOCK_POSES])
            for k, (T, _) in enumerate(items)
            for b0 in range(0, len(T), _BLOCK_POSES)
        ]
        self._args = (part, sensor, backend, noise, seed)
        self._pool = ThreadPoolExecutor(1)
        self._next = 0
        self._ahead = self._submit(0)

    def _scan(self, i: int):
        part, sensor, backend, noise, seed = self._args
        k, b0, Tb = self._blocks[i]
        s = seed + 1_000_003 * k + b0
        return simulate_profiles(part, Tb, sensor, backend=backend, noise=noise, seed=s)

    def _submit(self, i: int):
        return self._pool.submit(self._scan, i) if i < len(self._blocks) else None

    def of(self, k: int):
        while self._next < len(self._blocks) and self._blocks[self._next][0] == k:
            _, b0, Tb = self._blocks[self._next]
            prof = self._ahead.result()
            self._next += 1
            self._ahead = self._submit(self._next)
            yield b0, Tb, prof

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def median(arr: np.ndarray) -> float:
    """np.median of a float array, as of its float64 copy (the middle value, or the mean of
    the middle two in float64), from a partition of the array itself; NaN where it holds
    NaN."""
    n = len(arr)
    if n == 0 or np.isnan(arr).any():
        return float("nan")
    k = n // 2
    if n % 2:
        return float(np.partition(arr, k)[k])
    part = np.partition(arr, (k - 1, k))
    return (float(part[k - 1]) + float(part[k])) / 2


def _join(parts: list[np.ndarray], dtype: type, shape: tuple[int, ...] = ()) -> np.ndarray:
    """The blocks concatenated, or an empty (0, *shape) array of ``dtype``."""
    return np.concatenate(parts) if parts else np.zeros((0, *shape), dtype)
