"""Sensor noise: Gaussian depth noise and Perlin-fBm speckle sampled on the surface.

The speckle follows Roos-Hoefgeest et al. (Sensors 2023): gradient (Perlin) noise evaluated at
the measured point's surface coordinates, so neighbouring points share it (spatially correlated).
"""

from __future__ import annotations

import itertools
import threading
from functools import lru_cache

import numpy as np

from .._jit import compiled

# Perlin's 12 edge gradients, padded to 16 for a cheap `& 15` lookup; one table per axis
_GRAD = np.array(
    [
        [1, 1, 0],
        [-1, 1, 0],
        [1, -1, 0],
        [-1, -1, 0],
        [1, 0, 1],
        [-1, 0, 1],
        [1, 0, -1],
        [-1, 0, -1],
        [0, 1, 1],
        [0, -1, 1],
        [0, 1, -1],
        [0, -1, -1],
        [1, 1, 0],
        [-1, 1, 0],
        [0, -1, 1],
        [0, -1, -1],
    ],
    dtype=np.float32,
)
_GX, _GY, _GZ = (np.ascontiguousarray(_GRAD[:, k]) for k in range(3))


def permutation(seed: int) -> np.ndarray:
    """(512,) int: Perlin's doubled permutation table, drawn from ``seed``."""
    p = np.random.default_rng(seed).permutation(256)
    return np.concatenate([p, p]).astype(np.int32)


#: The 8 corners of a lattice cell, (8, 3).
_CORNERS = np.array([[i, j, k] for k in (0, 1) for j in (0, 1) for i in (0, 1)], dtype=np.float32)


