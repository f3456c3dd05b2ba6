"""The formats inspection software reads: clouds as PLY, PCD and E57, parts from STEP; each
file re-read by the library that defines (or reads) the format."""

import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.errors import MeshError
from inspectsdk.export import ExportError
from inspectsdk.testing import box_part, write_step_box


@pytest.fixture(scope="module")
def scan():
    part = box_part((0.2, 0.15, 0.04), (0.0, 0.0, 0.02))
    passes = isk.boustrophedon(part, isk.SensorSpec(n_points=256), direction=(1, 0, 0))
    sensor = isk.SensorSpec(n_points=256)
    plan = isk.plan_passes(part, passes, sensor, policy="feedback")
    return plan, isk.evaluate(part, plan, sensor, cloud_stride=2)


def test_ply_with_normals_pass_profile_and_units(scan, tmp_path):
    _, m = scan
    path = isk.export(m, tmp_path / "scan.ply")
    ply = trimesh.load(path, process=False)  # trimesh's PLY reader
    assert len(ply.vertices) == len(m.cloud_points)
    assert np.allclose(ply.vertices, m.cloud_points)
    props = ply.metadata["_ply_raw"]["vertex"]["data"]
    assert np.array_equal(props["pass"], m.cloud_pass)
    assert np.array_equal(props["profile"], m.cloud_profile)
    assert np.allclose(np.stack([props["nx"], props["ny"], props["nz"]], 1), m.cloud_normals)
    head = path.read_bytes().split(b"end_header")[0].decode()
    assert "comment units: x y z distance_error in m" in head


def test_pcd_reread_by_pypcd4(scan, tmp_path):
    from pypcd4 import PointCloud

    _, m = scan
    pc = PointCloud.from_path(isk.export(m, tmp_path / "scan.pcd"))
    assert pc.points == len(m.cloud_points)
    assert np.allclose(pc.numpy(("x", "y", "z")), m.cloud_points)
    assert np.allclose(pc.numpy(("normal_x", "normal_y", "normal_z")), m.cloud_normals)
    assert np.array_equal(pc.numpy(("pass",))[:, 0], m.cloud_pass)
    assert np.array_equal(pc.numpy(("profile",))[:, 0], m.cloud_profile)
    assert np.allclose(pc.numpy(("distance_error",))[:, 0], m.cloud_distance_errors_m)


def test_e57_one_scan_per_pass_with_its_pose(scan, tmp_path):
    import pye57

    plan, m = scan
    e57 = pye57.E57(str(isk.export(m, tmp_path / "scan.e57", plan=plan)))
    assert e57.scan_count == len(plan)
    for k in range(len(plan)):
        sel = m.cloud_pass == k
        head = e57.get_header(k)
        T = plan[k].T_part_sensor[0]
        assert np.allclose(head.rotation_matrix, T[:3, :3], atol=1e-9)
        assert np.allclose(head.translation, T[:3, 3], atol=1e-12)
        raw = e57.read_scan_raw(k)  # the points in the scan's own frame: the sensor's
        local = np.stack([raw["cartesianX"], raw["cartesianY"], raw["cartesianZ"]], 1)
        assert np.allclose(local @ T[:3, :3].T + T[:3, 3], m.cloud_points[sel], atol=1e-7)
        placed = e57.read_scan(k, row_column=True)  # pose applied: the part frame
        xyz = np.stack([placed["cartesianX"], placed["cartesianY"], placed["cartesianZ"]], 1)
        assert len(xyz) == int(sel.sum())
        assert np.allclose(xyz, m.cloud_points[sel], atol=1e-7)
        assert np.array_equal(placed["rowIndex"], m.cloud_profile[sel])
    # the local frame's depth is the sensor's: about W_d in front of its window
    assert abs(np.median(local[:, 2]) - plan.sensor.working_distance_m) < 5e-3
    with pytest.raises(ExportError, match="needs the Metrics"):
        isk.export(plan, tmp_path / "x.e57")


def test_step_part_loads_in_metres(tmp_path):
    path = write_step_box(tmp_path / "block.step", (120.0, 80.0, 40.0))
    part = isk.load_part(path)  # the file says millimetres; the part is in metres
    assert np.allclose(part.bounds, [[0, 0, 0], [0.12, 0.08, 0.04]], atol=1e-7)
    assert part.is_watertight
    assert part.volume == pytest.approx(0.12 * 0.08 * 0.04, rel=1e-5)
    same = isk.load_part(path, tolerance_mm=0.5)  # planar faces: no tolerance changes them
    assert np.allclose(same.bounds, part.bounds)
    with pytest.raises(MeshError, match="tolerance_mm must be a positive number"):
        isk.load_part(path, tolerance_mm=0)
    bad = tmp_path / "broken.stp"
    bad.write_text("ISO-10303-21;\nnot a step file\n")
    with pytest.raises(MeshError, match=r"broken\.stp.*read no shape from it"):
        isk.load_part(bad)
    # the real path: plan and score the STEP part
    plan = isk.plan_passes(part, [isk.centre_pass(part)], isk.SensorSpec(n_points=64))
    assert plan[0].status == "complete"


def test_cli_writes_the_clouds_asked_for(tmp_path, capsys):
    from inspectsdk.cli import main

    step = write_step_box(tmp_path / "block.step", (120.0, 60.0, 30.0))
    out = tmp_path / "out"
    args = ["plan", str(step), "--robot", "none", "--no-report", "--n-points", "64"]
    assert main([*args, "--cloud", "ply,pcd,e57", "--out", str(out)]) == 0
    assert {"scan.ply", "scan.pcd", "scan.e57"} <= {p.name for p in out.iterdir()}
    assert "points in scan.ply, scan.pcd, scan.e57" in capsys.readouterr().out
    assert main([*args, "--cloud", "las", "--out", str(tmp_path / "o2")]) == 2
    assert "--cloud 'las': use one or more of ply, pcd, e57" in capsys.readouterr().err
