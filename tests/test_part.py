import warnings

import numpy as np
import pytest
import trimesh

from inspectsdk import load_part
from inspectsdk.errors import (
    DegenerateFacesWarning,
    DegenerateMeshError,
    EmptyMeshError,
    MeshError,
    MultipleBodiesWarning,
    NonFiniteMeshError,
    NotWatertightWarning,
    UnitsWarning,
    UnsupportedFormatError,
)


def write(tmp_path, mesh, name):
    path = tmp_path / name
    mesh.export(path)
    return path


@pytest.mark.parametrize("ext", ["stl", "obj", "ply"])
def test_load_converts_units(tmp_path, ext):
    mesh = trimesh.creation.box(extents=(200.0, 100.0, 50.0))  # millimetres
    path = write(tmp_path, mesh, f"box.{ext}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        part = load_part(path, units="mm")
    np.testing.assert_allclose(part.extents, [0.2, 0.1, 0.05])
    assert part.is_watertight
    assert part.name == "box"


def test_unsupported_format(tmp_path):
    path = tmp_path / "part.dwg"
    path.write_text("AC1032")
    with pytest.raises(UnsupportedFormatError, match=r"part\.dwg.*'dwg' is not supported"):
        load_part(path)


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_part(tmp_path / "nope.stl")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(EmptyMeshError, match=r"empty\.stl.*the file is empty"):
        load_part(path)


def test_no_faces(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(EmptyMeshError, match=r"points\.obj.*no faces"):
        load_part(path)


def test_nan_vertices(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(NonFiniteMeshError, match=r"nan\.obj.*1 vertices have NaN"):
        load_part(path)


def test_degenerate_faces_are_refused_on_request(tmp_path):
    path = tmp_path / "degen.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(DegenerateMeshError, match=r"degen\.obj.*1 of 2 faces have zero area"):
        load_part(path, on_degenerate="raise")
    with pytest.raises(ValueError, match="on_degenerate='keep'"):
        load_part(path, on_degenerate="keep")


def test_zero_area_and_repeated_faces_are_dropped_with_a_count(tmp_path):
    """A real export: a sphere with zero-area slivers and repeated faces, as CAD and scanner
    meshes often carry."""
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=40.0)
    f = sphere.faces
    slivers = np.stack([f[:40:2, 0], f[:40:2, 1], f[:40:2, 1]], axis=1)  # 20 of zero area
    faces = np.vstack([f, slivers, f[:7]])  # and 7 repeated
    path = write(tmp_path, trimesh.Trimesh(sphere.vertices, faces, process=False), "real.stl")
    with pytest.warns(DegenerateFacesWarning, match=r"20 of 1307 faces have zero area and 7 "):
        part = load_part(path)
    assert len(part.faces) == len(f)
    assert part.is_watertight  # what is left is the closed sphere
    np.testing.assert_allclose(part.area, sphere.area * 1e-6, rtol=1e-6)  # STL is float32


def test_several_bodies_load_as_one_part_with_a_warning(tmp_path):
    a = trimesh.creation.box(extents=(60.0, 60.0, 30.0))
    b = a.copy()
    b.apply_translation([100.0, 0.0, 0.0])
    path = write(tmp_path, trimesh.util.concatenate([a, b]), "two.obj")
    with pytest.warns(MultipleBodiesWarning, match="2 separate bodies; they are scanned as one"):
        part = load_part(path)
    assert len(part.faces) == 24


def test_garbage_file(tmp_path):
    path = tmp_path / "junk.stl"
    path.write_bytes(b"\x00\x01garbage" * 3)
    with pytest.raises(MeshError, match=r"junk\.stl"):
        load_part(path)


def test_not_watertight_warns(tmp_path):
    mesh = trimesh.creation.box(extents=(100.0, 100.0, 10.0))
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    path = write(tmp_path, mesh, "open.stl")
    with pytest.warns(NotWatertightWarning, match=r"open\.stl.*not watertight"):
        load_part(path)


def test_kilometre_part_suggests_mm(tmp_path):
    path = write(tmp_path, trimesh.creation.box(extents=(1000.0, 500.0, 50.0)), "door.stl")
    with pytest.warns(UnitsWarning, match=r"1000 m across.*units='m'.*units='mm'"):
        load_part(path, units="m")


def test_tenth_of_mm_part_suggests_m(tmp_path):
    path = write(tmp_path, trimesh.creation.box(extents=(0.1, 0.05, 0.02)), "tiny.stl")
    with pytest.warns(UnitsWarning, match=r"0\.0001 m across.*units='m'"):
        load_part(path, units="mm")


def test_unknown_units(tmp_path):
    path = write(tmp_path, trimesh.creation.box(), "b.stl")
    with pytest.raises(MeshError, match="unknown units 'furlong'"):
        load_part(path, units="furlong")
