"""Part meshes: loading, units and validation.

A :class:`Part` is a :class:`trimesh.Trimesh` in metres that passed :func:`validate_mesh`.
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .errors import (
    DegenerateFacesWarning,
    DegenerateMeshError,
    EmptyMeshError,
    FacesTurnedWarning,
    MeshError,
    MultipleBodiesWarning,
    NonFiniteMeshError,
    NotWatertightWarning,
    UnitsWarning,
    UnsupportedFormatError,
)

log = logging.getLogger(__name__)

#: Length of one file unit in metres.
UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "in": 0.0254, "ft": 0.3048}
#: Formats read by :func:`load_part`; the CAD ones through OpenCASCADE (``cascadio``).
FORMATS = ("stl", "obj", "ply", "step", "stp")
CAD_FORMATS = ("step", "stp")
#: Largest and smallest plausible part extents [m]; outside, a UnitsWarning names likely units.
PLAUSIBLE_EXTENT_M = (1e-3, 10.0)
#: The extents the CLI accepts without ``--force-size`` [m] (:func:`size_problem`).
SANE_EXTENT_M = (5e-3, 5.0)


class Part(trimesh.Trimesh):
    """A validated triangle mesh in metres, in its own (part) frame, Z up.

    Build one with :func:`load_part`, :func:`from_arrays` or the builders in
    :mod:`inspectsdk.parts`.
    """

    name: str = "part"


#: What :func:`load_part` and :func:`from_arrays` do with zero-area and repeated faces.
ON_DEGENERATE = ("drop", "raise")


def from_arrays(
    vertices: np.ndarray, faces: np.ndarray, name: str = "part", on_degenerate: str = "drop"
) -> Part:
    """A :class:`Part` from vertex (n, 3) [m] and face (m, 3) int arrays, validated.

    ``on_degenerate``: "drop" (the default) removes zero-area and repeated faces with a
    :class:`~inspectsdk.errors.DegenerateFacesWarning` that says how many; "raise" refuses
    the mesh with a :class:`~inspectsdk.errors.DegenerateMeshError`."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    return _build(vertices, faces, name, name, None, on_degenerate)


