"""Scan passes: straight lines that the laser-line centre travels over the part."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import PassError
from .part import Part
from .sensor import SensorSpec
from .simulate import get_raycaster

Vec3 = tuple[float, float, float]
#: Where a pass starts and ends (:attr:`Pass.ends`): its line's centre, or its whole strip.
PASS_ENDS = ("centre", "strip")
#: Lanes across the line's width that find a ``"strip"`` pass's ends.
END_LANES = 21


def _vec3(value: object, what: str) -> Vec3:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise PassError(None, f"{what} must be 3 finite numbers [m], got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Pass:
    """A straight scan pass in the part frame [m].

    The laser-line centre travels from ``start`` to ``end``; the sensor looks along
    ``approach`` (its nominal optical axis, straight down by default). Only the components of
    ``start`` and ``end`` across ``approach`` fix the path: the planner finds the surface.

    ``ends`` says where along it a closed-loop planner starts and stops: ``"centre"`` (the
    paper's) where the line's centre first and last meets the part, ``"strip"`` where any of
    the laser line's width does (a pass over a patch whose ends the line's edge reaches
    first, as :func:`~inspectsdk.coverage_passes.plan_coverage` lays them). A ``"strip"``
    pass crosses gaps along it up to half the line's width long blind, at its height, and
    its step cap counts the length of the surface under it.

    ``surface_m`` (start, end): the heights along ``-approach`` [m, part frame] of the
    surface the pass is for where it starts and where it ends; the planner starts at the
    standoff from it rather than from the first surface under the line (a pocket's floor
    behind its rim). None: from the surface under the line.

    ``pitch_limit_deg`` (start, end): a closed-loop planner pitches at most this far from
    ``approach`` on this pass [deg], the limit going linearly from the start's to the end's
    along it (within its config's limit): down a wall that rises from the table, the
    housing has no room to face the wall square at its foot. None: the config's limit.

    ``one_way``: the pass is run from ``start`` to ``end`` only: ``plan_passes(way="each")``
    plans it as given (down a wall from its top: the other way starts at its foot, where the
    housing has no room).
    """

    start: Vec3
    end: Vec3
    approach: Vec3 = (0.0, 0.0, -1.0)
    ends: str = "centre"
    surface_m: tuple[float, float] | None = None
    pitch_limit_deg: tuple[float, float] | None = None
    one_way: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _vec3(self.start, "start"))
        object.__setattr__(self, "end", _vec3(self.end, "end"))
        a = np.asarray(_vec3(self.approach, "approach"))
        if np.linalg.norm(a) < 1e-12:
            raise PassError(None, "approach must be a non-zero vector")
        object.__setattr__(self, "approach", tuple((a / np.linalg.norm(a)).tolist()))
        if self.length_m < 1e-6:
            raise PassError(
                None, f"start {self.start} and end {self.end} coincide across the approach axis"
            )
        if self.ends not in PASS_ENDS:
            raise PassError(None, f"ends must be one of {PASS_ENDS}, got {self.ends!r}")
        if self.surface_m is not None:
            h = np.asarray(self.surface_m, dtype=np.float64)
            if h.shape != (2,) or not np.isfinite(h).all():
                raise PassError(
                    None, f"surface_m must be 2 finite heights [m] or None, got {self.surface_m!r}"
                )
            object.__setattr__(self, "surface_m", (float(h[0]), float(h[1])))
        if self.pitch_limit_deg is not None:
            lim = np.asarray(self.pitch_limit_deg, dtype=np.float64)
            if lim.shape != (2,) or not ((lim >= 0) & (lim <= 90)).all():
                raise PassError(
                    None,
                    f"pitch_limit_deg must be 2 limits in [0, 90] [deg] or None, "
                    f"got {self.pitch_limit_deg!r}",
                )
            object.__setattr__(self, "pitch_limit_deg", (float(lim[0]), float(lim[1])))
        if not isinstance(self.one_way, bool | np.bool_):
            raise PassError(None, f"one_way must be True or False, got {self.one_way!r}")
        object.__setattr__(self, "one_way", bool(self.one_way))

    @property
    def approach_unit(self) -> np.ndarray:
        """(3,) unit optical axis of the nominal sensor (+z_s)."""
        return np.asarray(self.approach)

    def _across(self) -> np.ndarray:
        """start → end with the component along the (unit) approach removed."""
        d = np.subtract(self.end, self.start)
        a = self.approach_unit
        return d - a * (d @ a)

    @property
    def direction(self) -> np.ndarray:
        """(3,) unit scan direction (+y_s): start → end with the approach component removed."""
        d = self._across()
        return d / np.linalg.norm(d)

    @property
    def length_m(self) -> float:
        """Length of the pass across the approach axis [m]."""
        return float(np.linalg.norm(self._across()))

    @property
    def R_part_sensor(self) -> np.ndarray:
        """(3, 3) nominal sensor orientation: columns x_s (along the line), y_s, z_s."""
        y, z = self.direction, self.approach_unit
        return np.stack([np.cross(y, z), y, z], axis=1)

    def reversed(self) -> Pass:
        """The same line travelled the other way (one way still, if it was)."""
        h = None if self.surface_m is None else self.surface_m[::-1]
        lim = None if self.pitch_limit_deg is None else self.pitch_limit_deg[::-1]
        return Pass(self.end, self.start, self.approach, self.ends, h, lim, self.one_way)


def _top_height(part: Part, approach: np.ndarray) -> float:
    # a plain view: numpy on trimesh's tracked vertices marks them changed, and the next
    # cache lookup of the part (its ray caster, its bounds) hashes the whole mesh again
    return float((np.asarray(part.vertices) @ -approach).max())


def surface_heights(part: Part, origins_xy: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """Height along -approach of the part's top surface under each point, NaN where none.

    Args:
        origins_xy: (m, 3) points [m]; only their components across ``approach`` matter.
    """
    up = -approach
    top = _top_height(part, approach) + 1.0
    o = origins_xy - np.outer(origins_xy @ up, up) + top * up
    t, _, _ = get_raycaster(part, "embree").first_hit(o, np.broadcast_to(approach, o.shape))
    return np.where(np.isfinite(t), top - t, np.nan)


def strip_heights(
    part: Part, scan_pass: Pass, sensor: SensorSpec, step_m: float = 1e-3, lanes: int = 21
) -> tuple[np.ndarray, np.ndarray]:
    """Surface heights (along -approach) over the pass's strip (line width × length).

    Returns:
        s: (k,) arc length along the pass [m]; h: (k, lanes) heights [m], NaN off the part.
    """
    d, a = scan_pass.direction, scan_pass.approach_unit
    x = np.cross(d, a)
    s = np.linspace(0.0, scan_pass.length_m, max(2, round(scan_pass.length_m / step_m) + 1))
    w = (
        np.linspace(-sensor.line_width_m / 2, sensor.line_width_m / 2, lanes)
        if lanes > 1
        else np.zeros(1)
    )
    pts = np.asarray(scan_pass.start) + s[:, None, None] * d + w[None, :, None] * x
    h = surface_heights(part, pts.reshape(-1, 3), a).reshape(len(s), lanes)
    return s, h


def raster_direction(
    part: Part,
    approach: Vec3 = (0.0, 0.0, -1.0),
    sensor: SensorSpec | None = None,
    step_deg: float = 15.0,
) -> Vec3:
    """The scan direction of a raster that puts the part's slopes along its passes.

    The sensor follows slopes along the pass with its pitch, but its roll is fixed: a slope
    across the pass tilts the whole laser line, its points spread in depth by about
    ``tan(tilt)`` times the line's width, and no height or pitch removes that spread. So for
    each candidate direction across ``approach`` — the part's X axis turned about
    ``approach`` in steps of ``step_deg`` over [0°, 180°) — this takes the area-weighted
    mean of ``|tan|`` of the across-line tilt of the faces the sensor can see (normal within
    the sensor's incidence limit of ``-approach``) and returns the direction with the
    smallest; ties go to the earlier candidate, X first. On the car door: Y (mean 0.108
    against 0.129 along X): the steep turn-down of its lower quarter then lies along the
    passes.
    """
    sensor = sensor or SensorSpec()
    if not (math.isfinite(step_deg) and 0.0 < step_deg <= 90.0):
        raise PassError(None, f"step_deg must lie in (0, 90] degrees, got {step_deg!r}")
    try:
        a, e1 = _unit_across((1.0, 0.0, 0.0), approach)
    except PassError:  # looking along X (or a bad approach, which this raises again)
        a, e1 = _unit_across((0.0, 1.0, 0.0), approach)
    up = -a
    e2 = np.cross(e1, a)  # e1 turned by 90° about approach: X → Y for a downward look
    n = part.face_normals
    cos_up = n @ up
    seen = cos_up > math.cos(sensor.max_incidence_rad)
    if not seen.any():
        raise PassError(None, f"no face of {part.name!r} faces the sensor along {tuple(a)}")
    n, cos_up, area = n[seen], cos_up[seen], part.area_faces[seen]
    phis = np.radians(np.arange(0.0, 180.0 - 1e-9, step_deg))
    best, best_cost = e1, math.inf
    for phi in phis:
        d = math.cos(phi) * e1 + math.sin(phi) * e2
        c = np.cross(d, a)  # x_s, the laser line
        cost = float((np.abs(n @ c) / cos_up * area).sum() / area.sum())
        if cost < best_cost - 1e-9:
            best, best_cost = d, cost
    best = np.where(np.abs(best) < 1e-12, 0.0, best)
    return (float(best[0]), float(best[1]), float(best[2]))


def default_passes(part: Part, sensor: SensorSpec | None = None) -> list[Pass]:
    """The passes the paper scans a part with: a boustrophedon raster where the part is wider
    than two laser lines (the car door), along :func:`raster_direction` [ours; the paper does
    not give its direction], else one centre pass along X."""
    sensor = sensor or SensorSpec()
    if part.extents[1] > 2 * sensor.line_width_m:
        return boustrophedon(part, sensor)
    return [centre_pass(part)]


def _unit_across(direction: object, approach: object) -> tuple[np.ndarray, np.ndarray]:
    """(unit approach, unit direction with its approach component removed); PassError if
    either is not 3 finite numbers, the approach is zero or the direction parallel to it."""
    a = np.asarray(_vec3(approach, "approach"))
    if np.linalg.norm(a) < 1e-12:
        raise PassError(None, "approach must be a non-zero vector")
    a = a / np.linalg.norm(a)
    d = np.asarray(_vec3(direction, "direction"))
    d = d - a * (d @ a)
    if np.linalg.norm(d) < 1e-9:
        raise PassError(None, f"direction {direction} is parallel to approach {approach}")
    return a, d / np.linalg.norm(d)


def centre_pass(
    part: Part,
    direction: Vec3 = (1.0, 0.0, 0.0),
    margin_m: float = 0.01,
    approach: Vec3 = (0.0, 0.0, -1.0),
) -> Pass:
    """One pass along ``direction`` through the middle of the part, over its whole extent."""
    a, d = _unit_across(direction, approach)
    c = np.cross(d, a)  # x_s of the nominal sensor
    v = np.asarray(part.vertices) @ c
    return _clipped_pass(part, d, c, a, 0.5 * (v.min() + v.max()), 0.0, margin_m, 0)


def _clipped_pass(
    part: Part,
    d: np.ndarray,
    c: np.ndarray,
    a: np.ndarray,
    v: float,
    half_width: float,
    margin_m: float,
    index: int,
    step_m: float = 1e-3,
) -> Pass:
    """A pass at cross offset v, clipped to where its strip (±half_width) meets the part."""
    u_all = np.asarray(part.vertices) @ d
    us = np.arange(u_all.min() - step_m, u_all.max() + step_m, step_m)
    vs = np.linspace(v - half_width, v + half_width, 5 if half_width > 0 else 1)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    pts = uu.reshape(-1, 1) * d + vv.reshape(-1, 1) * c
    h = surface_heights(part, pts, a).reshape(uu.shape)
    hit = np.isfinite(h).any(axis=1)
    if not hit.any():
        raise PassError(index, f"the strip at cross offset {v:.4f} m does not meet the part")
    u0, u1 = us[hit][0] - margin_m, us[hit][-1] + margin_m
    up = -a
    top = _top_height(part, a)
    base = v * c + top * up
    return Pass(tuple(base + u0 * d), tuple(base + u1 * d), tuple(a))


def boustrophedon(
    part: Part,
    sensor: SensorSpec | None = None,
    direction: Vec3 | None = None,
    overlap: float = 0.2,
    margin_m: float = 0.01,
    approach: Vec3 = (0.0, 0.0, -1.0),
    max_passes: int = 1000,
) -> list[Pass]:
    """Parallel passes over the part's top surface, alternating in direction.

    Passes are spaced by the laser-line width at W_d times (1 - overlap), centred on the part's
    extent across ``direction``; each is clipped to where its strip meets the part, plus
    ``margin_m`` at both ends.

    Args:
        direction: Scan direction of the first pass, in the part frame; by default
            :func:`raster_direction`, the one that puts the part's slopes along the passes.
        overlap: Fraction of the line width shared by neighbouring strips, in [0, 1).
        max_passes: A raster that needs more passes raises :class:`PassError` before any
            is laid (a part in millimetres read as metres needs thousands).
    """
    sensor = sensor or SensorSpec()
    if not 0.0 <= overlap < 1.0 or not math.isfinite(overlap):
        raise PassError(None, f"overlap must lie in [0, 1), got {overlap!r}")
    if direction is None:
        direction = raster_direction(part, approach, sensor)
    a, d = _unit_across(direction, approach)
    c = np.cross(d, a)  # x_s of the nominal sensor
    v = np.asarray(part.vertices) @ c
    width = sensor.line_width_m
    spacing = width * (1.0 - overlap)
    span = float(v.max() - v.min())
    n = max(1, math.ceil(max(span - width, 0.0) / spacing - 1e-6) + 1)  # µm slack
    if n > max_passes:
        raise PassError(
            None,
            f"{part.name!r} is {span:.3g} m across the passes: the raster would need {n} "
            f"passes, above max_passes={max_passes}; check the part's units",
        )
    v0 = 0.5 * (v.min() + v.max()) - 0.5 * spacing * (n - 1)
    passes = []
    for i in range(n):
        p = _clipped_pass(part, d, c, a, v0 + i * spacing, width / 2, margin_m, i)
        passes.append(p if i % 2 == 0 else p.reversed())
    return passes


def pass_list(passes: Sequence[int]) -> str:
    """``passes 0-3, 7`` for (0, 1, 2, 3, 7); ``pass 4`` for (4,)."""
    runs: list[list[int]] = []
    for k in passes:
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    text = ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs)
    return f"pass{'es' if len(passes) > 1 else ''} {text}"
