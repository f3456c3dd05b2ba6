"""Profile assembly: docs/method.md §4, batched over many sensor poses."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import trimesh

from .._jit import compiled
from ..errors import PoseError
from ..sensor import SensorSpec
from ._kernels import move_along_rays, profile_rays
from .embree import EmbreeCaster, first_hit_runs, occluded_runs
from .noise import gaussian_rows, speckle, speckle_rows
from .raycaster import RayCaster, get_raycaster

#: Poses per work chunk; noise is drawn per chunk, so results do not depend on threading.
CHUNK_POSES = 32
#: Start the camera ray this far off the surface [m] (Embree works in float32).
_CAMERA_RAY_EPS_M = 2e-6


@dataclass(frozen=True)
class Profiles:
    """Simulated profiles, one row per sensor pose, N = ``sensor.n_points`` columns.

    Attributes:
        T_part_sensor: (n, 4, 4) the sensor poses.
        depth: (n, N) float depth z_s of each ray's point [m], NaN where the ray missed.
        points: (n, N, 3) float points in the part frame [m], NaN where the ray missed.
        normals: (n, N, 3) float unit surface normals in the part frame, NaN on misses.
        face_ids: (n, N) int face hit, -1 on a miss or where the backend cannot tell.
        valid: (n, N) bool the sensor reports this point (docs/method.md §4.3).
    """

    T_part_sensor: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    face_ids: np.ndarray
    valid: np.ndarray

    def __len__(self) -> int:
        return len(self.depth)


def check_poses(T: np.ndarray, name: str = "T_part_sensor") -> np.ndarray:
    """(n, 4, 4) float poses, or a :class:`PoseError` saying what is wrong with them."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise PoseError(name, f"must be (n, 4, 4) or (4, 4) homogeneous transforms, got {T.shape}")
    bad = ~np.isfinite(T).all(axis=(1, 2))
    if bad.any():
        raise PoseError(name, f"poses {np.flatnonzero(bad)[:5].tolist()} hold NaN or inf")
    R = T[:, :3, :3]
    err = np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > 1e-6) | (det < 0) | (np.abs(T[:, 3] - [0, 0, 0, 1]).max(axis=1) > 1e-12)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise PoseError(
            name, f"pose {i} is not a rigid transform (|RRᵀ - I| = {err[i]:.2g}, det {det[i]:.3g})"
        )
    return T


def simulate_profiles(
    part: trimesh.Trimesh,
    T_part_sensor: np.ndarray,
    sensor: SensorSpec | None = None,
    backend: str | RayCaster = "embree",
    noise: bool = False,
    seed: int = 0,
    threads: int | None = None,
    noise_stream: int = 0,
) -> Profiles:
    """Simulate one laser profile per sensor pose.

    Args:
        part: The part mesh, in metres.
        T_part_sensor: (n, 4, 4) or (4, 4) sensor poses in the part frame.
        sensor: The sensor; ``SensorSpec()`` by default.
        backend: Ray-caster name ("embree" built in, "pybullet" through its plugin) or
            a :class:`RayCaster`.
        noise: Add Gaussian depth noise and Perlin speckle (valid points only).
        seed: Seed of the noise. The same seed and poses give the same profiles. The speckle
            pattern is a property of the surface: it depends on the seed only.
        threads: Worker threads; all cores by default.
        noise_stream: Draw the Gaussian depth noise from another stream of the same seed
            (repeated scans of one surface: same speckle, fresh Gaussian noise).

    Returns:
        :class:`Profiles` for the n poses.
    """
    sensor = sensor or SensorSpec()
    T = check_poses(T_part_sensor)
    return _simulate(get_raycaster(part, backend), T, sensor, noise, seed, threads, noise_stream)


