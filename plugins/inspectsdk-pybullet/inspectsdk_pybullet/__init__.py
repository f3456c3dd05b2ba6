"""PyBullet ray-cast backend for inspectsdk: ``simulate_profiles(..., backend="pybullet")``.

Each mesh goes into its own DIRECT-mode physics client as a static concave triangle mesh;
queries use ``rayTestBatch`` in batches of at most 16 384 rays. PyBullet does not report which
triangle a ray hit, so ``face`` is -1 and normals are Bullet's hit normals (the triangle's,
facing the ray's origin side).
"""

from __future__ import annotations

import numpy as np
import trimesh

__all__ = ["MAX_RAYS_PER_CALL", "PyBulletCaster"]

#: Rays per ``rayTestBatch`` call. PyBullet documents 16 384 as its limit, but a batch of
#: 16 384 rays returns only 16 383 results (PyBullet 3.2.7), so we stay one below.
MAX_RAYS_PER_CALL = 16383
#: Faces per PyBullet collision shape (PyBullet limits the vertices of one shape).
FACES_PER_SHAPE = 20000


class PyBulletCaster:
    """:class:`inspectsdk.simulate.RayCaster` on PyBullet's ``rayTestBatch``."""

    name = "pybullet"
    #: One physics client serves all queries: no concurrent calls.
    thread_safe = False

    def __init__(self, mesh: trimesh.Trimesh):
        import pybullet

        self._pb = pybullet
        self._client = pybullet.connect(pybullet.DIRECT)
        self._offset = np.asarray(mesh.bounds, dtype=np.float64).mean(axis=0)
        self._reach = float(np.linalg.norm(mesh.extents)) + 1.0
        vertices = np.asarray(mesh.vertices) - self._offset
        faces = np.asarray(mesh.faces, dtype=np.int64)
        # PyBullet caps the vertices of one shape: split big meshes into several bodies
        for f0 in range(0, len(faces), FACES_PER_SHAPE):
            part_faces = faces[f0 : f0 + FACES_PER_SHAPE]
            used, local = np.unique(part_faces, return_inverse=True)
            shape = pybullet.createCollisionShape(
                pybullet.GEOM_MESH,
                vertices=vertices[used].tolist(),
                indices=local.ravel().tolist(),
                flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=self._client,
            )
            if shape < 0:
                raise RuntimeError("PyBullet could not build a collision shape from the mesh")
            pybullet.createMultiBody(
                baseMass=0, baseCollisionShapeIndex=shape, physicsClientId=self._client
            )

    def __del__(self) -> None:
        try:
            self._pb.disconnect(physicsClientId=self._client)
        except Exception:  # interpreter shutdown, or already disconnected
            pass

    def _cast(self, origins: np.ndarray, ends: np.ndarray):
        n = len(origins)
        frac = np.full(n, np.inf)
        normal = np.full((n, 3), np.nan)
        o = origins - self._offset
        e = ends - self._offset
        for i in range(0, n, MAX_RAYS_PER_CALL):
            res = self._pb.rayTestBatch(  # numpy rows: PyBullet reads them without lists
                o[i : i + MAX_RAYS_PER_CALL],
                e[i : i + MAX_RAYS_PER_CALL],
                numThreads=0,
                physicsClientId=self._client,
            )
            if len(res) != min(MAX_RAYS_PER_CALL, n - i):
                raise RuntimeError(
                    f"PyBullet rayTestBatch returned {len(res)} results for "
                    f"{min(MAX_RAYS_PER_CALL, n - i)} rays"
                )
            hit = np.fromiter((r[0] >= 0 for r in res), dtype=bool, count=len(res))
            idx = i + np.flatnonzero(hit)
            hits = [r for r in res if r[0] >= 0]
            if hits:
                frac[idx] = [r[2] for r in hits]
                normal[idx] = [r[4] for r in hits]
        return frac, normal

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        length = np.linalg.norm(o - self._offset, axis=1) + self._reach
        frac, normal = self._cast(o, o + d * length[:, None])
        t = frac * length
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        return t, np.full(len(o), -1, dtype=np.int64), normal

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray
    ) -> np.ndarray:
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        frac, _ = self._cast(o, o + d * np.asarray(max_distance, dtype=np.float64)[:, None])
        return np.isfinite(frac)
