"""Part meshes: loading, units and validation.

A :class:`Part` is a :class:`trimesh.Trimesh` in metres that passed :func:`validate_mesh`.
"""

from __future__ import annotations

import logging
import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from .errors import (
    DegenerateMeshError,
    EmptyMeshError,
    MeshError,
    NonFiniteMeshError,
    NotWatertightWarning,
    UnitsWarning,
    UnsupportedFormatError,
)

log = logging.getLogger(__name__)

#: Length of one file unit in metres.
UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "in": 0.0254, "ft": 0.3048}
#: Formats read by :func:`load_part`.
FORMATS = ("stl", "obj", "ply")
#: Largest and smallest plausible part extents [m]; outside, a UnitsWarning names likely units.
PLAUSIBLE_EXTENT_M = (1e-3, 10.0)


class Part(trimesh.Trimesh):
    """A validated triangle mesh in metres, in its own (part) frame, Z up.

    Build one with :func:`load_part`, :func:`from_arrays` or the builders in
    :mod:`inspectsdk.parts`.
    """

    name: str = "part"


def from_arrays(vertices: np.ndarray, faces: np.ndarray, name: str = "part") -> Part:
    """A :class:`Part` from vertex (n, 3) [m] and face (m, 3) int arrays, validated."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    validate_mesh(vertices, faces, name)
    part = Part(vertices=vertices, faces=faces.astype(np.int64), process=True, validate=False)
    part.name = name
    _warn_on_shape(part, name, None)
    return part


def load_part(path: str | os.PathLike[str], units: str = "mm", name: str | None = None) -> Part:
    """Load an STL, OBJ or PLY file as a :class:`Part` in metres.

    Args:
        path: The mesh file.
        units: Length unit of the file's coordinates, one of :data:`UNITS_M`.
        name: The part's name; the file stem by default.

    Raises:
        UnsupportedFormatError, EmptyMeshError, NonFiniteMeshError, DegenerateMeshError,
        MeshError: naming the file and what is wrong.
    """
    path = Path(path)
    source = str(path)
    if units not in UNITS_M:
        raise MeshError(source, f"unknown units {units!r}; use one of {', '.join(UNITS_M)}")
    ext = path.suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise UnsupportedFormatError(
            source, f"format {ext or '(none)'!r} is not supported; use one of {', '.join(FORMATS)}"
        )
    if not path.is_file():
        raise MeshError(source, "no such file")
    if path.stat().st_size == 0:
        raise EmptyMeshError(source, "the file is empty")
    try:
        loaded = trimesh.load(path, file_type=ext, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshError(source, f"could not be read as {ext.upper()}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise EmptyMeshError(source, "holds no faces")
    vertices = np.asarray(loaded.vertices, dtype=np.float64) * UNITS_M[units]
    faces = np.asarray(loaded.faces)
    validate_mesh(vertices, faces, source)
    part = Part(vertices=vertices, faces=faces, process=True, validate=False)
    part.name = name or path.stem
    _warn_on_shape(part, source, units)
    log.info("loaded %s: %d faces, extent %s m", source, len(part.faces), part.extents)
    return part


def validate_mesh(vertices: np.ndarray, faces: np.ndarray, source: str) -> None:
    """Raise a :class:`MeshError` subclass if the arrays cannot make a usable mesh."""
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(source, f"vertices must be (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise EmptyMeshError(source, f"holds no triangle faces (faces shape {faces.shape})")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise NonFiniteMeshError(
            source,
            f"{len(idx)} vertices have NaN or infinite coordinates (first: {idx[:5].tolist()})",
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise DegenerateMeshError(
            source,
            f"face indices outside [0, {len(vertices) - 1}] (min {faces.min()}, max {faces.max()})",
        )
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = float(np.ptp(vertices, axis=0).max())
    degenerate = area2 <= (1e-10 * scale) ** 2
    if scale == 0 or degenerate.all():
        raise DegenerateMeshError(source, "all faces have zero area")
    if degenerate.any():
        idx = np.flatnonzero(degenerate)
        raise DegenerateMeshError(
            source,
            f"{len(idx)} of {len(faces)} faces have zero area (first: {idx[:5].tolist()}); "
            "repair the mesh (e.g. trimesh's remove_degenerate_faces) and save it again",
        )


def _warn_on_shape(part: Part, source: str, units: str | None) -> None:
    extent = float(part.extents.max())
    lo, hi = PLAUSIBLE_EXTENT_M
    if not lo <= extent <= hi and units is not None:
        # the file unit that would make this part between 10 cm and 2 m across
        raw = extent / UNITS_M[units]
        likely = [u for u, s in UNITS_M.items() if 0.01 <= raw * s <= 3.0 and u != units]
        warnings.warn(
            f"Part {source!r} is {extent:.6g} m across when read as units={units!r}; "
            f"that looks wrong. If the file is in {' or '.join(likely) or 'other units'}, "
            f"load it with units={likely[0] if likely else '...'!r}.",
            UnitsWarning,
            stacklevel=3,
        )
    elif not lo <= extent <= hi:
        warnings.warn(
            f"Part {source!r} is {extent:.6g} m across; check that its vertices are in metres.",
            UnitsWarning,
            stacklevel=3,
        )
    if not part.is_watertight:
        warnings.warn(
            f"Part {source!r} is not watertight (open edges); camera occlusion and coverage "
            "near the open edges may be unreliable.",
            NotWatertightWarning,
            stacklevel=3,
        )
