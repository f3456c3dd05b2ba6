"""Sensor noise: Gaussian depth noise and Perlin-fBm speckle sampled on the surface.

The speckle follows Roos-Hoefgeest et al. (Sensors 2023): gradient (Perlin) noise evaluated at
the measured point's surface coordinates, so neighbouring points share it (spatially correlated).
"""

from __future__ import annotations

import numpy as np

# Perlin's 12 edge gradients, padded to 16 for a cheap `& 15` lookup
_GRAD = np.array(
    [[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0], [1, 0, 1], [-1, 0, 1], [1, 0, -1],
     [-1, 0, -1], [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1], [1, 1, 0], [-1, 1, 0],
     [0, -1, 1], [0, -1, -1]],
    dtype=np.float64,
)


def permutation(seed: int) -> np.ndarray:
    """(512,) int: Perlin's doubled permutation table, drawn from ``seed``."""
    p = np.random.default_rng(seed).permutation(256)
    return np.concatenate([p, p])


def perlin3(points: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """Improved Perlin noise (Perlin 2002) at (m, 3) points; values in about [-1, 1]."""
    cell = np.floor(points)
    f = points - cell
    i = cell.astype(np.int64) & 255
    u = f * f * f * (f * (f * 6 - 15) + 10)
    x, y, z = i[:, 0], i[:, 1], i[:, 2]
    a = perm[x] + y
    b = perm[x + 1] + y
    hashes = {
        (0, 0, 0): perm[perm[a] + z], (1, 0, 0): perm[perm[b] + z],
        (0, 1, 0): perm[perm[a + 1] + z], (1, 1, 0): perm[perm[b + 1] + z],
        (0, 0, 1): perm[perm[a] + z + 1], (1, 0, 1): perm[perm[b] + z + 1],
        (0, 1, 1): perm[perm[a + 1] + z + 1], (1, 1, 1): perm[perm[b + 1] + z + 1],
    }

    def dot(corner: tuple[int, int, int]) -> np.ndarray:
        g = _GRAD[hashes[corner] & 15]
        return np.einsum("ij,ij->i", g, f - np.asarray(corner, dtype=np.float64))

    def lerp(t: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return lo + t * (hi - lo)

    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    x00 = lerp(ux, dot((0, 0, 0)), dot((1, 0, 0)))
    x10 = lerp(ux, dot((0, 1, 0)), dot((1, 1, 0)))
    x01 = lerp(ux, dot((0, 0, 1)), dot((1, 0, 1)))
    x11 = lerp(ux, dot((0, 1, 1)), dot((1, 1, 1)))
    return lerp(uz, lerp(uy, x00, x10), lerp(uy, x01, x11))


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
    perm = permutation(seed)
    shifts = np.random.default_rng([seed, 1]).uniform(0, 256, size=(octaves, 3))
    total = np.zeros(len(points))
    weight = 0.0
    for k in range(octaves):
        w = persistence**k
        total += w * perlin3(points * (2.0**k / correlation_m) + shifts[k], perm)
        weight += w
    return amplitude_m * total / weight
