"""Coverage passes planned from the mesh: views that see a region, a raster per view, an order.

:func:`plan_coverage` samples the region's surface, picks approach directions from a fixed set
of views (top, and tilted around the part) until every sample is seen well from one of them,
lays a raster over the samples each view sees best, with its scan direction along that patch's
slopes (:func:`~inspectsdk.passes.raster_direction`), and orders the passes to keep the moves
between them short. It returns the passes (which :func:`~inspectsdk.planner.plan_passes`
follows) with a prediction of what stays unseen and why.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .coverage import (
    RegionError,
    SurfaceSamples,
    across_axes,
    housing_above,
    housing_clear,
    in_strip,
    region_views,
)
from .part import Part
from .passes import END_LANES, Pass, strip_heights
from .planner import FLOOR_MARGIN_M, HOUSING_LIFT_M, HOUSING_MARGIN_M
from .scan.config import HOLD_SLACK_M, EnvConfig
from .sensor import SensorSpec
from .simulate import get_raycaster

if TYPE_CHECKING:
    from ._coal import HousingCheck

#: Tilts of the candidate views from straight down [deg] (0: the top view).
TILTS_DEG = (0.0, 30.0, 60.0, 75.0, 90.0)
#: Azimuths of each tilted candidate view, evenly spaced.
AZIMUTHS = 8
#: How far the planner rolls to level the line by default [deg]
#: (:attr:`~inspectsdk.scan.EnvConfig.roll_limit_rad`).
ROLL_LIMIT_DEG = math.degrees(EnvConfig.roll_limit_rad)
#: The room the layout leaves around the housing [m]: the planner's margin
#: (:func:`~inspectsdk.plan_passes`' ``housing_margin_m``) and 2 mm.
ROOM_M = HOUSING_MARGIN_M + 0.002
#: A laid pass: the pass, its start and end at the standoff, its view, and whether the
#: housing has room along it run the other way too (else the tour keeps its way).
Segment = tuple[Pass, np.ndarray, np.ndarray, int, bool]


def candidate_views(
    tilts_deg: Sequence[float] = TILTS_DEG, azimuths: int = AZIMUTHS, turn_deg: float = 0.0
) -> np.ndarray:
    """(k, 3) approach directions: straight down for a tilt of 0, else ``azimuths`` directions
    tilted by it, looking at the part from around it (never from below the horizon: the
    part stands on a table), the first from +X turned by ``turn_deg`` about Z."""
    out = []
    for t in np.radians(np.asarray(tilts_deg, dtype=np.float64)):
        if not 0.0 <= t <= math.pi / 2 + 1e-12:
            raise ValueError(f"tilts must lie in [0, 90] degrees, got {math.degrees(t)!r}")
        if t < 1e-9:
            out.append([0.0, 0.0, -1.0])
            continue
        for phi in 2 * math.pi * np.arange(azimuths) / azimuths + math.radians(turn_deg):
            out.append([-math.sin(t) * math.cos(phi), -math.sin(t) * math.sin(phi), -math.cos(t)])
    views = np.asarray(out)
    views[np.abs(views) < 1e-12] = 0.0
    return views


def part_heading_deg(part: Part) -> float:
    """The turn about Z, in [0°, 90°), that lines up the part's sides with X and Y: the
    four-fold mean of its faces' horizontal normal directions, weighted by area times the
    normal's horizontal length (a box turned by θ: θ)."""
    n = part.face_normals
    w = part.area_faces * np.hypot(n[:, 0], n[:, 1])
    z = (w * np.exp(4j * np.arctan2(n[:, 1], n[:, 0]))).sum()
    if abs(z) < 1e-9 * max(float(w.sum()), 1e-12):
        return 0.0
    turn = float(np.degrees(np.angle(z)) / 4) % 90.0
    return 0.0 if turn > 90.0 - 1e-9 else turn


@dataclass(frozen=True)
class CoveragePasses(Sequence[Pass]):
    """The passes of a coverage plan, in scan order, with what they are predicted to miss.

    A sequence of :class:`~inspectsdk.passes.Pass`: pass it to ``plan_passes``.

    Attributes:
        passes: The passes, in order.
        views: (k, 3) the approach directions the passes look along, in the order picked.
        view_of_pass: (n,) the view each pass looks along.
        region: The region's face ids (None: the default, what the candidate views see).
        region_m2: The region's area [m²].
        unseen_m2: Area that no chosen view sees within the sensor's incidence limit, by
            reason ("beyond the incidence limit" from every candidate view, "occluded" from
            every view it is within the limit of, "no room for the housing" from every
            view it is in sight of (:func:`~inspectsdk.coverage.view_cosines`), "no view
            chosen" for it) [m²]. (Stretches where the housing, ``lift_m`` / 2 beyond W_d
            (:func:`plan_coverage`), has no room or would come near the floor get no pass —
            a chosen view may get none: the scan's uncovered reasons count them "between
            passes".)
        air_m: Length of the straight moves between passes, end to start at the standoff [m].
    """

    passes: tuple[Pass, ...]
    views: np.ndarray = field(repr=False)
    view_of_pass: np.ndarray = field(repr=False)
    region: np.ndarray | None = field(repr=False)
    region_m2: float
    unseen_m2: dict[str, float]
    air_m: float

    def __len__(self) -> int:
        return len(self.passes)

    def __getitem__(self, i):
        return self.passes[i]

    def __iter__(self) -> Iterator[Pass]:
        return iter(self.passes)

    @property
    def seen_share(self) -> float:
        """Share of the region's area the chosen views see within the incidence limit."""
        return 1.0 - sum(self.unseen_m2.values()) / self.region_m2

    def report(self) -> str:
        """A few lines for people: views, passes, and what no view sees, by reason."""
        lines = [
            f"{len(self.passes)} passes from {len(self.views)} views; they see "
            f"{100 * self.seen_share:.1f}% of the {1e4 * self.region_m2:.1f} cm² region; "
            f"{self.air_m:.2f} m of moves between passes"
        ]
        for reason, a in self.unseen_m2.items():
            if a > 0:
                lines.append(
                    f"  unseen, {reason}: {1e4 * a:.2f} cm² ({100 * a / self.region_m2:.1f}%)"
                )
        return "\n".join(lines)