class RowCasters:
    """One ray caster per profile row, for n scans of n parts simulated in one call
    (:meth:`inspectsdk.scan.BatchScan.stack`): the rays of row r are cast on
    ``casters[r]``, each run of rows that share a caster in one query."""

    thread_safe = False

    def __init__(self, casters: Sequence[RayCaster]):
        self.casters = list(casters)
        # each row's first row with the same caster: runs of equal keys share a query
        first: dict[int, int] = {}
        self._key = np.array([first.setdefault(id(c), r) for r, c in enumerate(self.casters)])

    def _runs(self, rows: np.ndarray) -> list[tuple[int, int, RayCaster]]:
        """(start, stop, caster) over the rays, ``rows`` (ascending) the row of each."""
        if len(rows) == 0:
            return []
        key = self._key[rows]
        cut = np.concatenate([[0], np.flatnonzero(key[1:] != key[:-1]) + 1, [len(rows)]])
        return [(int(a), int(b), self.casters[rows[a]]) for a, b in itertools.pairwise(cut)]

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray, rows: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`RayCaster.first_hit` of each ray on the caster of its row."""
        runs = self._runs(rows)
        embree = _embree_runs(runs)
        if embree is not None:
            return first_hit_runs(embree[0], origins, directions, embree[1])
        hits = [c.first_hit(origins[a:b], directions[a:b]) for a, b, c in runs]
        if not hits:
            return np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        t, face, normal = zip(*hits, strict=True)
        return np.concatenate(t), np.concatenate(face), np.concatenate(normal)

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray, rows
    ) -> np.ndarray:
        """:meth:`RayCaster.occluded` of each ray on the caster of its row."""
        runs = self._runs(rows)
        embree = _embree_runs(runs)
        if embree is not None:
            return occluded_runs(embree[0], origins, directions, max_distance, embree[1])
        out = np.zeros(len(rows), dtype=bool)
        for a, b, c in runs:
            out[a:b] = c.occluded(origins[a:b], directions[a:b], max_distance[a:b])
        return out


def _embree_runs(runs) -> tuple[list[EmbreeCaster], np.ndarray] | None:
    """The casters of ``runs`` and the runs' bounds where every caster is the built-in
    Embree one (queried together, :func:`~inspectsdk.simulate.embree.first_hit_runs`)."""
    casters = [c for _, _, c in runs]
    if not casters or not all(type(c) is EmbreeCaster for c in casters):
        return None
    return casters, np.array([a for a, _, _ in runs] + [runs[-1][1]])


def first_hit_by_row(
    caster: RayCaster | RowCasters,
    origins: np.ndarray,
    directions: np.ndarray,
    per_row: int,
    row0: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`RayCaster.first_hit` of rays laid out ``per_row`` to a profile row, the first
    row ``row0``: with :class:`RowCasters`, each row's rays on its own caster."""
    if isinstance(caster, RowCasters):
        rows = np.arange(row0, row0 + len(origins) // per_row).repeat(per_row)
        return caster.first_hit(origins, directions, rows)
    return caster.first_hit(origins, directions)


def _simulate(
    caster: RayCaster | RowCasters,
    T: np.ndarray,
    sensor: SensorSpec,
    noise: bool,
    seed: int | np.ndarray,
    threads: int | None,
    noise_stream: int | np.ndarray,
) -> Profiles:
    """:func:`simulate_profiles` on checked (n, 4, 4) poses and a ready caster (the
    planner's inner loop builds its poses itself and calls this once per step).

    With :class:`RowCasters`, ``seed`` and ``noise_stream`` are (n,) arrays: each row is
    simulated, noise included, as it would be alone, as the only pose of a call with its
    seed and stream."""
    n, N = len(T), sensor.n_points
    out = Profiles(
        T_part_sensor=T,
        depth=np.empty((n, N)),
        points=np.empty((n, N, 3)),
        normals=np.empty((n, N, 3)),
        face_ids=np.empty((n, N), dtype=np.int64),
        valid=np.empty((n, N), dtype=bool),
    )
    chunks = [(i, min(i + CHUNK_POSES, n)) for i in range(0, n, CHUNK_POSES)]
    work = _ChunkWork(caster, sensor, T, out, noise, seed, noise_stream)
    threads = threads or min(os.cpu_count() or 1, len(chunks))
    if not getattr(caster, "thread_safe", False):
        threads = 1
    if threads <= 1 or len(chunks) == 1:
        for c in chunks:
            work(c)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(work, chunks))
    return out


