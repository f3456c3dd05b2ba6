"""The built-in ray caster: Intel Embree through embreex, refined to float64."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from .._jit import compiled
from ._kernels import plane_hits, to_float32_runs


class EmbreeCaster:
    """Embree (float32) BVH queries; hit distances are re-solved exactly in float64 against
    the hit face's plane, so points are exact to ~1e-12 m on the mesh."""

    name = "embree"
    thread_safe = True

    def __init__(self, mesh: trimesh.Trimesh):
        # centre the float32 copy on the part for the best precision
        self._offset = np.asarray(mesh.bounds, dtype=np.float64).mean(axis=0)
        self._vertices = (np.asarray(mesh.vertices) - self._offset).astype(np.float32)
        self._faces = np.asarray(mesh.faces, dtype=np.int32)
        self._normals = np.ascontiguousarray(mesh.face_normals, dtype=np.float64)
        # each face's plane: n·x = c
        self._plane_c = np.einsum("ij,ij->i", self._normals, mesh.triangles[:, 0, :])
        self._build()

    def _build(self) -> None:
        from embreex import mesh_construction, rtcore_scene

        self._scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(
            scene=self._scene, vertices=self._vertices, indices=self._faces
        )

    # pickled as its arrays (a worker process sets up a scan, :mod:`inspectsdk.rl.vec`);
    # the scene is built again from them
    def __getstate__(self) -> dict:
        return {k: v for k, v in vars(self).items() if k != "_scene"}

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self._build()

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return first_hit_runs([self], origins, directions, _one_run(origins))

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray
    ) -> np.ndarray:
        return occluded_runs([self], origins, directions, max_distance, _one_run(origins))


def _one_run(origins: np.ndarray) -> np.ndarray:
    """The bounds of one run over all of ``origins``' rays."""
    return np.array([0, np.size(origins) // 3])


def first_hit_runs(
    casters: Sequence[EmbreeCaster], origins: np.ndarray, directions: np.ndarray, cut: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`~inspectsdk.simulate.RayCaster.first_hit` of each run of rays
    ``cut[j]:cut[j + 1]`` on ``casters[j]`` (the rays converted to float32 in one call):
    Embree's hit face, its distance solved again in float64 against that face's plane."""
    o = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    offsets = np.array([c._offset for c in casters])
    o32 = compiled(to_float32_runs)(o, offsets, cut)
    d32 = d.astype(np.float32)
    m = len(o)
    t, face, n = np.empty(m), np.empty(m, dtype=np.int64), np.empty((m, 3))
    solve = compiled(plane_hits)
    for c, a, b in zip(casters, cut[:-1].tolist(), cut[1:].tolist(), strict=True):
        face[a:b] = c._scene.run(o32[a:b], d32[a:b])
        t[a:b], n[a:b] = solve(face[a:b], o[a:b], d[a:b], c._normals, c._plane_c)
    # grazing hits where the plane solve is ill-posed keep Embree's own distance
    bad = (face >= 0) & ~(t >= 0)
    if bad.any():
        for c, a, b in zip(casters, cut[:-1].tolist(), cut[1:].tolist(), strict=True):
            k = a + np.flatnonzero(bad[a:b])
            if k.size:
                t[k] = c._scene.run(o32[k], d32[k], query="DISTANCE")
    return t, face, n


def occluded_runs(
    casters: Sequence[EmbreeCaster],
    origins: np.ndarray,
    directions: np.ndarray,
    max_distance: np.ndarray,
    cut: np.ndarray,
) -> np.ndarray:
    """:meth:`~inspectsdk.simulate.RayCaster.occluded` of each run of rays
    ``cut[j]:cut[j + 1]`` on ``casters[j]``."""
    o = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    o32 = compiled(to_float32_runs)(o, np.array([c._offset for c in casters]), cut)
    d32 = np.asarray(directions, dtype=np.float32)
    dist = np.asarray(max_distance, dtype=np.float32)
    out = np.zeros(len(o), dtype=bool)
    for c, a, b in zip(casters, cut[:-1].tolist(), cut[1:].tolist(), strict=True):
        if b > a:
            res = c._scene.run(o32[a:b], d32[a:b], dists=dist[a:b], query="OCCLUDED")
            out[a:b] = np.asarray(res) != -1
    return out