def perlin3(points: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """Improved Perlin noise (Perlin 2002) at (m, 3) points; float32 values in about [-1, 1].

    Compiled with numba where it is installed (:func:`_octaves_compiled`: the same float32
    operations in the same order, so the same values to the bit), else numpy's
    :func:`perlin3_numpy`.
    """
    kernel = _compiled()
    if kernel is None:
        return perlin3_numpy(points, perm)
    return octave_noise(points, np.ones(1), np.zeros((1, 3)), perm)[0]


def octave_noise(points: np.ndarray, freq: np.ndarray, shifts: np.ndarray, perm: np.ndarray):
    """(k, m) float32: :func:`perlin3` of each octave's lattice coordinates
    ``points * freq[o] + shifts[o]`` of (m, 3) points, for k octaves."""
    kernel = _compiled()
    points = np.ascontiguousarray(points, dtype=np.float64)
    if kernel is None:
        lattice = (points[None, :, :] * freq[:, None, None] + shifts[:, None, :]).reshape(-1, 3)
        return perlin3_numpy(lattice, perm).reshape(len(freq), len(points))
    cut = np.array([0, len(points)])
    out = kernel(points, cut, freq, shifts[None], perm[None], _GX, _GY, _GZ)
    return out.reshape(len(freq), len(points))


def perlin3_numpy(points: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """:func:`perlin3` in numpy: the 8 corner gradients gathered and dotted in one step."""
    cell = np.floor(points)
    f = (points - cell).astype(np.float32)
    i = cell.astype(np.int32) & 255
    x, y, z = i[:, 0], i[:, 1], i[:, 2]
    a = perm[x] + y
    b = perm[x + 1] + y
    aa, ab, ba, bb = perm[a] + z, perm[a + 1] + z, perm[b] + z, perm[b + 1] + z
    # corner order (x fastest): 000, 100, 010, 110, 001, 101, 011, 111
    h = perm[np.stack([aa, ba, ab, bb, aa + 1, ba + 1, ab + 1, bb + 1])] & 15  # (8, m)
    d = f[None, :, :] - _CORNERS[:, None, :]  # (8, m, 3)
    g = _GX[h] * d[..., 0] + _GY[h] * d[..., 1] + _GZ[h] * d[..., 2]

    u = f * f * f * (f * (f * 6 - 15) + 10)
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    x00 = g[0] + ux * (g[1] - g[0])
    x10 = g[2] + ux * (g[3] - g[2])
    x01 = g[4] + ux * (g[5] - g[4])
    x11 = g[6] + ux * (g[7] - g[6])
    y0 = x00 + uy * (x10 - x00)
    y1 = x01 + uy * (x11 - x01)
    return y0 + uz * (y1 - y0)


@lru_cache(maxsize=1)
def _compiled():
    """The numba kernel of :func:`octave_noise` (:func:`_octaves_compiled`, compiled at
    first use, :func:`inspectsdk._jit.compiled`); None where numba is not installed."""
    try:
        return compiled(_octaves_compiled)
    except ImportError:
        return None


def _octaves_compiled(points, cut, freq, shifts, perms, gx, gy, gz):  # compiled by _compiled
    """:func:`octave_noise` point by point, for each run of points ``cut[r]:cut[r + 1]``
    with its own tables ``shifts[r]`` (k, 3) and ``perms[r]``: numpy's float64 lattice
    coordinates, then each float32 operation of :func:`perlin3_numpy` in numpy's order.
    Flat float32 out: run r's (k, its length) values, C order, from ``k * cut[r]``. The
    table is indexed unsigned (its entries and indices are >= 0): no negative-index wrap
    to test."""
    k = freq.shape[0]
    out = np.empty(k * points.shape[0], np.float32)
    six, fifteen, ten = np.float32(6), np.float32(15), np.float32(10)
    one, mask, low = np.uint32(1), np.uint32(255), np.uint32(15)
    for r in range(cut.shape[0] - 1):
        p = perms[r].view(np.uint32)
        n0, m = cut[r], cut[r + 1] - cut[r]
        for o in range(k):
            f, sx, sy, sz = freq[o], shifts[r, o, 0], shifts[r, o, 1], shifts[r, o, 2]
            for n in range(m):
                q = n0 + n
                px, py, pz = points[q, 0] * f + sx, points[q, 1] * f + sy, points[q, 2] * f + sz
                cx, cy, cz = np.floor(px), np.floor(py), np.floor(pz)
                fx, fy, fz = np.float32(px - cx), np.float32(py - cy), np.float32(pz - cz)
                x = np.uint32(np.int32(cx)) & mask
                y = np.uint32(np.int32(cy)) & mask
                z = np.uint32(np.int32(cz)) & mask
                a = p[x] + y
                b = p[x + one] + y
                aa, ab, ba, bb = p[a] + z, p[a + one] + z, p[b] + z, p[b + one] + z
                # the 8 corners, x fastest (numpy's order): gradient · offset
                ex, ey, ez = fx - np.float32(1), fy - np.float32(1), fz - np.float32(1)
                h = p[aa] & low
                g0 = gx[h] * fx + gy[h] * fy + gz[h] * fz
                h = p[ba] & low
                g1 = gx[h] * ex + gy[h] * fy + gz[h] * fz
                h = p[ab] & low
                g2 = gx[h] * fx + gy[h] * ey + gz[h] * fz
                h = p[bb] & low
                g3 = gx[h] * ex + gy[h] * ey + gz[h] * fz
                h = p[aa + one] & low
                g4 = gx[h] * fx + gy[h] * fy + gz[h] * ez
                h = p[ba + one] & low
                g5 = gx[h] * ex + gy[h] * fy + gz[h] * ez
                h = p[ab + one] & low
                g6 = gx[h] * fx + gy[h] * ey + gz[h] * ez
                h = p[bb + one] & low
                g7 = gx[h] * ex + gy[h] * ey + gz[h] * ez
                ux = fx * fx * fx * (fx * (fx * six - fifteen) + ten)
                uy = fy * fy * fy * (fy * (fy * six - fifteen) + ten)
                uz = fz * fz * fz * (fz * (fz * six - fifteen) + ten)
                x00 = g0 + ux * (g1 - g0)
                x10 = g2 + ux * (g3 - g2)
                x01 = g4 + ux * (g5 - g4)
                x11 = g6 + ux * (g7 - g6)
                y0 = x00 + uy * (x10 - x00)
                y1 = x01 + uy * (x11 - x01)
                out[k * n0 + o * m + n] = y0 + uz * (y1 - y0)
    return out


def speckle(
    points: np.ndarray,
    amplitude_m: float,
    correlation_m: float,
    octaves: int = 4,
    persistence: float = 0.5,
    seed: int = 0,
) -> np.ndarray:
    """(m,) speckle depth offsets [m] at (m, 3) surface points [m]: fBm of Perlin noise.

    The sum of octaves is normalised by the sum of their weights, so its peak is about
    ``amplitude_m``; the finest octave's features are ``correlation_m / 2**(octaves-1)``.
    """
    if amplitude_m == 0 or len(points) == 0:
        return np.zeros(len(points))
    perm, shifts = _tables(seed, octaves)
    freq, w, w_sum = _octave_weights(octaves, correlation_m, persistence)
    values = octave_noise(points, freq, shifts, perm)
    return amplitude_m * (w @ values) / w_sum


def speckle_rows(
    points: np.ndarray,
    cut: np.ndarray,
    amplitude_m: float,
    correlation_m: float,
    octaves: int,
    persistence: float,
    seeds: np.ndarray,
) -> np.ndarray:
    """(m,) :func:`speckle` of each run of (m, 3) ``points`` ``cut[r]:cut[r + 1]`` under
    its own ``seeds[r]``, to the bit: the Perlin octaves of all runs in one compiled call."""
    out = np.zeros(len(points))
    if amplitude_m == 0 or len(points) == 0:
        return out
    kernel = _compiled()
    bounds = list(itertools.pairwise(np.asarray(cut).tolist()))
    if kernel is None:
        for (a, b), seed in zip(bounds, np.asarray(seeds).tolist(), strict=True):
            out[a:b] = speckle(points[a:b], amplitude_m, correlation_m, octaves, persistence, seed)
        return out
    tables = [_tables(int(seed), octaves) for seed in seeds]
    freq, w, w_sum = _octave_weights(octaves, correlation_m, persistence)
    flat = kernel(
        np.ascontiguousarray(points, dtype=np.float64),
        np.asarray(cut, dtype=np.int64),
        freq,
        np.stack([t[1] for t in tables]),
        np.stack([t[0] for t in tables]),
        _GX,
        _GY,
        _GZ,
    )
    for a, b in bounds:
        if b > a:  # each run's octaves summed as speckle sums them
            values = flat[octaves * a : octaves * b].reshape(octaves, b - a)
            out[a:b] = amplitude_m * (w @ values) / w_sum
    return out


@lru_cache(maxsize=8)
def _octave_weights(octaves: int, correlation_m: float, persistence: float):
    """Each octave's frequency [1/m] and float32 weight, and the weights' sum."""
    freq = 2.0 ** np.arange(octaves) / correlation_m
    w = persistence ** np.arange(octaves, dtype=np.float32)
    freq.setflags(write=False)
    w.setflags(write=False)
    return freq, w, w.sum()


@lru_cache(maxsize=32)
def _tables(seed: int, octaves: int) -> tuple[np.ndarray, np.ndarray]:
    """The permutation table and the per-octave lattice shifts of a seed."""
    shifts = np.random.default_rng([seed, 1]).uniform(0, 256, size=(octaves, 3))
    perm = permutation(seed)
    perm.setflags(write=False)
    shifts.setflags(write=False)
    return perm, shifts


# numpy's SeedSequence (O'Neill's seed_seq hashing, pool of 4 words) and PCG64's seeding
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R, _M32 = 0xCA01F9DD, 0x4973F715, 0xFFFFFFFF
_PCG_MULT, _M128 = 0x2360ED051FC65DA44385DF649FCCF645, (1 << 128) - 1


def _seed_words(words):  # compiled by gaussian_rows
    """(r, 8) uint32: ``SeedSequence(row).generate_state(4, np.uint64)`` of each row of
    ``words`` (r, n) — n entropy words a row — as uint32 words."""
    r, n = words.shape
    out = np.empty((r, 8), np.uint32)
    pool = np.empty(4, np.uint64)
    for row in range(r):
        hc = np.uint64(_INIT_A)
        for i in range(4):
            v = np.uint64(words[row, i]) if i < n else np.uint64(0)
            v ^= hc
            hc = (hc * np.uint64(_MULT_A)) & np.uint64(_M32)
            v = (v * hc) & np.uint64(_M32)
            pool[i] = v ^ (v >> np.uint64(16))
        for i_src in range(max(n, 4)):
            for i_dst in range(4):
                if i_src < 4 and i_src == i_dst:
                    continue
                v = pool[i_src] if i_src < 4 else np.uint64(words[row, i_src])
                v ^= hc
                hc = (hc * np.uint64(_MULT_A)) & np.uint64(_M32)
                v = (v * hc) & np.uint64(_M32)
                v ^= v >> np.uint64(16)
                # MIX_L x - MIX_R y (mod 2**32), kept non-negative in uint64
                m = (
                    np.uint64(_MIX_L) * pool[i_dst] + (np.uint64(1 << 32) - v) * np.uint64(_MIX_R)
                ) & np.uint64(_M32)
                pool[i_dst] = m ^ (m >> np.uint64(16))
        hb = np.uint64(_INIT_B)
        for i in range(8):
            v = pool[i % 4] ^ hb
            hb = (hb * np.uint64(_MULT_B)) & np.uint64(_M32)
            v = (v * hb) & np.uint64(_M32)
            out[row, i] = np.uint32(v ^ (v >> np.uint64(16)))
    return out


#: each thread's generator of :func:`gaussian_rows`, set to each row's state in turn
_LOCAL = threading.local()


def gaussian_rows(keys: np.ndarray, sigma: float, sizes) -> list[np.ndarray]:
    """Each row's ``np.random.default_rng(list(keys[r])).normal(0, sigma, sizes[r])``, to
    the bit, for (r, n) integer ``keys`` in [0, 2**32): the seed hashing of all rows in one
    compiled call and one generator set to each row's seeded state, instead of a generator
    built a row (≈ 25 µs)."""
    keys = np.asarray(keys)
    words = None
    if keys.ndim == 2 and keys.size and keys.min() >= 0 and keys.max() <= _M32:
        try:
            words = compiled(_seed_words)(np.ascontiguousarray(keys, dtype=np.uint32))
        except ImportError:  # numba
            pass
    if words is None:
        return [
            np.random.default_rng([int(v) for v in k]).normal(0.0, sigma, m)
            for k, m in zip(keys, sizes, strict=True)
        ]
    if not hasattr(_LOCAL, "gen"):
        _LOCAL.gen = np.random.Generator(np.random.PCG64(0))
    gen = _LOCAL.gen
    bits = gen.bit_generator
    out = []
    for w, m in zip(words.view(np.uint64).tolist(), sizes, strict=True):
        inc = (((w[2] << 64) | w[3]) << 1 | 1) & _M128
        # PCG's seeding: from state 0 one step (to inc), the seed added, one step
        state = (((inc + ((w[0] << 64) | w[1])) & _M128) * _PCG_MULT + inc) & _M128
        bits.state = {
            "bit_generator": "PCG64",
            "state": {"state": state, "inc": inc},
            "has_uint32": 0,
            "uinteger": 0,
        }
        out.append(gen.normal(0.0, sigma, m))
    return out