def load_part(
    path: str | os.PathLike[str],
    units: str = "mm",
    name: str | None = None,
    on_degenerate: str = "drop",
    tolerance_mm: float = 0.01,
) -> Part:
    """Load an STL, OBJ, PLY or STEP file as a :class:`Part` in metres.

    A file of several bodies is loaded as one part (with a
    :class:`~inspectsdk.errors.MultipleBodiesWarning`). STEP files (``.step``, ``.stp``)
    are tessellated by OpenCASCADE through trimesh and ``cascadio`` (the ``formats``
    extra) and carry their own length unit.

    Args:
        path: The mesh file.
        units: Length unit of the file's coordinates, one of :data:`UNITS_M`; a STEP file
            names its own, and this is not applied to it.
        tolerance_mm: A STEP file's tessellation tolerance: the largest distance between
            a triangle and the CAD surface it stands for [mm] (OpenCASCADE's linear
            deflection).
        name: The part's name; the file stem by default.
        on_degenerate: "drop" removes zero-area and repeated faces, which CAD and scanner
            exports often carry, with a warning that says how many; "raise" refuses them.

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
    cad = ext in CAD_FORMATS
    if cad:
        _check_cad(source, tolerance_mm)
    kwargs: dict[str, Any] = {"tol_linear": float(tolerance_mm)} if cad else {}
    try:
        loaded = trimesh.load(path, file_type=ext, force="mesh", process=cad, **kwargs)
    except Exception as exc:  # trimesh raises many types for unreadable files
        if cad:  # cascadio writes no glTF when OpenCASCADE transfers no shape
            raise MeshError(source, "OpenCASCADE read no shape from it: not a STEP model") from exc
        raise MeshError(source, f"could not be read as {ext.upper()}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise EmptyMeshError(source, "holds no faces")
    # trimesh reads STEP through a glTF in metres
    vertices = np.asarray(loaded.vertices, dtype=np.float64) * (1.0 if cad else UNITS_M[units])
    faces = np.asarray(loaded.faces)
    part = _build(vertices, faces, name or path.stem, source, None if cad else units, on_degenerate)
    log.info("loaded %s: %d faces, extent %s m", source, len(part.faces), part.extents)
    return part


def _check_cad(source: str, tolerance_mm: float) -> None:
    """Raise a :class:`MeshError` if a CAD file cannot be read here, or the tolerance is bad."""
    import importlib.util

    number = isinstance(tolerance_mm, (int, float)) and math.isfinite(tolerance_mm)
    if not (number and tolerance_mm > 0):
        raise MeshError(source, f"tolerance_mm must be a positive number, got {tolerance_mm!r}")
    if importlib.util.find_spec("cascadio") is None:
        raise MeshError(
            source, "reading STEP needs OpenCASCADE's cascadio: pip install 'inspectsdk[formats]'"
        )


def _build(
    vertices: np.ndarray,
    faces: np.ndarray,
    name: str,
    source: str,
    units: str | None,
    on_degenerate: str,
) -> Part:
    if on_degenerate not in ON_DEGENERATE:
        raise ValueError(f"on_degenerate={on_degenerate!r}: use one of {ON_DEGENERATE}")
    validate_mesh(vertices, faces, source)
    faces = faces.astype(np.int64)
    # merging coincident vertices keeps the faces in order: the mask applies to ``faces``
    merged = trimesh.Trimesh(vertices=vertices, faces=faces, process=True, validate=False)
    keep = _usable_faces(merged, source, on_degenerate)
    part = Part(vertices=vertices, faces=faces[keep], process=True, validate=False)
    if not keep.all():
        part.remove_unreferenced_vertices()
    part.name = name
    _orient_faces(part, source)
    _warn_on_shape(part, source, units)
    return part


def outward_flips(mesh: trimesh.Trimesh) -> tuple[np.ndarray, int, int]:
    """(m,) bool: the faces to turn so that every edge two faces share runs opposite ways in
    them (each connected surface keeps the orientation of the larger share of its area),
    and so that each closed body's normals point out of it; how many faces were wound
    against their surface; and how many closed bodies were inside out.

    A laser or camera ray meets a face only from its front (the side its normal points to):
    a face wound against its neighbours is invisible from outside."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    faces = np.asarray(mesh.faces)
    n = len(faces)
    adj = np.asarray(mesh.face_adjacency)
    edge = np.asarray(mesh.face_adjacency_edges)
    nxt = np.roll(faces, -1, axis=1)

    def forward(f: np.ndarray) -> np.ndarray:  # the shared edge runs a -> b in face f
        return ((faces[f] == edge[:, :1]) & (nxt[f] == edge[:, 1:])).any(axis=1)

    # parity 1: the two faces run the shared edge the same way (one must turn)
    parity = (forward(adj[:, 0]) == forward(adj[:, 1])).astype(np.int8)
    n_comp, label = connected_components(
        coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(n, n)), directed=False
    )
    flip = np.zeros(n, dtype=bool)
    if parity.any():
        # one breadth-first tree over every surface, from a root tied to each one's first face
        first = np.unique(label, return_index=True)[1]
        rows = np.concatenate([adj[:, 0], adj[:, 1], np.full(n_comp, n)])
        cols = np.concatenate([adj[:, 1], adj[:, 0], first])
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
        order, pred = breadth_first_order(g, n, directed=True, return_predecessors=True)
        par = coo_matrix(
            (np.concatenate([parity, parity]) + 1, (rows[: 2 * len(adj)], cols[: 2 * len(adj)])),
            shape=(n, n),
        ).tocsr()
        order = order[1:]
        step = np.zeros(n, dtype=bool)
        inner = pred[order] != n
        step[order[inner]] = np.asarray(par[pred[order[inner]], order[inner]]).ravel() == 2
        s = np.zeros(n + 1, dtype=bool)  # s[n]: the root's, False
        for v, u in zip(order.tolist(), pred[order].tolist(), strict=True):
            s[v] = s[u] ^ step[v]
        flip = s[:n]
        area = mesh.area_faces
        turned = np.bincount(label, area * flip, n_comp) > 0.5 * np.bincount(label, area, n_comp)
        flip ^= turned[label]
    wound = int(flip.sum())
    # closed bodies (no edge of theirs on one face only) whose volume comes out negative
    open_edge = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    closed = np.ones(n_comp, dtype=bool)
    closed[np.unique(label[np.asarray(open_edge, dtype=np.int64) // 3])] = False
    vol = _volumes6(mesh) * np.where(flip, -1, 1)
    inside_out = closed & (np.bincount(label, vol, n_comp) < 0)
    flip ^= inside_out[label]
    return flip, wound, int(inside_out.sum())


def _volumes6(mesh: trimesh.Trimesh) -> np.ndarray:
    """(m,) six times each face's signed volume against the origin (they add up to six
    times a closed body's volume: positive where its normals point out)."""
    tri = np.asarray(mesh.triangles)
    return np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))


def _orient_faces(part: Part, source: str) -> None:
    """Turn the faces :func:`outward_flips` names, with a :class:`FacesTurnedWarning`."""
    if part.is_winding_consistent and part.is_watertight and part.body_count == 1:
        if _volumes6(part).sum() > 0:
            return  # one closed body, its normals out
    flip, wound, inside_out = outward_flips(part)
    if not flip.any():
        return
    faces = np.asarray(part.faces).copy()
    faces[flip] = faces[flip][:, ::-1]
    part.faces = faces
    why = []
    if wound:
        why.append(f"{wound} of {len(faces)} faces were wound against their neighbours")
    if inside_out:
        why.append(
            f"{inside_out} closed bod{'y was' if inside_out == 1 else 'ies were'} inside out"
        )
    warnings.warn(
        f"Part {source!r}: {' and '.join(why)}; turned them (the simulator sees a face only "
        "from its front).",
        FacesTurnedWarning,
        stacklevel=4,
    )


def validate_mesh(vertices: np.ndarray, faces: np.ndarray, source: str) -> None:
    """Raise a :class:`MeshError` subclass if the arrays cannot make a usable mesh: bad
    shapes, NaN or infinite vertices, face indices out of range, or no face of non-zero
    area. (Some zero-area faces are dropped or refused by :func:`load_part`.)"""
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(source, f"vertices must be (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise EmptyMeshError(source, f"holds no triangle faces (faces shape {faces.shape})")
    if not np.issubdtype(faces.dtype, np.integer):
        raise MeshError(source, f"face indices must be integers, got dtype {faces.dtype}")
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
    if _zero_area(vertices, faces).all():
        raise DegenerateMeshError(source, "all faces have zero area")


def _zero_area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: faces whose area is zero relative to the mesh's size."""
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 0.0
    return area2 <= (1e-10 * scale) ** 2 if scale > 0 else np.ones(len(faces), bool)


def _usable_faces(mesh: trimesh.Trimesh, source: str, on_degenerate: str) -> np.ndarray:
    """(m,) bool: the faces to keep; drops (with a warning) or refuses zero-area faces and
    faces that repeat another's three vertices (after merging coincident vertices)."""
    faces = np.asarray(mesh.faces)
    zero = _zero_area(np.asarray(mesh.vertices), faces)
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    repeated = np.ones(len(faces), bool)
    repeated[first] = False
    repeated &= ~zero
    if not (zero.any() or repeated.any()):
        return np.ones(len(faces), bool)
    what = []
    if zero.any():
        what.append(f"{int(zero.sum())} of {len(faces)} faces have zero area")
    if repeated.any():
        what.append(f"{int(repeated.sum())} repeat another face's vertices")
    first_bad = np.flatnonzero(zero | repeated)[:5].tolist()
    problem = f"{' and '.join(what)} (first: {first_bad})"
    if on_degenerate == "raise":
        raise DegenerateMeshError(
            source,
            f"{problem}; repair the mesh (e.g. trimesh's remove_degenerate_faces) or load it "
            "with on_degenerate='drop'",
        )
    warnings.warn(f"Part {source!r}: {problem}; dropped them", DegenerateFacesWarning, stacklevel=4)
    return ~(zero | repeated)


def likely_units(extent_m: float, units: str) -> list[str]:
    """The file units, other than ``units``, that would make a part whose largest extent read
    in ``units`` is ``extent_m`` between 1 cm and 3 m across, the likeliest first (the size
    nearest 30 cm, in log scale)."""
    raw = extent_m / UNITS_M[units]
    fits = [u for u, s in UNITS_M.items() if 0.01 <= raw * s <= 3.0 and u != units]
    return sorted(fits, key=lambda u: abs(math.log10(raw * UNITS_M[u] / 0.3)))


def size_problem(part: Part, units: str) -> str | None:
    """Why a part loaded in ``units`` looks mis-scaled (its largest extent outside
    :data:`SANE_EXTENT_M`, with the likely units), or None."""
    extent = float(part.extents.max())
    lo, hi = SANE_EXTENT_M
    if lo <= extent <= hi:
        return None
    likely = likely_units(extent, units)
    hint = f"; in {' or '.join(likely)} it would be plausible (--units {likely[0]})"
    return (
        f"the part is {extent:.6g} m across when read in {units}, outside "
        f"{lo * 1e3:g} mm .. {hi:g} m{hint if likely else ''}"
    )


def _warn_on_shape(part: Part, source: str, units: str | None) -> None:
    extent = float(part.extents.max())
    lo, hi = PLAUSIBLE_EXTENT_M
    if not lo <= extent <= hi and units is not None:
        likely = likely_units(extent, units)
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
    if part.body_count > 1:
        warnings.warn(
            f"Part {source!r} holds {part.body_count} separate bodies; they are scanned as one "
            "part (passes run over the gaps between them).",
            MultipleBodiesWarning,
            stacklevel=3,
        )
    if not part.is_watertight:
        _, uses = np.unique(part.edges_sorted, axis=0, return_counts=True)
        n_open, n_shared = int((uses == 1).sum()), int((uses > 2).sum())
        what = [f"{n_open} open edge{'s' * (n_open != 1)}"] if n_open else []
        if n_shared:
            what.append(
                f"{n_shared} edge{'s' * (n_shared != 1)} shared by more than two faces "
                "(bodies that touch or overlap)"
            )
        warnings.warn(
            f"Part {source!r} is not watertight ({', '.join(what) or 'edges wound alike'}); "
            "camera occlusion and coverage near those edges may be unreliable.",
            NotWatertightWarning,
            stacklevel=3,
        )