def plan_coverage(
    part: Part,
    sensor: SensorSpec | None = None,
    region: Sequence[int] | np.ndarray | None = None,
    *,
    views: np.ndarray | None = None,
    overlap: float = 0.2,
    margin_m: float = 0.002,
    view_deg: float = 45.0,
    min_gain: float = 0.005,
    max_views: int = 12,
    spacing_m: float = 3e-3,
    max_samples: int = 40_000,
    gap_m: float | None = None,
    roll_limit_deg: float | None = ROLL_LIMIT_DEG,
    floor_z_m: float | None = None,
    relay: int = 3,
    lift_m: float = HOUSING_LIFT_M,
) -> CoveragePasses:
    """Passes that cover ``region`` of ``part``.

    Args:
        region: Face ids (or a boolean mask, :func:`~inspectsdk.coverage.select_faces`);
            None: every face the sensor can see from one of ``views`` within its
            incidence limit.
        views: Candidate approach directions, (k, 3); by default :func:`candidate_views`
            turned by :func:`part_heading_deg` (level views face a box's sides).
        overlap: Share of the laser line's width neighbouring passes of a view share.
        margin_m: Each pass runs this far beyond its patch at both ends, and is 0.4 laser
            line widths long at the least.
        view_deg: Views are picked, one at a time, to see the most area not yet seen
            within this angle of its normal (ties: the straighter look), then, as long as
            some is left, within the sensor's incidence limit; each sample is scanned from
            the chosen view that sees it straightest.
        min_gain: Stop adding views once the next adds less than this share of the
            region's area.
        max_views: At most this many views, and this many more in each ``relay`` round.
        spacing_m: Spacing of the surface samples the planning works on [m], coarser
            where more than ``max_samples`` would be needed.
        gap_m: A pass is split where its patch has a gap longer than this along it (half
            the line's width by default).
        roll_limit_deg: The planner levels the laser line by rolling up to this far
            (``plan_passes`` rolls by default, :attr:`~inspectsdk.scan.EnvConfig.roll_limit_rad`):
            a patch's scan direction then counts only the tilt across the line that the roll
            leaves. None: for a planner that does not roll (``roll=False``, ``"paper"``).
        floor_z_m: The floor the part stands on (the table), as a part-frame height [m]; the
            part's lowest point by default. Scan directions are chosen, passes moved and cut
            so that the housing at the working distance stays ``plan_passes``' floor margin
            (:data:`~inspectsdk.planner.FLOOR_MARGIN_M`) above it; what that leaves out
            the scan's uncovered reasons count "between passes". (The region's own housing
            test keeps the housing above the floor at the far end of the depth of field.)
        relay: Rounds in which the samples that no pass of their view was laid over (the
            housing has no room there, or a layer was cut away) are laid again from
            the views they are seen from but those tried, new views picked for them as above
            (their patches ``min_gain`` of the region's area at the least); the samples
            none of a round's new views may take stay for the next round.
        lift_m: How far the planner backs the sensor away where the housing has no room at
            W_d (``plan_passes``' ``housing_lift_m``): the layout looks for the housing's
            room at W_d + ``lift_m`` / 2 (over a cup's floor, a pass the housing has room
            for only a little higher).

    Raises:
        RegionError: the region selects no face, or no candidate view sees any of it.
    """
    sensor = sensor or SensorSpec()
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"overlap must lie in [0, 1), got {overlap!r}")
    if isinstance(relay, bool) or not isinstance(relay, int) or relay < 0:
        raise ValueError(f"relay must be a number of rounds >= 0, got {relay!r}")
    if not (isinstance(lift_m, int | float) and math.isfinite(lift_m) and lift_m >= 0.0):
        raise ValueError(f"lift_m must be a distance >= 0 [m], got {lift_m!r}")
    if roll_limit_deg is not None and not 0.0 <= roll_limit_deg <= 90.0:
        raise ValueError(f"roll_limit_deg must lie in [0, 90] or be None, got {roll_limit_deg!r}")
    if views is None:
        views = candidate_views(turn_deg=part_heading_deg(part))
    views = np.atleast_2d(np.asarray(views, dtype=np.float64))
    if views.ndim != 2 or views.shape[1] != 3 or not np.isfinite(views).all():
        raise ValueError(f"views must be (k, 3) finite directions, got shape {views.shape}")
    views = views / np.linalg.norm(views, axis=1, keepdims=True)
    faces, samples, cos, sight, clear = region_views(
        part, region, views, sensor, spacing_m, max_samples, floor_z_m
    )
    floor = (part.bounds[0, 2] if floor_z_m is None else float(floor_z_m)) + FLOOR_MARGIN_M
    within = cos >= math.cos(sensor.max_incidence_rad)
    if not clear.any():
        what = "its faces" if region is not None else "any face"
        raise RegionError(part.name, f"no candidate view sees {what} within the incidence limit")
    w = samples.area_m2
    total = float(w.sum())
    limits = (math.radians(view_deg), sensor.max_incidence_rad)
    chosen = _pick_views(clear, cos, w, limits, min_gain * total, max_views)
    assign = _assign(clear, cos, chosen)

    from ._coal import HousingCheck

    housing = HousingCheck(part, sensor)  # the planner's test, for every round's passes

    def lay(assign: np.ndarray, picked: list[int], least_m2: float = 0.0) -> list[Segment]:
        out: list[Segment] = []
        for j in picked:  # in the order picked: the tour starts from the first pass laid
            for patch in _layers(samples.take(assign == j), views[j], sensor):
                if patch.area_m2.sum() >= least_m2:
                    out += _raster(
                        part, patch, views[j], sensor, overlap, margin_m, gap_m, j,
                        roll_limit_deg, floor, lift_m / 2,
                    )  # fmt: skip
        return _startable(part, out, sensor, floor - FLOOR_MARGIN_M, lift_m, housing)

    segments = lay(assign, chosen)
    # samples no pass of their view was laid over (no room for the housing at W_d there, a
    # layer cut away) are laid again from the views they are seen from but those tried
    tried = np.zeros_like(clear)
    dropped = np.zeros(len(samples), dtype=bool)  # left by a round, no view of it picked
    for _ in range(relay):
        laid = _in_strips(samples.points, assign, segments, sensor.line_width_m / 2)
        left = ((assign >= 0) & ~laid) | dropped
        if float(w[left].sum()) < min_gain * total:
            break
        idx = np.flatnonzero(left)
        was = idx[assign[idx] >= 0]
        tried[was, assign[was]] = True
        ok = clear & ~tried
        ok[~left] = False
        more = _pick_views(ok, cos, w, (sensor.max_incidence_rad,), min_gain * total, max_views)
        if not more:
            break
        again = np.full(len(samples), -1)
        again[idx] = _assign(ok, cos, more)[idx]
        new = lay(again, more, min_gain * total)
        if not new:
            break
        segments += new
        assign[idx] = again[idx]
        dropped = left & (assign < 0)
        chosen += [j for j in more if j not in chosen]
    seen_any = clear.any(axis=1)
    seen_chosen = clear[:, chosen].any(axis=1)
    unseen = {
        "beyond the incidence limit": float(w[~within.any(axis=1)].sum()),
        "occluded": float(w[within.any(axis=1) & ~sight.any(axis=1)].sum()),
        "no room for the housing": float(w[sight.any(axis=1) & ~seen_any].sum()),
        "no view chosen": float(w[seen_any & ~seen_chosen].sum()),
    }
    order, air = _order(segments, sensor.working_distance_m)
    passes = tuple(segments[k][0] for k in order)
    used = [j for j in chosen if any(s[3] == j for s in segments)]  # a view may get no pass
    return CoveragePasses(
        passes=passes,
        views=views[used].reshape(-1, 3),
        view_of_pass=np.asarray([used.index(segments[k][3]) for k in order], dtype=np.int64),
        region=faces,
        region_m2=total,
        unseen_m2=unseen,
        air_m=air,
    )


