"""The simulator's per-ray arithmetic, compiled with numba: each float64 operation as the
numpy code it replaces orders it (the same values to the bit), in one pass over the rays
(compiled at first use: :func:`inspectsdk._jit.compiled`)."""

from __future__ import annotations

import numpy as np


def profile_rays(t, o, d, normal, ds_z, cam, n_rays, depth_min, depth_max, cos_max, eps):
    """One chunk's rays after their first hits: (depth (m,), points (m, 3), and for the
    points the camera may see — hit, in the measuring range, within the incidence limit
    of the laser and of the camera — their ray ids, the camera rays' origins (``eps`` off
    the surface), directions and lengths). ``o`` (poses, 3): each pose's origin, ray k
    from pose k // ``n_rays``; ``ds_z`` (n_rays,): each ray's z in the sensor frame;
    ``cam`` (poses, 3): each pose's camera."""
    m = t.shape[0]
    depth = np.empty(m)
    p = np.empty((m, 3))
    idx = np.empty(m, np.int64)
    c_o = np.empty((m, 3))
    c_u = np.empty((m, 3))
    c_len = np.empty(m)
    c = 0
    for k in range(m):
        j = k // n_rays
        tk = t[k] if np.isfinite(t[k]) else np.nan
        depth[k] = tk * ds_z[k % n_rays]
        p0 = o[j, 0] + tk * d[k, 0]
        p1 = o[j, 1] + tk * d[k, 1]
        p2 = o[j, 2] + tk * d[k, 2]
        p[k, 0], p[k, 1], p[k, 2] = p0, p1, p2
        if not (np.isfinite(t[k]) and depth[k] >= depth_min and depth[k] <= depth_max):
            continue
        if -(normal[k, 0] * d[k, 0] + normal[k, 1] * d[k, 1] + normal[k, 2] * d[k, 2]) < cos_max:
            continue
        v0, v1, v2 = cam[j, 0] - p0, cam[j, 1] - p1, cam[j, 2] - p2
        dist = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u0, u1, u2 = v0 / dist, v1 / dist, v2 / dist
        if normal[k, 0] * u0 + normal[k, 1] * u1 + normal[k, 2] * u2 < cos_max:
            continue
        idx[c] = k
        c_o[c, 0], c_o[c, 1], c_o[c, 2] = p0 + eps * u0, p1 + eps * u1, p2 + eps * u2
        c_u[c, 0], c_u[c, 1], c_u[c, 2] = u0, u1, u2
        c_len[c] = dist - 2 * eps
        c += 1
    return depth, p, idx[:c], c_o[:c], c_u[:c], c_len[:c]


def move_along_rays(depth, p, d, vi, dz, ds_z, n_rays):
    """Add depth errors ``dz`` to rays ``vi`` in place: each ray's depth, and its point
    along its laser ray ``d`` (by dz over the ray's z ``ds_z`` in the sensor frame)."""
    for j in range(vi.shape[0]):
        k = vi[j]
        depth[k] += dz[j]
        f = dz[j] / ds_z[k % n_rays]
        p[k, 0] += f * d[k, 0]
        p[k, 1] += f * d[k, 1]
        p[k, 2] += f * d[k, 2]


def to_float32_runs(a, offsets, cut):
    """(m, 3) float32 of each run ``a[cut[j]:cut[j + 1]]`` (float64 rows) less its own
    ``offsets[j]``, subtracted in float64."""
    out = np.empty((a.shape[0], 3), np.float32)
    for j in range(offsets.shape[0]):
        for k in range(cut[j], cut[j + 1]):
            out[k, 0] = np.float32(a[k, 0] - offsets[j, 0])
            out[k, 1] = np.float32(a[k, 1] - offsets[j, 1])
            out[k, 2] = np.float32(a[k, 2] - offsets[j, 2])
    return out


def plane_hits(face, o, d, normals, plane_c):
    """Each ray's distance to the plane of the face it hit, and that face's normal: (t (m,),
    n (m, 3)); inf and NaN where it missed (``face`` < 0). The dot products as numpy's
    ``einsum("ij,ij->i")`` sums three terms, ``(x0 y0 + x2 y2) + x1 y1``; a zero
    denominator gives numpy's signed infinity, or NaN over a zero numerator."""
    m = face.shape[0]
    t = np.empty(m)
    n = np.empty((m, 3))
    for k in range(m):
        f = face[k]
        if f < 0:
            t[k] = np.inf
            n[k, 0] = n[k, 1] = n[k, 2] = np.nan
            continue
        n0, n1, n2 = normals[f, 0], normals[f, 1], normals[f, 2]
        n[k, 0], n[k, 1], n[k, 2] = n0, n1, n2
        denom = (n0 * d[k, 0] + n2 * d[k, 2]) + n1 * d[k, 1]
        num = plane_c[f] - ((n0 * o[k, 0] + n2 * o[k, 2]) + n1 * o[k, 1])
        if denom != 0.0:
            t[k] = num / denom
        elif num == 0.0 or num != num:
            t[k] = np.nan
        else:
            t[k] = np.inf if (num > 0.0) == (np.copysign(1.0, denom) > 0.0) else -np.inf
    return t, n


def row_medians(x, valid):
    """(m,) the median of each row's valid values of ``x`` (m, k): the mean of the middle
    two of an even count; NaN in a row without one."""
    m, k = x.shape
    out = np.empty(m)
    buf = np.empty(k)
    for r in range(m):
        c = 0
        for j in range(k):
            if valid[r, j]:
                buf[c] = x[r, j]
                c += 1
        if c == 0:
            out[r] = np.nan
            continue
        s = np.sort(buf[:c])
        out[r] = 0.5 * (s[(c - 1) // 2] + s[c // 2])
    return out
