"""Fill passes: what a coverage plan's scan left uncovered, laid again where one sensor pose
sees it.

A laid raster chooses a patch's scan direction for its slopes and the housing's room; inside
a cup or past a rim the camera (57.7 mm behind the laser plane) often sees a sample from a
narrow range of turns about the optical axis only, and the raster's direction misses it.
:func:`fill_passes` takes the samples a scan left uncovered and, for each of the candidate
views and :data:`FILL_TURNS` turns about it, tests one sensor pose per sample — the sample on
the optical axis at the working distance (or up to the planner's lift beyond it), the
laser's and the camera's lines clear and within the incidence limit, the housing with the
planner's margin from the part and the floor at that same pose. It then picks, greedily, the
view and turn that see the most uncovered area and lays short one-way passes along that turn
over its samples. :func:`fill_plan` plans those passes, scans them and keeps each that adds
coverage, for a few rounds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from .coverage import (
    SurfaceSamples,
    _near,
    across_axes,
    coverage_radius_m,
    housing_clear,
    pass_coverage,
    region_views,
)
from .part import Part
from .passes import Pass
from .plan import Plan
from .scan.config import FLOOR_MARGIN_M, HOUSING_LIFT_M, HOUSING_MARGIN_M
from .sensor import SensorSpec
from .simulate import get_raycaster

#: Turns about each view's axis that :func:`fill_passes` tries (the scan direction sets the
#: camera's side).
FILL_TURNS = 16
#: A fill pass is laid over, and kept for, at least this share of the region's area.
FILL_LEAST = 0.001
#: Fill passes laid in one round at the most.
FILL_PASSES = 20


def fill_passes(
    part: Part,
    points: np.ndarray,
    sensor: SensorSpec | None = None,
    *,
    views: np.ndarray | None = None,
    region: Sequence[int] | np.ndarray | None = None,
    floor_z_m: float | None = None,
    least: float = FILL_LEAST,
    max_passes: int = FILL_PASSES,
    tried: np.ndarray | None = None,
) -> tuple[list[Pass], list[np.ndarray]]:
    """One-way passes over the samples of the region that ``points`` (the scan's, part frame
    [m]) leave uncovered, each along a view and turn at which one sensor pose sees them.

    Args:
        views: The candidate approach directions (those of
            :func:`~inspectsdk.coverage_passes.plan_coverage` by default).
        region: As :func:`~inspectsdk.coverage.surface_coverage`'s.
        floor_z_m: The floor (the table), part frame z [m]; the part's lowest point by default.
        least: A pass is laid over this share of the region's area at the least.
        max_passes: At most this many passes.
        tried: (m, k · FILL_TURNS) bool over the region's samples: view-and-turn pairs not to
            try again for a sample (a pass along them did not reach it).

    Returns:
        The passes, and for each the ids (into the region's samples) of the samples it was
        laid for, and their view-and-turn column (``view · FILL_TURNS + turn``) as the last
        element.
    """
    sensor = sensor or SensorSpec()
    views = _views(part, views)
    radius = coverage_radius_m(sensor)
    _, samples, _, sight, _ = region_views(part, region, views, sensor, radius)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    covered = _near(pts[np.isfinite(pts).all(axis=1)], samples, radius)
    return _lay(part, samples, sight, covered, views, sensor, floor_z_m, least, max_passes, tried)


def _lay(
    part: Part,
    samples: SurfaceSamples,
    sight: np.ndarray,
    covered: np.ndarray,
    views: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float | None,
    least: float,
    max_passes: int,
    tried: np.ndarray | None,
) -> tuple[list[Pass], list[np.ndarray]]:
    """:func:`fill_passes` over the region's ``samples``, those ``covered`` left out."""
    w = samples.area_m2
    total = float(w.sum())
    unc = np.flatnonzero(~covered)
    if unc.size == 0 or total <= 0:
        return [], []
    floor = (part.bounds[0, 2] if floor_z_m is None else float(floor_z_m)) + FLOOR_MARGIN_M
    seen = _seen(part, samples.points[unc], samples.normals[unc], views, sight[unc], sensor, floor)
    if tried is not None:
        seen &= ~tried[unc]
    left = np.ones(unc.size, dtype=bool)
    out: list[Pass] = []
    targets: list[np.ndarray] = []
    width = sensor.line_width_m
    while len(out) < max_passes:
        gain = (seen & left[:, None]).T.astype(np.float64) @ w[unc]
        col = int(np.argmax(gain))
        if gain[col] < least * total:
            break
        sel = np.flatnonzero(seen[:, col] & left)
        left[sel] = False
        j, k = divmod(col, FILL_TURNS)
        a = views[j]
        y = _turn(a, k)
        for run in _runs(samples.points[unc[sel]], a, y, width, samples.spacing_m):
            ids = unc[sel[run]]
            if float(w[ids].sum()) < least * total / 3:
                continue
            out.append(_pass_over(samples.points[ids], a, y, width))
            targets.append(np.append(ids, col))
            if len(out) >= max_passes:
                break
    return out, targets


def fill_plan(
    part: Part,
    plan: Plan,
    sensor: SensorSpec | None = None,
    *,
    views: np.ndarray | None = None,
    region: Sequence[int] | np.ndarray | None = None,
    floor_z_m: float | None = None,
    rounds: int = 3,
    least: float = FILL_LEAST,
    **plan_kwargs: Any,
) -> Plan:
    """``plan`` with fill passes (:func:`fill_passes`) over what its scan leaves uncovered:
    each round lays them over the noise-free scan so far, plans them
    (:func:`~inspectsdk.planner.plan_passes` with ``plan_kwargs``; ``floor_z_m`` passed on),
    scans them, and keeps each that completes and adds ``least`` of the region's area, for
    ``rounds`` rounds (fewer where one lays nothing). A view and turn that did not reach a
    sample is not tried for it again.
    """
    from .planner import plan_passes

    sensor = sensor or plan.sensor
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 0:
        raise ValueError(f"rounds must be a number of rounds >= 0, got {rounds!r}")
    if rounds == 0:
        return plan
    views = _views(part, views)
    _, samples, _, sight, _ = region_views(part, region, views, sensor, coverage_radius_m(sensor))
    w = samples.area_m2

    def reach(trajs) -> np.ndarray:  # (n, m): the samples each one's noise-free scan covers
        T = [t.T_part_sensor for t in trajs]
        return cast(np.ndarray, pass_coverage(part, T, samples, sensor, ray_stride=8))

    trajectories = list(plan.trajectories)
    have = np.asarray(reach(trajectories).any(axis=0))
    tried = np.zeros((len(samples), len(views) * FILL_TURNS), dtype=bool)
    for _ in range(rounds):
        passes, targets = _lay(
            part, samples, sight, have, views, sensor, floor_z_m, least, FILL_PASSES, tried
        )
        if not passes:
            break
        fills = plan_passes(part, passes, sensor, floor_z_m=floor_z_m, **plan_kwargs)
        for t, reached, target in zip(fills, reach(fills), targets, strict=True):
            ids, col = target[:-1], int(target[-1])
            if t.status == "complete" and float(w[reached & ~have].sum()) >= least * w.sum():
                trajectories.append(t)
                have |= reached
            tried[ids[~reached[ids]], col] = True
    return Plan(tuple(trajectories), plan.sensor, plan.planner)


def _views(part: Part, views: np.ndarray | None) -> np.ndarray:
    from .coverage_passes import candidate_views, part_heading_deg

    if views is None:
        views = candidate_views(turn_deg=part_heading_deg(part))
    v = np.atleast_2d(np.asarray(views, dtype=np.float64))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _turn(a: np.ndarray, k: int) -> np.ndarray:
    """The scan direction (y_s) of turn ``k`` of :data:`FILL_TURNS` about the unit ``a``."""
    e1, e2 = across_axes(a)
    t = 2 * math.pi * k / FILL_TURNS
    return math.cos(t) * e1 + math.sin(t) * e2


def _seen(
    part: Part,
    pts: np.ndarray,
    nrm: np.ndarray,
    views: np.ndarray,
    sight: np.ndarray,
    sensor: SensorSpec,
    floor_z_m: float,
) -> np.ndarray:
    """(m, k · FILL_TURNS): one sensor pose along view j at turn t sees the sample — on the
    axis at W_d, or up to the planner's lift beyond it, the camera's line clear and within
    the incidence limit, the housing :data:`HOUSING_MARGIN_M` from the part and above
    ``floor_z_m`` (the laser's line: ``sight``)."""
    caster = get_raycaster(part, "embree")
    cam_y = float(sensor.camera_position_sensor[1])
    cos_max = math.cos(sensor.max_incidence_rad)
    o = pts + 1e-4 * nrm
    W = sensor.working_distance_m
    depths = (W, W + HOUSING_LIFT_M / 2, W + HOUSING_LIFT_M)
    seen = np.zeros((len(pts), len(views) * FILL_TURNS), dtype=bool)
    for j, a in enumerate(views):
        in_sight = np.flatnonzero(sight[:, j])
        if in_sight.size == 0:
            continue
        for k in range(FILL_TURNS):
            y = _turn(a, k)
            col = j * FILL_TURNS + k
            for depth in depths:
                idx = in_sight[~seen[in_sight, col]]
                if idx.size == 0:
                    break
                v = pts[idx] - a * depth + cam_y * y - o[idx]
                dist = np.linalg.norm(v, axis=1)
                u = v / dist[:, None]
                ok = np.einsum("ij,ij->i", nrm[idx], u) >= cos_max
                sel = np.flatnonzero(ok)
                ok[sel] = ~caster.occluded(o[idx[sel]], u[sel], dist[sel])
                sel = np.flatnonzero(ok)
                ok[sel] = housing_clear(
                    part, pts[idx[sel]], a, y, sensor, depth, floor_z_m, HOUSING_MARGIN_M
                )
                seen[idx[ok], col] = True
    return seen


def _runs(
    pts: np.ndarray, a: np.ndarray, y: np.ndarray, width: float, spacing: float
) -> list[np.ndarray]:
    """Index groups of ``pts`` for one pass each: bands across the line 0.8 of its width
    wide, split along the scan direction ``y`` at gaps of more than 10 mm (and 3 spacings)."""
    c = np.cross(y, a)
    u, v = pts @ y, pts @ c
    gap = max(0.01, 3 * spacing)
    out: list[np.ndarray] = []
    order = np.argsort(v)
    for band in np.split(order, np.flatnonzero(np.diff(v[order]) > gap) + 1):
        lo, hi = float(v[band].min()), float(v[band].max())
        n = max(1, math.ceil((hi - lo) / (0.8 * width) - 1e-9))
        piece_of = np.minimum(((v[band] - lo) / ((hi - lo) / n + 1e-12)).astype(int), n - 1)
        for b in range(n):
            piece = band[piece_of == b]
            if piece.size == 0:
                continue
            piece = piece[np.argsort(u[piece])]
            out += np.split(piece, np.flatnonzero(np.diff(u[piece]) > gap) + 1)
    return out


def _pass_over(pts: np.ndarray, a: np.ndarray, y: np.ndarray, width: float) -> Pass:
    """A one-way pass along ``y``, looking along ``a``, its line's centre over the middle of
    ``pts``' span across it, 2 mm beyond them at both ends and 0.4 line widths long at the least,
    starting and ending at the standoff from their heights there."""
    c = np.cross(y, a)
    up = -a
    u, v, h = pts @ y, pts @ c, pts @ up
    u0, u1 = float(u.min()) - 0.002, float(u.max()) + 0.002
    short = 0.4 * width - (u1 - u0)
    if short > 0:
        u0, u1 = u0 - short / 2, u1 + short / 2
    base = 0.5 * float(v.min() + v.max()) * c + (float(h.max()) + 0.01) * up
    ends = (
        float(np.median(h[u <= u.min() + 0.01])),
        float(np.median(h[u >= u.max() - 0.01])),
    )
    return Pass(
        tuple(base + u0 * y), tuple(base + u1 * y), tuple(a), "strip", ends, None, one_way=True
    )
