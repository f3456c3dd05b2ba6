"""Surface coverage: which part of a part's surface a scan reached, and why the rest was missed.

The surface is sampled evenly (:func:`sample_surface`); a sample is *covered* when a scan point
lies within a radius set by the sensor's point spacing (:func:`coverage_radius_m`). The target
region is a set of the part's faces (:func:`select_faces`); by default, what the sensor can see
from the approach directions in play: samples whose normal is within the sensor's incidence
limit of some approach and whose line of sight along it is clear (:func:`view_cosines`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import SubjectError
from .part import Part
from .passes import Pass
from .scan.config import HOUSING_MARGIN_M
from .sensor import SensorSpec
from .simulate import get_raycaster

#: The coverage radius in units of the sensor's point spacing (:func:`coverage_radius_m`).
RADIUS_SPACINGS = 3.0
#: The most surface samples a coverage query takes; a larger surface is sampled more coarsely
#: (random samples: the covered share stays unbiased, its per-face detail coarsens).
MAX_SAMPLES = 200_000

#: Why a sample of the region got no scan point (:attr:`SurfaceCoverage.uncovered_m2`).
REASONS = (
    "beyond the incidence limit",  # its normal is beyond the limit from every approach
    "occluded",  # within the limit from some approach, the part blocks the laser or camera
    "no room for the housing",  # in sight, but the housing meets the part or floor first
    "between passes",  # seen from an approach in play, in no strip of a pass along it
    "after the pass stopped",  # in a pass's strip, beyond its last profile
    "out of the depth of field",  # in a pass's strip, outside the depth range at its profile
    "shadowed or grazing",  # in range: the laser's or camera's line blocked, or a grazing look
    # between passes where no view in play has room for the housing with the point at the
    # standoff (W_d, the planner's housing margin): no pass the planner follows gets there
    "no room for the housing at the standoff",
)
#: A colour for each of :data:`REASONS`, for the reports' figures.
REASON_COLOURS = (
    "#7f7f7f", "#9467bd", "#8c564b", "#d62728", "#ff7f0e", "#e377c2", "#1f77b4", "#bcbd22",
)  # fmt: skip


class RegionError(SubjectError, ValueError):
    """A coverage region selects nothing, or nothing the sensor can see."""

    label, subject_attr = "Region of", "part"


def coverage_radius_m(sensor: SensorSpec, cloud_stride: int = 1) -> float:
    """The distance within which a scan point covers the surface [m]:
    :data:`RADIUS_SPACINGS` times the larger of the profile spacing Δs_opt and the spacing of
    the cloud's points along the laser line (``line_width_m / n_points × cloud_stride``).

    Three spacings: a profile spacing stretched by the incidence (1 / cos θ: three at 70°)
    still covers, a gap between passes or a missed profile run does not. With the default
    sensor: 1.5 mm.
    """
    along_line = sensor.line_width_m / sensor.n_points * cloud_stride
    return RADIUS_SPACINGS * max(sensor.profile_spacing_m, along_line)


@dataclass(frozen=True)
class SurfaceSamples:
    """Points spread evenly over some of a part's faces, each standing for an area.

    Attributes:
        points: (m, 3) positions, part frame [m].
        normals: (m, 3) the unit normals of their faces.
        faces: (m,) the face each lies on.
        area_m2: (m,) the area each stands for [m²]; they add up to the faces' area.
        spacing_m: The spacing they were drawn at [m].
    """

    points: np.ndarray = field(repr=False)
    normals: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)
    area_m2: np.ndarray = field(repr=False)
    spacing_m: float

    def __len__(self) -> int:
        return len(self.faces)

    def take(self, keep: np.ndarray) -> SurfaceSamples:
        """The samples selected by the index or mask ``keep``."""
        return SurfaceSamples(
            self.points[keep], self.normals[keep], self.faces[keep], self.area_m2[keep],
            self.spacing_m,
        )  # fmt: skip


def pass_coverage(
    part: Part,
    trajectories: Sequence[np.ndarray],
    samples: SurfaceSamples,
    sensor: SensorSpec | None = None,
    radius_m: float | None = None,
    ray_stride: int = 4,
    backend: str = "embree",
    distance: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(n, m) which of the ``samples`` each of ``n`` trajectories ((k, 4, 4) sensor poses,
    part frame) covers: a point of its noise-free scan (every ``ray_stride``-th ray of each
    profile) lies within ``radius_m`` (:func:`coverage_radius_m` of the sensor by default).
    With ``distance``, also (n,) the mean absolute distance error ``|z_s - W_d|`` of each
    scan's points [m] (NaN where it has none)."""
    from .simulate import simulate_profiles

    sensor = sensor or SensorSpec()
    radius = coverage_radius_m(sensor) if radius_m is None else float(radius_m)
    out = np.zeros((len(trajectories), len(samples)), dtype=bool)
    error = np.full(len(trajectories), np.nan)
    for i, T in enumerate(trajectories):
        if len(T) == 0 or (len(samples) == 0 and not distance):
            continue
        profiles = simulate_profiles(part, T, sensor, backend=backend)
        valid = profiles.valid[:, ::ray_stride]
        out[i] = _near(profiles.points[:, ::ray_stride][valid], samples, radius)
        depth = profiles.depth[:, ::ray_stride][valid]
        if depth.size:
            error[i] = float(np.abs(depth - sensor.working_distance_m).mean())
    return (out, error) if distance else out