class _ChunkWork:
    def __init__(
        self,
        caster: RayCaster | RowCasters,
        sensor: SensorSpec,
        T: np.ndarray,
        out: Profiles,
        noise: bool,
        seed: int | np.ndarray,
        stream: int | np.ndarray = 0,
    ):
        self.caster, self.sensor, self.T, self.out = caster, sensor, T, out
        self.noise, self.seed, self.stream = noise, seed, stream
        self.cos_max = math.cos(sensor.max_incidence_rad)
        self.ds_z = np.ascontiguousarray(sensor.ray_directions_sensor[:, 2])

    def __call__(self, chunk: tuple[int, int]) -> None:
        i0, i1 = chunk
        s, T, out = self.sensor, self.T[i0:i1], self.out
        m, N = i1 - i0, s.n_points
        ds = s.ray_directions_sensor  # (N, 3)
        R, o = T[:, :3, :3], T[:, :3, 3]
        d = (ds @ R.transpose(0, 2, 1)).reshape(-1, 3)
        orig = np.repeat(o, N, axis=0)
        t, face, normal = first_hit_by_row(self.caster, orig, d, N, i0)
        cam = o + R @ s.camera_position_sensor  # (m, 3)
        depth, p, idx, c_o, c_u, c_len = compiled(profile_rays)(
            np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(o), d,
            np.ascontiguousarray(normal, dtype=np.float64), self.ds_z, cam, N, s.depth_min_m,
            s.depth_max_m, self.cos_max, _CAMERA_RAY_EPS_M,
        )  # fmt: skip
        if isinstance(self.caster, RowCasters):
            blocked = self.caster.occluded(c_o, c_u, c_len, i0 + idx // N)
        else:
            blocked = self.caster.occluded(c_o, c_u, c_len)
        valid = np.zeros(m * N, dtype=bool)
        valid[idx[~blocked]] = True
        if self.noise:
            vi = np.flatnonzero(valid)
            if isinstance(self.caster, RowCasters):
                # each row's noise as the only pose of its own call
                cut = np.searchsorted(vi, np.arange(m + 1) * N)
                seeds, streams = np.asarray(self.seed), np.asarray(self.stream)
                rows = np.flatnonzero(cut[1:] > cut[:-1])
                keys = np.stack([seeds[i0 + rows], streams[i0 + rows], np.zeros_like(rows)], axis=1)
                sizes = cut[rows + 1] - cut[rows]
                # the Gaussian draws of stream [seed, stream, 0] of each row: _noise's
                gauss = gaussian_rows(keys, s.depth_noise_sigma_m, sizes)
                dz = speckle_rows(
                    p[vi],
                    cut,
                    s.speckle_amplitude_m,
                    s.speckle_correlation_m,
                    s.speckle_octaves,
                    s.speckle_persistence,
                    seeds[i0:i1],
                )
                if gauss:  # the rows with points, in order: all of vi
                    dz += np.concatenate(gauss)
            else:
                dz = self._noise(p[vi], self.seed, self.stream, i0)
            # the measured point moves along its laser ray
            compiled(move_along_rays)(depth, p, d, vi, dz, self.ds_z, N)
        out.depth[i0:i1] = depth.reshape(m, N)
        out.points[i0:i1] = p.reshape(m, N, 3)
        out.normals[i0:i1] = normal.reshape(m, N, 3)
        out.face_ids[i0:i1] = face.reshape(m, N)
        out.valid[i0:i1] = valid.reshape(m, N)

    def _noise(self, points: np.ndarray, seed, stream, key: int) -> np.ndarray:
        """Depth offsets [m] of the points of one chunk: Gaussian draws of the stream
        ``[seed, stream, key]``, plus the seed's speckle."""
        s = self.sensor
        rng = np.random.default_rng([seed, stream, key])
        return rng.normal(0.0, s.depth_noise_sigma_m, len(points)) + self._speckle(points, seed)

    def _speckle(self, points: np.ndarray, seed) -> np.ndarray:
        s = self.sensor
        return speckle(
            points,
            s.speckle_amplitude_m,
            s.speckle_correlation_m,
            s.speckle_octaves,
            s.speckle_persistence,
            seed,
        )
