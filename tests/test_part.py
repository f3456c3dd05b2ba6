import warnings

import numpy as np
import pytest
import trimesh

from inspectsdk import SensorSpec, load_part, plan_coverage
from inspectsdk.errors import (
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
from inspectsdk.part import from_arrays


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
    with pytest.warns(NotWatertightWarning, match=r"open\.stl.*not watertight \(3 open edges\)"):
        load_part(path)


def test_bodies_that_share_an_edge_are_told_apart_from_open_ones():
    a = trimesh.creation.box(extents=(0.2, 0.08, 0.01))
    b = trimesh.creation.box(extents=(0.01, 0.08, 0.12))
    b.apply_translation([-0.095, 0.0, 0.055])  # an L: the wall stands on the plate's end
    m = trimesh.util.concatenate([a, b])
    with pytest.warns(NotWatertightWarning, match=r"shared by more than two faces") as caught:
        from_arrays(m.vertices, m.faces, "bracket")
    told = [str(w.message) for w in caught if issubclass(w.category, NotWatertightWarning)]
    assert len(told) == 1 and "open edge" not in told[0]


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


def test_an_inside_out_box_is_turned_out_and_can_be_planned(tmp_path):
    box = trimesh.creation.box(extents=(120.0, 90.0, 60.0))
    box.apply_translation([0.0, 0.0, 30.0])
    box.invert()  # every normal into the box: the simulator would see none of it
    path = write(tmp_path, box, "inside_out.stl")
    with pytest.warns(FacesTurnedWarning, match=r"inside_out\.stl.*1 closed body was inside out"):
        part = load_part(path)
    assert part.volume == pytest.approx(120 * 90 * 60 * 1e-9)
    out = part.triangles_center - part.centroid
    assert (np.einsum("ij,ij->i", part.face_normals, out) > 0).all()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        passes = plan_coverage(part, SensorSpec())  # no face faced a view before
    assert passes.seen_share > 0.99


def test_faces_wound_against_their_neighbours_are_turned_back():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    faces = sphere.faces.copy()
    faces[::3] = faces[::3, ::-1]
    with pytest.warns(FacesTurnedWarning, match=r"427 of 1280 faces were wound against"):
        part = from_arrays(sphere.vertices, faces, "mixed")
    assert part.is_winding_consistent
    np.testing.assert_array_equal(part.faces, sphere.faces)


def test_an_open_sheet_keeps_the_side_most_of_it_faces():
    x, y = np.meshgrid(np.linspace(0.0, 0.1, 11), np.linspace(0.0, 0.1, 11))
    vertices = np.stack([x, y, np.zeros_like(x)], axis=-1).reshape(-1, 3)
    k = (np.arange(10)[:, None] * 11 + np.arange(10)[None, :]).reshape(-1)
    faces = np.concatenate([np.stack([k, k + 1, k + 11], 1), np.stack([k + 1, k + 12, k + 11], 1)])
    flip = np.random.default_rng(0).random(len(faces)) < 0.4
    faces[flip] = faces[flip, ::-1]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        part = from_arrays(vertices, faces, "sheet")
    turned = [w for w in caught if issubclass(w.category, FacesTurnedWarning)]
    assert len(turned) == 1 and f"{flip.sum()} of 200 faces" in str(turned[0].message)
    assert (part.face_normals[:, 2] > 0.999).all()  # up, as 60 % of it faced


def test_a_well_wound_mesh_is_left_as_it_is():
    box = trimesh.creation.box(extents=(0.1, 0.08, 0.05))
    with warnings.catch_warnings():
        warnings.simplefilter("error", FacesTurnedWarning)
        part = from_arrays(box.vertices, box.faces, "box")
    np.testing.assert_array_equal(part.faces, box.faces)
