"""The ray-caster protocol that simulator backends implement, and lookup by name."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import trimesh

from .. import _plugins

GROUP = "inspectsdk.simulators"


@runtime_checkable
class RayCaster(Protocol):
    """Nearest-hit and occlusion queries against one mesh, in the mesh's frame [m].

    Implementations are constructed as ``Backend(mesh)`` and registered in the
    ``inspectsdk.simulators`` entry-point group.
    """

    name: str
    #: Whether first_hit and occluded may run concurrently from several threads.
    thread_safe: bool

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest hit of each ray.

        Args:
            origins: (m, 3) float ray origins.
            directions: (m, 3) float unit directions.

        Returns:
            (t, face, normal): t (m,) float, the distance to the hit, inf where the ray
            misses; face (m,) int, the index of the face hit, -1 where the ray misses or
            the backend cannot tell; normal (m, 3) float, the unit normal of the surface
            hit (the mesh's outward face normal where known), NaN where the ray misses.
        """
        ...

    def occluded(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray
    ) -> np.ndarray:
        """(m,) bool: whether each ray hits anything before ``max_distance`` (m,)."""
        ...


def get_raycaster(mesh: trimesh.Trimesh, backend: str | RayCaster = "embree") -> RayCaster:
    """The ray caster of ``backend`` for ``mesh``, built once per mesh and cached on it.

    Args:
        backend: A registered backend name ("embree", or "pybullet" with its plugin
            installed), or a ready :class:`RayCaster`.
    """
    if not isinstance(backend, str):
        return backend
    key = f"inspectsdk_raycaster_{backend}"
    # trimesh's cache is dropped whenever the mesh's vertices or faces change
    caster = mesh._cache[key] if key in mesh._cache else None
    if caster is None:
        caster = _plugins.load(GROUP, backend)(mesh)
        mesh._cache[key] = caster
    return caster