def _near(points: np.ndarray, samples: SurfaceSamples, radius_m: float) -> np.ndarray:
    """(m,) which samples have one of the (p, 3) finite ``points`` within ``radius_m``."""
    from scipy.spatial import cKDTree

    if len(points) == 0 or len(samples) == 0:
        return np.zeros(len(samples), dtype=bool)
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    dist, _ = tree.query(samples.points, distance_upper_bound=radius_m, workers=-1)
    return np.isfinite(dist)


def in_strip(
    points: np.ndarray, scan_pass: Pass, half_width_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """(m,) which ``points`` lie in the pass's strip — within ``half_width_m`` of its line
    across it, between its ends along it, seen along its approach — and (m,) their advance
    along it from its start [m]."""
    d = np.asarray(scan_pass.direction)
    rel = points - np.asarray(scan_pass.start)
    u, v = rel @ d, rel @ np.cross(d, scan_pass.approach_unit)
    return (np.abs(v) <= half_width_m) & (u >= 0) & (u <= scan_pass.length_m), u


def sample_surface(
    part: Part,
    faces: np.ndarray | None = None,
    spacing_m: float = 1.5e-3,
    max_samples: int = MAX_SAMPLES,
    seed: int = 0,
) -> SurfaceSamples:
    """Samples of ``faces`` (every face by default): ⌈area / spacing²⌉ uniform random points
    on each face, one at least, from a fixed ``seed``. Where that would exceed
    ``max_samples``, the spacing grows until it does not."""
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be a positive number [m], got {spacing_m!r}")
    ids = np.arange(len(part.faces)) if faces is None else np.asarray(faces, dtype=np.int64)
    area = part.area_faces[ids]
    total = float(area.sum())
    if total / spacing_m**2 > max_samples:
        spacing_m = math.sqrt(total / max_samples) * 1.05
    n = np.maximum(1, np.ceil(area / spacing_m**2).astype(np.int64))
    face = np.repeat(ids, n)
    rng = np.random.default_rng(seed)
    r1, r2 = rng.random((2, len(face)))
    flip = r1 + r2 > 1.0
    r1[flip], r2[flip] = 1.0 - r1[flip], 1.0 - r2[flip]
    tri = part.triangles[face]
    pts = tri[:, 0] + r1[:, None] * (tri[:, 1] - tri[:, 0]) + r2[:, None] * (tri[:, 2] - tri[:, 0])
    return SurfaceSamples(
        pts, part.face_normals[face], face, np.repeat(area / n, n), float(spacing_m)
    )


def select_faces(
    part: Part,
    *,
    faces: Sequence[int] | np.ndarray | None = None,
    normal: Sequence[float] | None = None,
    angle_deg: float = 45.0,
    box: tuple[Sequence[float], Sequence[float]] | None = None,
) -> np.ndarray:
    """The ids of the faces that meet every criterion given: in ``faces`` (ids or a boolean
    mask), with their normal within ``angle_deg`` of ``normal``, with their centroid inside
    the axis-aligned ``box`` ((lo, hi), part frame [m]).

    Raises:
        RegionError: a criterion is malformed, or no face meets them all.
    """
    keep = np.ones(len(part.faces), dtype=bool)
    if faces is not None:
        f = np.asarray(faces)
        if f.dtype == bool:
            if f.shape != keep.shape:
                raise RegionError(
                    part.name, f"a face mask needs {len(keep)} entries, got {f.shape}"
                )
            keep &= f
        else:
            if f.size and (f.dtype.kind not in "iu" or f.min() < 0 or f.max() >= len(keep)):
                raise RegionError(
                    part.name, f"face ids must be integers in [0, {len(keep)}), got {faces!r}"
                )
            mask = np.zeros_like(keep)
            mask[f.astype(np.int64)] = True
            keep &= mask
    if normal is not None:
        nv = np.asarray(normal, dtype=np.float64)
        if nv.shape != (3,) or not np.isfinite(nv).all() or np.linalg.norm(nv) < 1e-12:
            raise RegionError(part.name, f"normal must be a non-zero 3-vector, got {normal!r}")
        if not (math.isfinite(angle_deg) and 0.0 <= angle_deg <= 180.0):
            raise RegionError(part.name, f"angle_deg must lie in [0, 180], got {angle_deg!r}")
        cos = part.face_normals @ (nv / np.linalg.norm(nv))
        keep &= cos >= math.cos(math.radians(angle_deg)) - 1e-12
    if box is not None:
        lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
        if lo.shape != (3,) or hi.shape != (3,) or not (lo <= hi).all():
            raise RegionError(part.name, f"box must be (lo, hi) with lo <= hi, got {box!r}")
        c = part.triangles_center
        keep &= ((c >= lo) & (c <= hi)).all(axis=1)
    if not keep.any():
        raise RegionError(part.name, "the region selects no face")
    return np.flatnonzero(keep)


def view_cosines(
    part: Part,
    samples: SurfaceSamples,
    approaches: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How each sample looks from each approach direction, as three (m, k) arrays.

    ``cos``: the cosine of the angle between the sample's normal and -approach. ``sight``:
    the sample is within the sensor's incidence limit of the approach, nothing of the part
    lies on its line of sight back along it (the laser's), nor on its line to the camera for
    one at least of 8 camera positions around the optical axis (the scan direction, which
    sets the camera's side, is free). ``clear``: in sight, and the sensor can come close
    enough: with the sample at the far end of the depth of field, the housing has room in
    one of four turns about the axis and stays above the floor (:func:`housing_fits`;
    ``floor_z_m``, part frame z [m], the part's lowest point by default).
    """
    a = np.atleast_2d(np.asarray(approaches, dtype=np.float64))
    cos = samples.normals @ -a.T
    sight = cos >= math.cos(sensor.max_incidence_rad)
    caster = get_raycaster(part, "embree")
    reach = float(np.linalg.norm(part.extents)) * 2.0 + 1.0
    clear = sight.copy()
    for j in range(len(a)):
        idx = np.flatnonzero(sight[:, j])
        if idx.size == 0:
            continue
        o = samples.points[idx] + 1e-4 * samples.normals[idx]
        d = np.broadcast_to(-a[j], o.shape)
        sight[idx, j] = ~caster.occluded(o, d, np.full(len(idx), reach))
        idx = idx[sight[idx, j]]
        sight[idx, j] = camera_sees(part, samples.points[idx], samples.normals[idx], a[j], sensor)
        idx = idx[sight[idx, j]]
        clear[:, j] = False
        clear[idx, j] = housing_fits(part, samples.points[idx], a[j], sensor, floor_z_m)
    return cos, sight, clear


def across_axes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``a`` to a right-handed frame."""
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def camera_sees(
    part: Part, points: np.ndarray, normals: np.ndarray, approach: np.ndarray, sensor: SensorSpec
) -> np.ndarray:
    """(m,) for each point at W_d on the optical axis along ``approach``: the part leaves the
    line to the camera clear for one at least of 8 camera positions around the axis (the
    camera's distance from it, :attr:`SensorSpec.camera_position_sensor`)."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    a = approach / np.linalg.norm(approach)
    e1, e2 = across_axes(a)
    r = float(np.linalg.norm(sensor.camera_position_sensor))
    caster = get_raycaster(part, "embree")
    o = points + 1e-4 * normals
    sees = np.zeros(len(points), dtype=bool)
    for t in 2 * math.pi * np.arange(8) / 8:  # the next position only where all so far failed
        todo = np.flatnonzero(~sees)
        if todo.size == 0:
            break
        cam = (
            points[todo] - a * sensor.working_distance_m + r * (math.cos(t) * e1 + math.sin(t) * e2)
        )
        d = cam - o[todo]
        dist = np.linalg.norm(d, axis=1)
        sees[todo] = ~caster.occluded(o[todo], d / dist[:, None], dist)
    return sees


def housing_fits(
    part: Part,
    points: np.ndarray,
    approach: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float | None = None,
    depth_m: float | None = None,
    margin_m: float = 0.0,
) -> np.ndarray:
    """(m,) for each point: with the sensor looking along ``approach`` and the point at the
    far end of its depth of field (at ``depth_m`` where given), the housing
    (:attr:`SensorSpec.housing_box`, grown by ``margin_m``) has room in one at least of four
    turns about the optical axis (the scan direction, which turns it, is free;
    :func:`housing_clear`)."""
    depth = sensor.depth_max_m if depth_m is None else depth_m
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    a = approach / np.linalg.norm(approach)
    e1, e2 = across_axes(a)
    fits = np.zeros(len(points), dtype=bool)
    for k in range(4):  # the next turn only where all so far failed
        todo = np.flatnonzero(~fits)
        if todo.size == 0:
            break
        turn = k * math.pi / 2
        y = math.cos(turn) * e1 + math.sin(turn) * e2
        fits[todo] = housing_clear(part, points[todo], a, y, sensor, depth, floor_z_m, margin_m)
    return fits


def housing_above(
    points: np.ndarray,
    approach: np.ndarray,
    y: np.ndarray,
    sensor: SensorSpec,
    depth_m: float,
    floor_z_m: float,
    margin_m: float = 0.0,
) -> np.ndarray:
    """(m,) for each point: with the sensor looking along the unit ``approach``, its scan
    direction along the unit ``y`` (each (3,), or one per point, (m, 3)) and the point
    ``depth_m`` ahead of it, the housing (grown by ``margin_m`` on every side) lies above
    z = ``floor_z_m``."""
    a = np.broadcast_to(np.asarray(approach, dtype=np.float64), np.shape(points))
    y = np.broadcast_to(np.asarray(y, dtype=np.float64), a.shape)
    window = points - a * (depth_m - margin_m)
    L, W, D = (
        sensor.housing_length_m + 2 * margin_m,
        sensor.housing_width_m + 2 * margin_m,
        sensor.housing_depth_m + 2 * margin_m,
    )
    gy = sensor.housing_offset_m + np.array([-0.5, 0.5]) * W
    x = np.cross(y, a)
    low = (
        -0.5 * L * np.abs(x[:, 2])
        + np.minimum(gy[0] * y[:, 2], gy[1] * y[:, 2])
        + np.minimum(0.0, -a[:, 2] * D)
    )
    return window[:, 2] + low >= floor_z_m


def housing_clear(
    part: Part,
    points: np.ndarray,
    approach: np.ndarray,
    y: np.ndarray,
    sensor: SensorSpec,
    depth_m: float,
    floor_z_m: float | None = None,
    margin_m: float = 0.0,
) -> np.ndarray:
    """(m,) for each point: with the sensor looking along the unit ``approach``, its scan
    direction (y_s) along the unit ``y`` (each (3,), or one per point, (m, 3)) and the
    point ``depth_m`` ahead of it, the housing
    (:attr:`SensorSpec.housing_box`) has room: no part of the part lies on 3 × 3 lines
    through the housing's depth (corners, edges and centre of its footprint), nor does such
    a line start inside the part (the first surface behind the window is a back face), nor
    does a surface cross the window's four edges or its two middle lines (a wall thinner
    than the footprint's grid); and
    the box stays above the floor (z = ``floor_z_m``, the part's lowest point by default).
    ``margin_m``: the box grown by this on every side."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    a = np.broadcast_to(np.asarray(approach, dtype=np.float64), np.shape(points))
    y = np.broadcast_to(np.asarray(y, dtype=np.float64), a.shape)
    caster = get_raycaster(part, "embree")
    floor = part.bounds[0, 2] if floor_z_m is None else floor_z_m
    window = points - a * (depth_m - margin_m)  # (m, 3)
    L, W, D, off = (
        sensor.housing_length_m + 2 * margin_m,
        sensor.housing_width_m + 2 * margin_m,
        sensor.housing_depth_m + 2 * margin_m,
        sensor.housing_offset_m,
    )
    gx = np.linspace(-0.5, 0.5, 3) * L
    gy = off + np.linspace(-0.5, 0.5, 3) * W
    x = np.cross(y, a)  # (m, 3)
    grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)  # (9, 2)
    offsets = grid[None, :, :1] * x[:, None] + grid[None, :, 1:] * y[:, None]  # (m, 9, 3)
    o = (window[:, None, :] + offsets).reshape(-1, 3)
    back = np.repeat(-a, len(grid), axis=0)
    t, _, n = caster.first_hit(o, back)
    with np.errstate(invalid="ignore"):  # a surface within the depth, or inside the part
        inside = np.isfinite(t) & (np.einsum("ij,ij->i", n, back) > 0)
    hit = ((t <= D) | inside).reshape(len(points), len(grid)).any(axis=1)
    # lines across the window: along x at its two long sides and its middle, along y at its
    # two short sides and its middle (where the lines through the depth found nothing)
    todo = np.flatnonzero(~hit)
    if todo.size:
        xt, yt = x[todo], y[todo]
        starts, dirs, lengths = [], [], []
        for yy in (off - W / 2, off, off + W / 2):
            starts.append(-L / 2 * xt + yy * yt)
            dirs.append(xt)
            lengths.append(L)
        for xx in (-L / 2, 0.0, L / 2):
            starts.append(xx * xt + (off - W / 2) * yt)
            dirs.append(yt)
            lengths.append(W)
        k = len(starts)
        o = (window[todo, None, :] + np.stack(starts, axis=1)).reshape(-1, 3)
        dv = np.ascontiguousarray(np.stack(dirs, axis=1))
        t, _, _ = caster.first_hit(o, dv.reshape(-1, 3))
        hit[todo] = (t.reshape(todo.size, k) <= np.asarray(lengths)[None]).any(axis=1)
    return ~hit & housing_above(points, a, y, sensor, depth_m, floor, margin_m)


def region_views(
    part: Part,
    region: Sequence[int] | np.ndarray | None,
    approaches: np.ndarray,
    sensor: SensorSpec,
    spacing_m: float,
    max_samples: int = MAX_SAMPLES,
    floor_z_m: float | None = None,
) -> tuple[np.ndarray | None, SurfaceSamples, np.ndarray, np.ndarray, np.ndarray]:
    """The region's face ids (None for the default region), its samples
    (:func:`sample_surface`) and how each looks from each approach (:func:`view_cosines`);
    the default region keeps the samples that some approach sees clear. Kept on the part for
    the same arguments (scores of several plans of one part share it; a change of the mesh
    drops it). The arrays are read-only.

    Raises:
        RegionError: ``region`` is malformed or selects no face.
    """
    faces = None if region is None else select_faces(part, faces=region)
    a = np.atleast_2d(np.asarray(approaches, dtype=np.float64)).reshape(-1, 3)
    key = (
        None if faces is None else faces.tobytes(),
        a.tobytes(),
        sensor,
        float(spacing_m),
        int(max_samples),
        None if floor_z_m is None else float(floor_z_m),
    )
    memo = (
        part._cache["inspectsdk_region_views"] if "inspectsdk_region_views" in part._cache else None
    )
    if memo is None:
        memo = {}
        part._cache["inspectsdk_region_views"] = memo
    if key not in memo:
        samples = sample_surface(part, faces, spacing_m, max_samples=max_samples)
        cos, sight, clear = view_cosines(part, samples, a, sensor, floor_z_m)
        if faces is None:
            keep = np.asarray(clear.any(axis=1))
            samples, cos, sight, clear = samples.take(keep), cos[keep], sight[keep], clear[keep]
        for arr in (
            samples.points,
            samples.normals,
            samples.faces,
            samples.area_m2,
            cos,
            sight,
            clear,
        ):
            arr.setflags(write=False)
        if len(memo) >= 4:  # a few regions at a time
            memo.pop(next(iter(memo)))
        memo[key] = (samples, cos, sight, clear)
    return (faces, *memo[key])


def unique_approaches(approaches: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """(k, 3) the distinct unit approach directions (to 1e-6), in first-seen order."""
    out: list[np.ndarray] = []
    for a in approaches:
        v = np.asarray(a, dtype=np.float64)
        v = v / np.linalg.norm(v)
        if not any(np.abs(v - u).max() < 1e-6 for u in out):
            out.append(v)
    return np.asarray(out).reshape(-1, 3)


@dataclass(frozen=True)
class SurfaceCoverage:
    """Which samples of a target region a scan reached.

    Attributes:
        share: Covered area over the region's area (NaN for an empty region).
        radius_m: A sample within this of a scan point is covered [m].
        samples: The region's samples.
        covered: (m,) which of them are covered.
        face_share: (n_faces,) covered share of each face's samples; NaN outside the region.
        uncovered_m2: The uncovered area by reason (keys: :data:`REASONS`) [m²].
        reason_of_missed: For each uncovered sample, in order, its reason's index in
            :data:`REASONS`.
        default_region: The region is the default one: what the sensor can see from the
            approaches in play (else the user's faces, seen or not).
    """

    share: float
    radius_m: float
    samples: SurfaceSamples = field(repr=False)
    covered: np.ndarray = field(repr=False)
    face_share: np.ndarray = field(repr=False)
    uncovered_m2: dict[str, float]
    default_region: bool
    reason_of_missed: np.ndarray = field(repr=False)

    @property
    def region_m2(self) -> float:
        """The region's area [m²]."""
        return float(self.samples.area_m2.sum())

    def report(self) -> str:
        """A few lines for people: the share, and what stays uncovered and why."""
        what = "visible region" if self.default_region else "region"
        lines = [
            f"surface coverage {100 * self.share:.1f}% of the {what} "
            f"({1e4 * self.region_m2:.1f} cm², scan points within {1e3 * self.radius_m:.1f} mm)"
        ]
        for reason, a in self.uncovered_m2.items():
            if a > 0:
                share = a / self.region_m2
                lines.append(f"  uncovered, {reason}: {1e4 * a:.2f} cm² ({100 * share:.1f}%)")
        return "\n".join(lines)


def surface_coverage(
    part: Part,
    points: np.ndarray,
    approaches: Sequence[Sequence[float]] | np.ndarray,
    sensor: SensorSpec | None = None,
    region: Sequence[int] | np.ndarray | None = None,
    radius_m: float | None = None,
    trajectories: Sequence[tuple[np.ndarray, object]] = (),
    spacing_m: float | None = None,
) -> SurfaceCoverage:
    """The share of a region of ``part`` that has a scan point within ``radius_m``.

    Args:
        points: (p, 3) the scan's points, part frame [m].
        approaches: The approach directions in play (the passes').
        region: Face ids (or a boolean face mask, :func:`select_faces`); None: every sample
            the sensor can see within its incidence limit from ``approaches``.
        radius_m: :func:`coverage_radius_m` of the sensor by default.
        trajectories: (T_part_sensor (n, 4, 4), Pass) per pass: with them, uncovered samples
            seen from an approach in play are told apart by pass (between passes, after a
            pass stopped, out of the depth of field, shadowed).
        spacing_m: Sample spacing; ``radius_m`` by default.

    Raises:
        RegionError: ``region`` is malformed or selects no face.
    """

    sensor = sensor or SensorSpec()
    radius = coverage_radius_m(sensor) if radius_m is None else float(radius_m)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius_m must be a positive number [m], got {radius_m!r}")
    a = unique_approaches(approaches) if len(approaches) else np.zeros((0, 3))
    _, samples, cos, sight, clear = region_views(part, region, a, sensor, spacing_m or radius)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    covered = _near(pts[np.isfinite(pts).all(axis=1)], samples, radius)
    w = samples.area_m2
    share = float(w[covered].sum() / w.sum()) if len(samples) else float("nan")
    face_share = np.full(len(part.faces), np.nan)
    if len(samples):
        tot = np.bincount(samples.faces, minlength=len(part.faces))
        hit = np.bincount(samples.faces[covered], minlength=len(part.faces))
        has = tot > 0
        face_share[has] = hit[has] / tot[has]
    reasons = _reasons(samples, ~covered, cos, sight, clear, a, sensor, trajectories, part)
    uncovered = {r: float(w[reasons == i].sum()) for i, r in enumerate(REASONS)}
    return SurfaceCoverage(
        share, radius, samples, covered, face_share, uncovered, region is None, reasons[~covered]
    )


def _reasons(
    samples: SurfaceSamples,
    missed: np.ndarray,
    cos: np.ndarray,
    sight: np.ndarray,
    clear: np.ndarray,
    approaches: np.ndarray,
    sensor: SensorSpec,
    trajectories: Sequence[tuple[np.ndarray, object]],
    part: Part | None = None,
) -> np.ndarray:
    """Index into :data:`REASONS` for each sample (-1 where covered); with ``part``, the
    samples between passes where no view in play has room for the housing at the standoff
    are told apart."""
    out = np.full(len(samples), -1, dtype=np.int64)
    idx = np.flatnonzero(missed)
    if idx.size == 0:
        return out
    within = (cos[idx] >= math.cos(sensor.max_incidence_rad)).any(axis=1)
    seen = clear[idx].any(axis=1)
    code = np.where(~within, 0, np.where(~sight[idx].any(axis=1), 1, np.where(~seen, 2, 3)))
    out[idx] = code  # 3 until a strip holds it
    best = np.full(len(idx), 3)  # the furthest a pass got with it: 3 < 4 < 5 < 6
    half = sensor.line_width_m / 2
    for T, scan_pass in trajectories:
        ap = np.asarray(scan_pass.approach_unit)  # type: ignore[attr-defined]
        j = int(np.argmin(np.abs(approaches - ap).sum(axis=1))) if len(approaches) else -1
        sel = np.flatnonzero(seen & clear[idx, j]) if j >= 0 else np.zeros(0, np.int64)
        if sel.size == 0:
            continue
        strip, u = in_strip(samples.points[idx[sel]], scan_pass, half)  # type: ignore[arg-type]
        sel, u = sel[strip], u[strip]
        d = np.asarray(scan_pass.direction)  # type: ignore[attr-defined]
        start = np.asarray(scan_pass.start)  # type: ignore[attr-defined]
        if len(T) == 0:  # the pass stopped before its first profile
            best[sel] = np.maximum(best[sel], 4)
            continue
        if sel.size == 0:
            continue
        pu = (T[:, :3, 3] - start) @ d
        lo, hi = pu.min(), pu.max()
        code = np.full(len(sel), 4)
        run = (u >= lo - half / 10) & (u <= hi + half / 10)
        k = np.clip(np.searchsorted(np.sort(pu), u[run]), 0, len(pu) - 1)
        order = np.argsort(pu)
        Tk = T[order[k]]
        local = np.einsum("nji,nj->ni", Tk[:, :3, :3], samples.points[idx[sel[run]]] - Tk[:, :3, 3])
        depth = local[:, 2]
        in_range = (depth >= sensor.depth_min_m) & (depth <= sensor.depth_max_m)
        code[run] = np.where(in_range, 6, 5)
        best[sel] = np.maximum(best[sel], code)
    out[idx] = np.where(out[idx] == 3, best, out[idx])
    rest = np.flatnonzero(out == 3)
    if part is not None and rest.size and len(trajectories):
        room = np.zeros(rest.size, dtype=bool)
        for j, ap in enumerate(approaches):
            sel = np.flatnonzero(~room & clear[rest, j])
            room[sel] = housing_fits(
                part, samples.points[rest[sel]], ap, sensor, None,
                sensor.working_distance_m, HOUSING_MARGIN_M,
            )  # fmt: skip
        out[rest[~room]] = REASONS.index("no room for the housing at the standoff")
    return out