def _startable(
    part: Part,
    segments: list[Segment],
    sensor: SensorSpec,
    floor_z_m: float,
    lift_m: float,
    check: HousingCheck | None = None,
) -> list[Segment]:
    """``segments`` without those whose pass the planner cannot start from either end: its
    first pose, held back as the planner holds it (:meth:`~inspectsdk.scan.BatchScan.reset`,
    the roll on and off, the table at ``floor_z_m``, backing away up to ``lift_m``), brings
    the housing within the planner's margin of the part by coal's test, the one the planner
    stops a pass by (the layout's own housing tests cast rays through the housing's box, and
    a thin part, a rotor guard's ring, can pass between them); or, the sensor held at its
    start height over the first half line width, no lane under the line
    (:func:`~inspectsdk.passes.strip_heights`) lies within the measuring range — another
    surface nearer than it over the whole line (the planner would stop it blind).
    ``check``: the part's :class:`~inspectsdk._coal.HousingCheck` (built here by default)."""
    if not segments:
        return segments
    from ._coal import HousingCheck
    from .scan import BatchScan

    check = HousingCheck(part, sensor) if check is None else check
    passes = [seg[0] for seg in segments]
    both = passes + [p.reversed() for p in passes]
    clear = np.zeros(len(both), dtype=bool)
    for roll in (False, True):
        scan = BatchScan(
            part,
            both,
            sensor,
            replace(EnvConfig(), roll=roll),
            floor_z_m=floor_z_m,
            floor_margin_m=FLOOR_MARGIN_M,
            housing_check=check,
            housing_margin_m=HOUSING_MARGIN_M + HOLD_SLACK_M,
            lift_m=lift_m,
        )
        scan.reset()
        clear |= check.clear(scan.poses(), HOUSING_MARGIN_M)
    # the planner holds a strip pass's height until it first sees its surface, for half a
    # line width at the most: within that, some lane under the line must lie in range
    ok = np.zeros(len(both), dtype=bool)  # the housing clear, and the line sees the part
    for k in np.flatnonzero(clear):
        u, h = strip_heights(part, both[k], sensor, lanes=END_LANES)
        window = (u >= scan.u0[k]) & (u <= scan.u0[k] + sensor.line_width_m / 2)
        with np.errstate(invalid="ignore"):
            depth = scan.h0[k] - h[window]
            ok[k] = bool(((depth >= sensor.depth_min_m) & (depth <= sensor.depth_max_m)).any())
    n = len(passes)
    return [seg for seg, a, b in zip(segments, ok[:n], ok[n:], strict=True) if a or b]


def _pick_views(
    ok: np.ndarray,
    cos: np.ndarray,
    w: np.ndarray,
    limits: Sequence[float],
    least_m2: float,
    most: int,
) -> list[int]:
    """Views picked one at a time, ``ok`` (m, k) saying which sample each may take: the
    most area not yet seen within each of ``limits`` in turn (the angle of the sample's
    normal from the view [rad]), among views within a sample of it the straightest look;
    until the next adds less than ``least_m2`` or ``most`` are picked."""
    chosen: list[int] = []
    seen = np.zeros(len(w), dtype=bool)
    for limit in limits:
        within = ok & (cos >= math.cos(limit))
        while len(chosen) < most:
            new = within & ~seen[:, None]
            gain = (new * w[:, None]).sum(axis=0)
            gain[chosen] = -1.0
            if gain.max() < least_m2 or gain.max() <= 0.0:
                break
            close = gain >= gain.max() - w.max()
            straight = (new * w[:, None] * cos).sum(axis=0)
            j = int(np.flatnonzero(close)[np.argmax(straight[close])])
            chosen.append(j)
            seen |= within[:, j]
    return chosen


def _assign(ok: np.ndarray, cos: np.ndarray, chosen: list[int]) -> np.ndarray:
    """(m,) for each sample the view of ``chosen`` it may take (``ok``) that sees it
    straightest; -1 where none."""
    if not chosen:
        return np.full(len(ok), -1)
    look = np.where(ok[:, chosen], cos[:, chosen], -np.inf)
    assign = np.asarray(chosen)[np.argmax(look, axis=1)]
    assign[~ok[:, chosen].any(axis=1)] = -1
    return assign


def _in_strips(
    points: np.ndarray, view: np.ndarray, segments: list[Segment], half_width_m: float
) -> np.ndarray:
    """(m,) which points lie in the strip of a pass laid from their ``view`` (m,): within
    ``half_width_m`` of its line across it, between its ends along it (seen along its
    approach)."""
    inside = np.zeros(len(points), dtype=bool)
    for p, _, _, j, _ in segments:
        idx = np.flatnonzero(view == j)
        inside[idx] |= in_strip(points[idx], p, half_width_m)[0]
    return inside


