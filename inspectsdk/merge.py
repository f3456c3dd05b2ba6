"""The scan's passes merged into one cloud: where passes overlap, the points measured nearest
the standoff.

A triangulation sensor measures best at its working distance W_d; a point's depth offset
``z_s - W_d`` is part of the measurement (the sensor reports z_s), so the rule needs no
knowledge of the part. Neighbouring passes of a raster share a margin of their lines, and a
coverage plan's views overlap where they meet: there the same stretch of surface is measured
twice, once near the middle of a line and once by its far end.
"""

from __future__ import annotations

import math

import numpy as np

#: :func:`merge_passes`' cell: points of different passes in one cube this wide measure the
#: same spot [m].
MERGE_CELL_M = 1e-3
#: :func:`merge_passes`' slack: a point gives way only to another pass's point this much
#: nearer the standoff [m].
MERGE_SLACK_M = 0.5e-3


def merge_passes(
    points: np.ndarray,
    depth_errors_m: np.ndarray,
    pass_index: np.ndarray,
    cell_m: float = MERGE_CELL_M,
    slack_m: float = MERGE_SLACK_M,
) -> np.ndarray:
    """Which points a merged cloud keeps: a point is left out where another pass measured a
    point of the same ``cell_m`` cube (a grid fixed in the part frame) more than ``slack_m``
    nearer the standoff.

    Where only one pass measured a cube, all its points stay; of several, the pass whose
    point lies nearest the standoff keeps its points, and so does every other pass's point
    within ``slack_m`` of that one's. Every cube that held a point holds one after the merge.

    Args:
        points: (n, 3) the points, in one frame [m].
        depth_errors_m: (n,) each point's depth offset from the standoff, ``z_s - W_d`` [m].
        pass_index: (n,) the pass that measured each point.
        cell_m: The cube's edge [m].
        slack_m: How much nearer the standoff another pass's point must be [m].

    Returns:
        (n,) bool: True for the points kept.

    Raises:
        ValueError: the arrays' shapes disagree, a point or an offset is not finite, or
            ``cell_m`` / ``slack_m`` is not a length > 0 / >= 0.
    """
    p = np.asarray(points, dtype=np.float64)
    e = np.abs(np.asarray(depth_errors_m, dtype=np.float64))
    k = np.asarray(pass_index)
    n = len(p)
    if p.ndim != 2 or p.shape[1] != 3 or e.shape != (n,) or k.shape != (n,):
        raise ValueError(
            f"merge_passes: points (n, 3), depth_errors_m (n,) and pass_index (n,), got "
            f"{p.shape}, {e.shape} and {k.shape}"
        )
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"merge_passes: cell_m must be a length > 0 [m], got {cell_m!r}")
    if not (math.isfinite(slack_m) and slack_m >= 0):
        raise ValueError(f"merge_passes: slack_m must be a length >= 0 [m], got {slack_m!r}")
    if not (np.isfinite(p).all() and np.isfinite(e).all()):
        raise ValueError("merge_passes: the points and their depth offsets must be finite")
    if n == 0:
        return np.zeros(0, dtype=bool)
    ijk = np.floor(p / cell_m).astype(np.int64)
    ijk -= ijk.min(axis=0)
    span = ijk.max(axis=0) + 1
    cell = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
    _, cell = np.unique(cell, return_inverse=True)
    # per cube, the two passes with points nearest the standoff: a point gives way to the
    # best other pass, the best pass's points to the second
    order = np.lexsort((e, k, cell))
    c, q, eo = cell[order], k[order], e[order]
    first = np.ones(n, dtype=bool)  # each (cube, pass)'s point nearest the standoff
    first[1:] = (c[1:] != c[:-1]) | (q[1:] != q[:-1])
    cc, qq, ee = c[first], q[first], eo[first]
    by = np.lexsort((ee, cc))  # per cube, its passes by their best point
    cc, qq, ee = cc[by], qq[by], ee[by]
    head = np.ones(len(cc), dtype=bool)
    head[1:] = cc[1:] != cc[:-1]
    m = int(cell.max()) + 1
    best_pass = np.full(m, -1, dtype=np.int64)
    best_e = np.full(m, np.inf)
    second_e = np.full(m, np.inf)
    best_pass[cc[head]] = qq[head]
    best_e[cc[head]] = ee[head]
    nxt = np.flatnonzero(head[:-1] & ~head[1:]) + 1  # a cube's second pass, where it has one
    second_e[cc[nxt]] = ee[nxt]
    other = np.where(k == best_pass[cell], second_e[cell], best_e[cell])
    return e <= other + slack_m
