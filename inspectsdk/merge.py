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
        ValueError: the arrays' shapes disagree, a point or an offset is not finite, a
            pass index is not an integer >= 0, or ``cell_m`` / ``slack_m`` is not a length
            > 0 / >= 0.
    """
    p = np.asarray(points)
    if p.dtype.kind != "f":
        p = p.astype(np.float64)
    e = np.abs(np.asarray(depth_errors_m, dtype=np.float32))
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
    if not np.issubdtype(k.dtype, np.integer) or int(k.min()) < 0:
        raise ValueError("merge_passes: pass_index must hold integers >= 0")
    passes = int(k.max()) + 1
    # sorted by cube, then pass: the (cube, pass) groups, each group's nearest point
    key = _cube_keys(p, cell_m, passes) * passes + k
    order = np.argsort(key, kind="stable")  # runs of a pass's points: faster than quicksort
    key = key[order]
    starts = np.ones(n, dtype=bool)
    starts[1:] = key[1:] != key[:-1]
    group = np.cumsum(starts) - 1  # each sorted point's (cube, pass) group
    at = np.flatnonzero(starts)
    g_e = np.minimum.reduceat(e[order], at)
    g_cube, g_pass = np.divmod(key[at], passes)
    del key, starts
    # per cube, the two passes whose nearest points lie nearest the standoff: a point gives
    # way to the best other pass, the best pass's points to the second
    new_cube = np.ones(len(at), dtype=bool)
    new_cube[1:] = g_cube[1:] != g_cube[:-1]
    cube_of = np.cumsum(new_cube) - 1  # each group's cube, numbered from 0
    by = np.lexsort((g_e, cube_of))  # each cube's groups, nearest the standoff first
    by_cube, by_e = cube_of[by], g_e[by]
    head = np.ones(len(by), dtype=bool)
    head[1:] = by_cube[1:] != by_cube[:-1]
    best_pass = g_pass[by][head]  # one per cube, in cube order
    best_e = by_e[head]
    second_e = np.full(int(cube_of[-1]) + 1, np.inf, dtype=np.float32)
    nxt = np.flatnonzero(head[:-1] & ~head[1:]) + 1  # a cube's second pass, where it has one
    second_e[by_cube[nxt]] = by_e[nxt]
    c = cube_of[group]
    mine = g_pass[group] == best_pass[c]
    other = np.where(mine, second_e[c], best_e[c])
    keep = np.empty(n, dtype=bool)
    keep[order] = e[order] <= other + np.float32(slack_m)
    return keep


def _cube_keys(p: np.ndarray, cell_m: float, passes: int) -> np.ndarray:
    """(n,) int64: one number per ``cell_m`` cube of a grid fixed in the frame of ``p``,
    below 2**62 / ``passes``."""
    # per column: numpy reduces an (n, 3) array along its first axis far slower
    lo = np.array([float(p[:, a].min()) for a in range(3)])
    hi = np.array([float(p[:, a].max()) for a in range(3)])
    lo = np.floor(lo / cell_m) * cell_m  # a corner of the grid
    span = np.floor((hi - lo) / cell_m).astype(np.int64) + 2  # a cube to spare for rounding
    if float(span[0]) * float(span[1]) * float(span[2]) * passes >= 2.0**62:
        raise ValueError(
            f"merge_passes: the points span {span.tolist()} cubes of {cell_m!r} m: too many"
        )
    key = np.zeros(len(p), dtype=np.int64)
    for axis in range(3):
        # from the grid's corner every offset is >= 0: truncation is the floor
        i = ((p[:, axis] - p.dtype.type(lo[axis])) * p.dtype.type(1.0 / cell_m)).astype(np.int64)
        np.clip(i, 0, span[axis] - 1, out=i)
        key *= span[axis]
        key += i
    return key