def _layers(patch: SurfaceSamples, a: np.ndarray, sensor: SensorSpec) -> list[SurfaceSamples]:
    """A view's patch in the layers one raster each can follow: its connected pieces
    (samples in touching cells of twice their spacing), taken in order of their height
    along the view and grouped while a group's heights (each piece's median) stay within
    half the depth of field. A pocket's floor and its rim, seen from above, are two rasters:
    a line over both would hold the rim at the standoff and leave the floor beyond the
    range."""
    if len(patch) < 2:
        return [patch] if len(patch) else []
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    cell = np.floor(patch.points / (2.0 * patch.spacing_m)).astype(np.int64)
    cell -= cell.min(axis=0)
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    keys, of = np.unique(key, return_inverse=True)
    of = of.reshape(-1)
    rows, cols = [], []
    for off in np.stack(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3):
        if tuple(off) <= (0, 0, 0):  # each pair of touching cells once
            continue
        nb = keys + (off[0] * dims[1] + off[1]) * dims[2] + off[2]
        j = np.minimum(np.searchsorted(keys, nb), len(keys) - 1)
        ok = keys[j] == nb
        rows.append(np.flatnonzero(ok))
        cols.append(j[ok])
    r, c = np.concatenate(rows), np.concatenate(cols)
    n, piece = connected_components(
        coo_matrix((np.ones(len(r)), (r, c)), shape=(len(keys), len(keys))), directed=False
    )
    if n == 1:
        return [patch]
    label = piece[of]
    h = patch.points @ -a
    order = np.lexsort((h, label))
    start = np.searchsorted(label[order], np.arange(n))
    count = np.bincount(label, minlength=n)
    med = h[order[start + count // 2]]  # each piece's (upper) median
    group = np.zeros(n, dtype=np.int64)
    by_height = np.argsort(med)
    g, lo = 0, med[by_height[0]]
    for k in by_height:  # a new layer where a piece lies beyond half the range of its first
        if med[k] - lo > sensor.measuring_range_m / 2:
            g, lo = g + 1, med[k]
        group[k] = g
    if g == 0:
        return [patch]
    return [patch.take(group[label] == i) for i in range(g + 1)]


def _raster(
    part: Part,
    patch: SurfaceSamples,
    a: np.ndarray,
    sensor: SensorSpec,
    overlap: float,
    margin_m: float,
    gap_m: float | None,
    view: int,
    roll_limit_deg: float | None = None,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
) -> list[Segment]:
    """One view's raster over its patch, its passes as :data:`Segment` s; a pass is moved
    and cut where the housing, ``lift_m`` beyond the standoff, would meet the part or come
    below ``floor_z_m``."""
    line = sensor.line_width_m
    flat = abs(float(a[2])) < 1.0 - 1e-6 and _flat(patch)  # a flat face seen from aside
    d, shrink, one_way, level = _patch_direction(
        patch,
        a,
        sensor,
        line,
        line * (1.0 - overlap),
        roll_limit_deg,
        part=part,
        floor_z_m=floor_z_m,
        lift_m=lift_m,
        one_way=flat,
    )
    job = _Raster(part, patch, a, sensor, overlap, margin_m, gap_m, view, floor_z_m, lift_m)
    out = _lay(job, d, shrink, one_way)
    if one_way:  # down the face, where its passes reach as much of it as those along it
        along = _lay(job, *level, False)
        of = np.full(len(patch), view)
        laid_down, laid_along = (
            float(patch.area_m2[_in_strips(patch.points, of, segs, line / 2)].sum())
            for segs in (out, along)
        )
        if laid_down < laid_along - LAID_SLACK * float(patch.area_m2.sum()):
            out = along
    return out


class _Raster(NamedTuple):
    """What :func:`_raster` lays a patch's passes with (its arguments)."""

    part: Part
    patch: SurfaceSamples
    a: np.ndarray
    sensor: SensorSpec
    overlap: float
    margin_m: float
    gap_m: float | None
    view: int
    floor_z_m: float
    lift_m: float


def _lay(job: _Raster, d: np.ndarray, shrink: float, one_way: bool) -> list[Segment]:
    """:func:`_raster`'s passes along the scan direction ``d`` (the footprint's share of
    the line ``shrink``), one way where ``one_way``."""
    part, patch, a, sensor, overlap, margin_m, gap_m, view, floor_z_m, lift_m = job
    line = sensor.line_width_m
    # a rolled line lies along the surface: its footprint, seen along a, is narrower
    width = line * shrink
    spacing = width * (1.0 - overlap)
    c = np.cross(d, a)
    up = -a
    gap = line / 2 if gap_m is None else gap_m
    min_length = 0.4 * line
    # the planner stops a pass whose height strays farther than its workspace from the start
    # (the sensor anywhere within the depth of field of the surface, which the line's
    # width may see higher or lower than the patch)
    rise = EnvConfig.workspace_h_m - sensor.measuring_range_m
    u, v, h = patch.points @ d, patch.points @ c, patch.points @ up
    span = float(v.max() - v.min())
    n = max(1, math.ceil(max(span - width, 0.0) / spacing - 1e-6) + 1)
    mid = 0.5 * (v.max() + v.min())
    v0 = mid - 0.5 * spacing * (n - 1)
    top = float((np.asarray(part.vertices) @ up).max())
    patch_faces = np.unique(patch.faces)
    out = []
    for i in range(n):
        vi = v0 + i * spacing
        inside = np.flatnonzero(np.abs(v - vi) <= width / 2)
        if inside.size == 0:
            continue
        moved = _room_across(
            part, patch.points[inside], d, c, a, vi, mid, width / 2, sensor, floor_z_m, lift_m,
            one_way=one_way,
        )  # fmt: skip
        if moved != vi:
            vi = moved
            inside = np.flatnonzero(np.abs(v - vi) <= width / 2)
            if inside.size == 0:
                continue
        order = inside[np.argsort(u[inside])]
        us = u[order]
        cuts = np.flatnonzero(np.diff(us) > gap) + 1
        runs = np.split(order, cuts)
        jump = sensor.measuring_range_m
        runs = [r for g in runs for r in _depth_runs(g, u, h, patch.spacing_m, jump)]
        runs = [r for g in runs for r in _height_runs(g, u, h, patch.spacing_m, rise)]
        laid = [
            r
            for g in runs
            for r in _roomy_runs(
                part, patch, g, d, c, a, vi, sensor, gap, floor_z_m, lift_m, one_way=one_way
            )
        ]
        for run, way, both in laid:
            base_i = vi * c + (top + 0.01) * up
            u0, u1 = _on_patch(part, patch_faces, base_i, d, a, u[run], width / 2)
            u0, u1 = u0 - margin_m, u1 + margin_m
            ur, hr = u[run], h[run]
            short = min_length - (u1 - u0)
            if short > 0:  # a planner needs a run-up: a few mm of pass end before they stop
                u0, u1 = u0 - short / 2, u1 + short / 2
            base = vi * c + top * up
            standoff = vi * c + (float(h[run].mean()) + sensor.working_distance_m) * up
            ends = (  # the patch's height over its first and last centimetre
                float(np.median(hr[ur <= ur.min() + 0.01])),
                float(np.median(hr[ur >= ur.max() - 0.01])),
            )
            cap = None
            if one_way:  # the pitch the housing leaves room for along it
                chk = run
                if len(chk) > 200:
                    chk = np.sort(np.random.default_rng(0).choice(run, 200, replace=False))
                on_line = patch.points[chk] + np.outer(vi - patch.points[chk] @ c, c)
                allowed = np.min(
                    [
                        _pitch_room(
                            part, on_line, patch.normals[chk], a, d if k == 0 else -d, sensor,
                            floor_z_m, lift_m,
                        )
                        for k in ((0, 1) if both else (way,))
                    ],
                    axis=0,
                )  # fmt: skip
                cap = _pitch_limits(u[chk], allowed, u0, u1)
            p = Pass(
                tuple(base + u0 * d), tuple(base + u1 * d), tuple(a), "strip", ends, cap, not both
            )
            seg = (p, standoff + u0 * d, standoff + u1 * d, view, both)
            if way:  # the housing has room the other way only: the pass runs that way
                seg = (p.reversed(), seg[2], seg[1], view, both)
            out.append(seg)
    return out


#: The pitch limits a laid pass may get, from the planner's own down [deg]
#: (:func:`_pitch_room`).
PITCH_CAPS_DEG = (math.degrees(EnvConfig.pitch_limit_rad), 30.0, 20.0, 10.0, 0.0)


def _pitch_room(
    part: Part,
    pts: np.ndarray,
    normals: np.ndarray,
    a: np.ndarray,
    y: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
) -> np.ndarray:
    """(m,) how far [deg] the planner may pitch over each of the points ``pts`` (on a pass's
    line; their ``normals``) on a pass along ``y`` looking along ``a``: the largest of
    :data:`PITCH_CAPS_DEG` at which, the sensor pitched to face the normal up to it, the
    housing has room at W_d + ``lift_m`` (:data:`ROOM_M` to spare, above the floor); 0
    where none does (the hold-back turns it back there)."""
    up = -a
    want = np.arctan2(normals @ y, np.maximum(normals @ up, 1e-9))
    out = np.zeros(len(pts))
    todo = np.arange(len(pts))
    for cap in PITCH_CAPS_DEG:
        if todo.size == 0:
            break
        t = np.clip(want[todo], -math.radians(cap), math.radians(cap))
        at = np.cos(t)[:, None] * a - np.sin(t)[:, None] * y
        yt = np.cos(t)[:, None] * y + np.sin(t)[:, None] * a
        room = _room(part, pts[todo], at, yt, sensor, floor_z_m, lift_m)
        out[todo[room]] = cap
        todo = todo[~room]
    return out


def _pitch_limits(
    u: np.ndarray,
    allowed: np.ndarray,
    u0: float,
    u1: float,
    share: float = 0.95,
    slack_deg: float = 5.0,
) -> tuple[float, float] | None:
    """A pass's pitch limits at its start ``u0`` and end ``u1`` (along ``d``) [deg], linear
    between them, from the pitch each of its samples (at ``u``) allows (``allowed``,
    :func:`_pitch_room`): through what its first and last centimetres allow, lowered (by
    thirds) until it exceeds the allowance by no more than ``slack_deg`` at ``share`` of
    the samples (the hold-back turns that much back, the line moving a few millimetres);
    None where every sample allows the planner's own limit."""
    top = PITCH_CAPS_DEG[0]
    if len(u) == 0 or (allowed >= top).all():
        return None
    lo, hi = float(u.min()), float(u.max())
    c0 = float(allowed[u <= lo + 0.01].min())
    c1 = float(allowed[u >= hi - 0.01].min())
    span = max(hi - lo, 1e-9)
    for scale in (1.0, 2.0 / 3.0, 1.0 / 3.0, 0.0):
        line = scale * (c0 + (u - lo) / span * (c1 - c0))
        if (line <= allowed + slack_deg + 1e-9).mean() >= share:
            break
    ends = scale * (c0 + (np.array([u0, u1]) - lo) / span * (c1 - c0))
    ends = np.clip(ends, 0.0, top)
    return float(ends[0]), float(ends[1])


#: A patch is flat where this share of its area has its normal within :data:`FLAT_DEG`
#: of the patch's mean normal (:func:`_flat`).
FLAT_SHARE, FLAT_DEG = 0.95, 5.0


def _flat(patch: SurfaceSamples) -> bool:
    """Whether ``patch`` is one flat face (:data:`FLAT_SHARE`, :data:`FLAT_DEG`). Seen from
    a tilted or level view, a flat face's raster may run down it, one way (the housing lies
    off-centre along the pass: the way that leaves it room), the line level across the face
    whatever the pitch, the pitch held to what the housing leaves room for
    (:func:`_pitch_room`), the scan direction chosen for the roll the housing leaves room
    for (:func:`_roll_room`): a wall that rises from the table, where a line along it would
    be rolled short of level. A curved patch, and any patch seen from straight above, keep
    passes with room both ways and the planner's own pitch and roll."""
    if len(patch) == 0:
        return False
    w = patch.area_m2
    mean = (patch.normals * w[:, None]).sum(axis=0)
    norm = float(np.linalg.norm(mean))
    if norm < 1e-12:
        return False
    cos = patch.normals @ (mean / norm)
    return float(w[cos >= math.cos(math.radians(FLAT_DEG))].sum()) >= FLAT_SHARE * float(w.sum())


def _room_ways(
    part: Part,
    pts: np.ndarray,
    a: np.ndarray,
    d: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
) -> np.ndarray:
    """(2, m) for each point and each way of a pass along ``d`` (along ``d``, then against
    it): the housing has room (:data:`ROOM_M` to spare) with the sensor at W_d + ``lift_m``
    from the point looking along ``a`` (the unit approach, or one per point, (m, 3))
    (:func:`~inspectsdk.coverage.housing_clear`), and stays above z = ``floor_z_m``
    (:func:`~inspectsdk.coverage.housing_above`; no floor by default). The housing lies
    off-centre along the scan direction, so by a wall rising from the table one way may
    leave it room where the other does not."""
    return np.stack([_room(part, pts, a, y, sensor, floor_z_m, lift_m) for y in (d, -d)])


def _room(
    part: Part,
    pts: np.ndarray,
    a: np.ndarray,
    y: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
) -> np.ndarray:
    """(m,) one way of :func:`_room_ways`: the pass's scan direction ``y`` ((3,) or one per
    point)."""
    W_d = sensor.working_distance_m + lift_m
    room = housing_clear(part, pts, a, y, sensor, W_d, -np.inf, ROOM_M)
    if np.isfinite(floor_z_m):
        room &= housing_above(pts, a, y, sensor, W_d, floor_z_m)
    return room


def _better_way(room: np.ndarray, w: np.ndarray | None = None) -> int:
    """0 (along the pass) or 1 (against it): the way of ``room`` ((2, m),
    :func:`_room_ways`) that leaves the less area (``w``, (m,); each point alike by default)
    without room; along the pass where they tie."""
    w = np.ones(room.shape[1]) if w is None else w
    return int(float(w[~room[1]].sum()) < float(w[~room[0]].sum()))


def _bin_medians(
    run: np.ndarray, u: np.ndarray, h: np.ndarray, step_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """``run``'s samples in ``step_m`` bins of their advance ``u`` from its first: each
    sample's bin (numbered from 0 along ``u``, empty bins skipped) and each bin's median
    height ``h``."""
    b = np.floor((u[run] - u[run[0]]) / step_m).astype(np.int64)
    _, inv = np.unique(b, return_inverse=True)
    inv = inv.reshape(-1)
    order = np.argsort(inv, kind="stable")
    start = np.searchsorted(inv[order], np.arange(int(inv.max()) + 1))
    return inv, np.array([np.median(x) for x in np.split(h[run][order], start[1:])])


def _depth_runs(
    run: np.ndarray, u: np.ndarray, h: np.ndarray, step_m: float, jump_m: float
) -> list[np.ndarray]:
    """``run`` (sample ids sorted by their advance ``u``) split where the patch's height
    ``h`` along the view jumps by more than ``jump_m`` from one ``step_m`` bin of ``u`` to
    the next (its median): a wall and another one behind it, seen one after the other, are
    two passes, each at its own standoff."""
    inv, med = _bin_medians(run, u, h, step_m)
    cut = np.flatnonzero(np.abs(np.diff(med)) > jump_m) + 1
    if cut.size == 0:
        return [run]
    label = np.searchsorted(cut, inv, side="right")
    return [run[label == k] for k in range(cut.size + 1)]


def _height_runs(
    run: np.ndarray, u: np.ndarray, h: np.ndarray, step_m: float, rise_m: float
) -> list[np.ndarray]:
    """``run`` (sample ids sorted by their advance ``u``) cut where the patch's height ``h``
    along the view (the median of each ``step_m`` bin of ``u``) has risen or fallen by more
    than ``rise_m`` from where the piece began: the planner holds a pass within
    :attr:`~inspectsdk.scan.EnvConfig.workspace_h_m` of its start height, so a pass up the
    side of a dome from a tilted view is laid as passes of that height each."""
    inv, med = _bin_medians(run, u, h, step_m)
    if np.ptp(med) <= rise_m:
        return [run]
    cuts, base = [], med[0]
    for k in range(1, len(med)):
        if abs(med[k] - base) > rise_m:
            cuts.append(k)
            base = med[k]
    label = np.searchsorted(np.asarray(cuts), inv, side="right")
    return [run[label == k] for k in range(len(cuts) + 1)]


def _roomy_runs(
    part: Part,
    patch: SurfaceSamples,
    run: np.ndarray,
    d: np.ndarray,
    c: np.ndarray,
    a: np.ndarray,
    vi: float,
    sensor: SensorSpec,
    gap: float,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
    checks: int = 400,
    one_way: bool = False,
) -> list[tuple[np.ndarray, int, bool]]:
    """``run`` (sample ids sorted along ``d``) without the stretches where the housing, at
    W_d + ``lift_m`` over the samples moved onto the pass's line, has no room: the planner
    stops a pass at its first collision, so a pass over such a stretch is cut there and
    goes on after it (pieces shorter than ``gap`` dropped). Each piece is run the way that
    leaves the housing room over more of it (:func:`_better_way`; by a wall, towards it
    where the housing's short side leads) and cut where that way has none; returned with its
    way (0 along ``d``, 1 against it) and whether the other way has room all along it too."""
    pts = patch.points[run]
    pick = np.arange(len(run))
    if len(pick) > checks:
        pick = np.sort(np.random.default_rng(0).choice(len(run), checks, replace=False))
    on_line = pts[pick] + np.outer(vi - pts[pick] @ c, c)
    room = _room_ways(part, on_line, a, d, sensor, floor_z_m, lift_m)
    if not one_way:  # the pass may be run either way: both need room
        room[:] = room.all(axis=0)
    if room.all():
        return [(run, 0, True)]
    if len(pick) == 1:
        way = _better_way(room)
        return [(run, way, False)] if room[way].all() else []
    # each sample takes the verdict of the nearest checked one along the pass
    us = pts @ d
    j = np.clip(np.searchsorted(us[pick], us), 1, len(pick) - 1)
    near = np.where(np.abs(us - us[pick][j - 1]) <= np.abs(us - us[pick][j]), j - 1, j)
    out = []
    for piece in _pieces(np.asarray(room[:, near].any(axis=0))):  # room one way or the other
        way = _better_way(room[:, near[piece]])
        for part_of in _pieces(room[way, near[piece]]):
            k = piece[part_of]
            if np.ptp(us[k]) >= gap:
                out.append((run[k], way, bool(room[1 - way, near[k]].all())))
    return out


def _pieces(ok: np.ndarray) -> list[np.ndarray]:
    """The index runs of consecutive True entries of ``ok``."""
    cut = np.flatnonzero(np.diff(ok.astype(np.int8))) + 1
    return [k for k in np.split(np.arange(len(ok)), cut) if ok[k[0]]]


def _room_across(
    part: Part,
    pts: np.ndarray,
    d: np.ndarray,
    c: np.ndarray,
    a: np.ndarray,
    vi: float,
    mid: float,
    reach: float,
    sensor: SensorSpec,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
    step_m: float = 5e-3,
    checks: int = 200,
    one_way: bool = False,
) -> float:
    """Where across the raster a pass over the samples ``pts`` has room for the housing,
    ``lift_m`` beyond the standoff, all along it (``pts`` moved onto its line, the pass run
    either way along ``d``, or with ``one_way`` one way or the other): ``vi``, or the least
    move from it towards the patch's middle ``mid`` (up to ``reach``, in ``step_m`` steps)
    that makes room — beside a tall wall the
    pass moves away from it, its line's edge reaching as far towards it as the housing
    allows. ``vi`` where no move makes room."""
    if len(pts) > checks:
        pts = pts[np.random.default_rng(0).choice(len(pts), checks, replace=False)]
    toward = 1.0 if mid >= vi else -1.0
    for k in range(int(reach / step_m + 1e-6) + 1):
        v = vi + toward * k * step_m
        on_line = pts + np.outer(v - pts @ c, c)
        room = _room_ways(part, on_line, a, d, sensor, floor_z_m, lift_m)
        if room.all(axis=1).any() if one_way else room.all():
            return v
    return vi


def _on_patch(
    part: Part,
    faces: np.ndarray,
    base: np.ndarray,
    d: np.ndarray,
    a: np.ndarray,
    u: np.ndarray,
    half_width: float,
    step_m: float = 2e-3,
) -> tuple[float, float]:
    """The stretch of a run (its samples' advances ``u``) where the strip, looking along
    ``a`` from ``base + u d`` (5 lanes across its width), first meets the patch's ``faces``:
    a pass whose ends lie over an opening or another view's patch starts and ends on its
    own. The run's own extent where no lane meets the patch (a patch seen only obliquely)."""
    lo, hi = float(u.min()), float(u.max())
    us = np.arange(lo, hi + step_m / 2, step_m)
    across = np.cross(d, a)
    lanes = np.linspace(-0.9, 0.9, 5) * half_width
    o = (base + us[:, None, None] * d + lanes[None, :, None] * across).reshape(-1, 3)
    _, face, _ = get_raycaster(part, "embree").first_hit(o, np.broadcast_to(a, o.shape))
    on = np.isin(face, faces).reshape(len(us), len(lanes)).any(axis=1)
    if not on.any():
        return lo, hi
    return float(us[on][0]), float(us[on][-1])


def _patch_direction(
    patch: SurfaceSamples,
    a: np.ndarray,
    sensor: SensorSpec,
    width: float,
    spacing: float,
    roll_limit_deg: float | None = None,
    step_deg: float = 15.0,
    slack: float = 0.02,
    part: Part | None = None,
    max_checks: int = 1500,
    blocked_slack: float = 0.05,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
    one_way: bool = False,
) -> tuple[np.ndarray, float, bool, tuple[np.ndarray, float]]:
    """The scan direction of a patch's raster, the share of the line's width its footprint
    spans across the passes, seen along ``a`` (1 without roll; ``cos`` of the levelled
    tilt, area-weighted, with it), whether its passes run one way only, and the direction
    and share picked without that (the same where they do not): the slopes
    along the passes, as :func:`~inspectsdk.passes.raster_direction` puts them (least
    area-weighted mean ``|tan|`` of the across-line tilt), and among the directions within
    ``slack`` of the least, the one that needs the fewest passes (on a flat patch: along its
    long side).

    With ``roll_limit_deg`` the planner rolls to level each line: the tilt counted is then
    what is left across one line's footprint (the patch's samples within one sample spacing
    along the pass and one line width across it) once its mean, up to the roll limit, is
    levelled — the surface's curvature across the line, not its slope; the passes are
    then counted with the narrower footprint. The candidates start from the horizontal
    across ``a`` (a wall's level direction).

    With ``part``, the candidates are first narrowed to those that leave within
    ``blocked_slack`` of the least share of the patch's area where the housing, at the
    standoff (``lift_m`` beyond it) with :data:`ROOM_M` to spare and turned by the scan
    direction (either way along it), has no room
    (:func:`~inspectsdk.coverage.housing_clear`, on up to ``max_checks`` samples): by a tall
    wall, passes along it rather than towards it.

    With ``one_way`` (a flat face seen from aside, :func:`_flat`) and the roll, where the
    housing would leave the line so picked rolled short of level (:func:`_roll_room`: by a
    wall that rises from the table, :data:`ROLL_SHORT` more ``|tan|`` than levelled), the
    directions are weighed again with the tilt the housing's room leaves and a pass run
    one way or the other (the way that leaves the housing room over more of the patch):
    one that leaves :data:`ROLL_SHORT` less tilt, as much of the patch without room at the
    most (1 % of it more), is taken instead (down the wall, the line level across it), its
    passes one way."""
    e1, e2 = _level_axes(a)
    n, w, pts = patch.normals, patch.area_m2, patch.points
    cos_up = n @ -a
    ok = cos_up > math.cos(sensor.max_incidence_rad)
    n, w, pts, cos_up = n[ok], w[ok], pts[ok], cos_up[ok]
    check = np.arange(len(pts))
    if len(check) > max_checks:
        check = np.sort(np.random.default_rng(0).choice(len(pts), max_checks, replace=False))
    weigh = one_way and part is not None and roll_limit_deg is not None and len(check) > 0
    near = None  # each sample's nearest checked one
    if weigh and len(check) < len(pts):
        from scipy.spatial import cKDTree

        near = cKDTree(pts[check]).query(pts)[1]
    wsum = max(float(w.sum()), 1e-12)
    rows = []
    for phi in np.radians(np.arange(0.0, 180.0 - 1e-9, step_deg)):
        d = math.cos(phi) * e1 + math.sin(phi) * e2
        c = np.cross(d, a)
        blocked, way, blocked_way = 0.0, 0, 0.0
        if part is not None and len(check):
            room = _room_ways(part, pts[check], a, d, sensor, floor_z_m, lift_m)
            wc = max(float(w[check].sum()), 1e-12)
            blocked = float(w[check][~room.all(axis=0)].sum()) / wc
            way = _better_way(room, w[check])
            blocked_way = float(w[check][~room[way]].sum()) / wc
        tilt = np.arctan2(n @ c, cos_up)
        shrink, level = 1.0, np.zeros(len(tilt))
        if roll_limit_deg is not None and len(tilt):
            _, cell = np.unique(
                np.stack(
                    [np.floor(pts @ d / patch.spacing_m), np.floor((pts @ c) / width)], axis=1
                ),
                axis=0,
                return_inverse=True,
            )
            cell = cell.reshape(-1)
            mean = np.bincount(cell, w * tilt) / np.bincount(cell, w)
            lim = math.radians(roll_limit_deg)
            level = np.clip(mean, -lim, lim)[cell]
            shrink = float((np.cos(level) * w).sum() / wsum)
        cost = float((np.abs(np.tan(tilt - level)) * w).sum() / wsum)
        span = float(np.ptp(patch.points @ c))
        step = spacing * shrink
        passes = max(1, math.ceil(max(span - width * shrink, 0.0) / step - 1e-6) + 1)
        rows.append(_Direction(cost, passes, d, shrink, blocked, way, blocked_way, level, tilt))
    kept = [r for r in rows if r.blocked <= min(r.blocked for r in rows) + blocked_slack]
    least = min(r.cost for r in kept)
    pick = min((r for r in kept if r.cost <= least + slack), key=lambda r: (r.passes, r.cost))
    as_picked = pick.d, pick.shrink, False, (pick.d, pick.shrink)
    if not weigh or part is None:
        return as_picked

    def held(r: _Direction) -> tuple[float, float]:
        """A row's cost and shrink with the roll the housing leaves room for, its way."""
        share = _roll_room(
            part, pts[check], a, r.d, r.level[check], sensor, r.way, floor_z_m, lift_m
        )
        level = r.level * (share if near is None else share[near])
        return (
            float((np.abs(np.tan(r.tilt - level)) * w).sum() / wsum),
            float((np.cos(level) * w).sum() / wsum),
        )

    pick_cost, _ = held(pick)
    if pick_cost <= pick.cost + ROLL_SHORT:  # the housing leaves the roll room to level it
        return as_picked
    best = None
    for r in rows:
        if r is pick or r.blocked_way > pick.blocked + 0.01:  # no more of it without room
            continue
        cost, shrink = held(r)
        if cost <= pick_cost - ROLL_SHORT and (best is None or (cost, r.passes) < best[:2]):
            best = (cost, r.passes, r.d, shrink)
    if best is None:
        return as_picked
    return best[2], best[3], True, (pick.d, pick.shrink)


class _Direction(NamedTuple):
    """A scan direction :func:`_patch_direction` weighs: its mean ``|tan|`` of the tilt the
    levelling roll leaves, its passes, the footprint's share of the line, the share of the
    patch without room run either way, the way with more room and the share without room
    that way, each sample's levelling roll and tilt across the line [rad]."""

    cost: float
    passes: int
    d: np.ndarray
    shrink: float
    blocked: float
    way: int
    blocked_way: float
    level: np.ndarray
    tilt: np.ndarray


#: A flat face's raster runs down it only where its passes' strips take in as much of it
#: as those along it, this share of its area less at the most (:func:`_raster`): their
#: stretches near the table are cut where the housing, at the view's own pitch, has no room,
#: while the planner pitches back and reaches most of them.
LAID_SLACK = 0.03
#: How much more area-weighted mean ``|tan|`` of the tilt across the line the housing's room
#: leaves a rolled line than levelled, and another direction must leave less, before a flat
#: face's raster runs down it (:func:`_patch_direction`).
ROLL_SHORT = 0.05


def _roll_room(
    part: Part,
    pts: np.ndarray,
    a: np.ndarray,
    d: np.ndarray,
    level: np.ndarray,
    sensor: SensorSpec,
    way: int,
    floor_z_m: float = -np.inf,
    lift_m: float = 0.0,
    shares: Sequence[float] = (1.0, 2.0 / 3.0, 1.0 / 3.0),
) -> np.ndarray:
    """(m,) for each point: the largest of ``shares`` (else 0) of its roll ``level`` [rad]
    (about the scan direction ``d``, levelling the line, as the planner rolls about the
    line's centre) at which the housing has room, the pass run ``way`` (:func:`_room_ways`):
    by a wall that rises from the table the planner turns a roll that would put the housing
    below the table top back towards the view's (:meth:`~inspectsdk.scan.BatchScan.hold_back`),
    and the line stays tilted."""
    out = np.zeros(len(pts))
    todo = np.flatnonzero(np.abs(level) > 1e-3)
    out[np.abs(level) <= 1e-3] = 1.0
    c = np.cross(d, a)
    for share in shares:
        if todo.size == 0:
            break
        t = share * level[todo]
        ar = np.cos(t)[:, None] * a - np.sin(t)[:, None] * c  # the view rolled about d
        ok = _room(part, pts[todo], ar, d if way == 0 else -d, sensor, floor_z_m, lift_m)
        out[todo[ok]] = share
        todo = todo[~ok]
    return out


def _level_axes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``a`` to a right-handed frame, the first
    horizontal where ``a`` is not vertical (:func:`~inspectsdk.coverage.across_axes`)."""
    if math.hypot(a[0], a[1]) < 1e-6:
        return across_axes(a)
    e1 = np.cross(a, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def _order(segments: list[Segment], lever_m: float) -> tuple[list[int], float]:
    """A greedy nearest-neighbour tour over the passes, each run either way (reversing a
    pass in place) where the housing has room both ways (a segment's last entry): from the
    end of one, the nearest start of another, a turn of the approach counting as the arc of
    radius ``lever_m`` (W_d) the turn sweeps."""
    if not segments:
        return [], 0.0
    n = len(segments)
    ends = np.asarray([[s[1], s[2]] for s in segments])  # (n, 2, 3)
    free = np.asarray([s[4] for s in segments], dtype=bool)
    approach = np.asarray([s[0].approach for s in segments])
    left = set(range(1, n))
    order, air = [0], 0.0
    here, a_here = ends[0, 1], approach[0]
    while left:
        idx = np.fromiter(left, dtype=np.int64)
        turn = np.arccos(np.clip(approach[idx] @ a_here, -1.0, 1.0)) * lever_m
        d0 = np.linalg.norm(ends[idx, 0] - here, axis=1) + turn
        d1 = np.linalg.norm(ends[idx, 1] - here, axis=1) + turn
        d1[~free[idx]] = np.inf  # a pass the housing has room for one way only keeps it
        k = int(np.argmin(np.minimum(d0, d1)))
        nxt, flip = int(idx[k]), bool(d1[k] < d0[k])
        air += float(min(d0[k], d1[k]))
        if flip:
            p, s0, s1, view, both = segments[nxt]
            segments[nxt] = (p.reversed(), s1, s0, view, both)
            ends[nxt] = ends[nxt, ::-1]
        order.append(nxt)
        left.remove(nxt)
        here, a_here = ends[nxt, 1], approach[nxt]
    return order, air
