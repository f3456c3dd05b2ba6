"""The built-in ray caster: Intel Embree through embreex, refined to float64."""

from __future__ import annotations

import numpy as np
import trimesh


class EmbreeCaster:
    """Embree (float32) BVH queries; hit distances are re-solved exactly in float64 against
    the hit face's plane, so points are exact to ~1e-12 m on the mesh."""

    name = "embree"

    def __init__(self, mesh: trimesh.Trimesh):
        from embreex import mesh_construction, rtcore_scene

        # centre the float32 copy on the part for the best precision
        self._offset = np.asarray(mesh.bounds, dtype=np.float64).mean(axis=0)
        self._scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(
            scene=self._scene,
            vertices=(np.asarray(mesh.vertices) - self._offset).astype(np.float32),
            indices=np.asarray(mesh.faces, dtype=np.int32),
        )
        self._v0 = np.ascontiguousarray(mesh.triangles[:, 0, :], dtype=np.float64)
        self._normals = np.ascontiguousarray(mesh.face_normals, dtype=np.float64)

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        face = self._scene.run(
            (o - self._offset).astype(np.float32), d.astype(np.float32)
        ).astype(np.int64)
        hit = np.flatnonzero(face >= 0)
        t = np.full(len(o), np.inf)
        normal = np.full((len(o), 3), np.nan)
        if hit.size:
            fh = face[hit]
            n = self._normals[fh]
            oh, dh = o[hit], d[hit]
            denom = np.einsum("ij,ij->i", n, dh)
            num = np.einsum("ij,ij->i", n, self._v0[fh] - oh)
            with np.errstate(divide="ignore", invalid="ignore"):
                th = num / denom
            # grazing hits where the plane solve is ill-posed keep Embree's answer
            bad = ~np.isfinite(th) | (th < 0)
            if bad.any():
                th[bad] = self._scene.run(
                    (oh[bad] - self._offset).astype(np.float32),
                    dh[bad].astype(np.float32),
                    query="DISTANCE",
                )
            t[hit] = th
            normal[hit] = n
        return t, face, normal

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray
    ) -> np.ndarray:
        if len(origins) == 0:
            return np.zeros(0, dtype=bool)
        res = self._scene.run(
            (np.asarray(origins, dtype=np.float64) - self._offset).astype(np.float32),
            np.asarray(directions, dtype=np.float32),
            dists=np.asarray(max_distance, dtype=np.float32),
            query="OCCLUDED",
        )
        return np.asarray(res) != -1
