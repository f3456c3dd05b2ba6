import math

import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.part import from_arrays
from inspectsdk.testing import box_part


def test_flat_plane_scores_perfect():
    box = box_part()
    sensor = isk.SensorSpec(n_points=512)
    plan = isk.plan_passes(box, [isk.centre_pass(box)], sensor, policy="straight")
    m = isk.evaluate(box, plan, noise=False)
    # the straight baseline sits W_d above the plane: z_s = W_d for every ray of the fan
    assert m.distance_mae_mm == pytest.approx(0.0, abs=1e-9)
    assert m.orientation_mae_deg == pytest.approx(0.0, abs=1e-9)
    assert m.spacing_mean_mm == pytest.approx(0.5, abs=1e-9)
    assert m.spacing_within_50pct == 1.0
    assert m.coverage > 0.99
    # 512 points over 100 mm, a profile every 0.5 mm
    assert m.density_per_mm2 == pytest.approx(512 / 100 * 2, rel=0.03)
    assert m.n_profiles == len(plan[0])
    over_part = np.abs(plan[0].T_part_sensor[:, 0, 3]) <= 0.2 + 1e-9  # the box is 0.4 m long
    assert m.n_points == len(m.distance_errors_m) == over_part.sum() * 512


def test_noise_shows_in_distance_error():
    box = box_part()
    sensor = isk.SensorSpec(n_points=256, speckle_amplitude_m=0.0, depth_noise_sigma_m=50e-6)
    plan = isk.plan_passes(box, [isk.centre_pass(box)], sensor, policy="straight")
    m = isk.evaluate(box, plan, seed=1)
    # E|N(0, σ)| = σ·sqrt(2/π)
    assert m.distance_mae_mm == pytest.approx(0.05 * math.sqrt(2 / math.pi), rel=0.02)
    assert abs(m.distance_median_mm) < 0.002


def test_uphill_plane_gives_negative_orientation_error():
    m = trimesh.creation.box(extents=(0.4, 0.3, 0.05))
    m.apply_transform(trimesh.transformations.rotation_matrix(math.radians(-10), [0, 1, 0]))
    m.apply_translation([0, 0, -m.bounds[0, 2]])
    ramp = from_arrays(m.vertices, m.faces, name="ramp")  # rises along +X at 10°
    sensor = isk.SensorSpec(n_points=256)
    p = isk.Pass((-0.15, 0, 0.1), (0.15, 0, 0.1))
    metrics = isk.evaluate(ramp, isk.plan_passes(ramp, [p], sensor, policy="straight"), noise=False)
    # the normal leans back, against the scan direction
    assert metrics.orientation_median_deg == pytest.approx(-10.0, abs=1e-6)
    assert metrics.orientation_mae_deg == pytest.approx(10.0, abs=1e-6)
    # scanned in the other direction the sign flips
    back = isk.evaluate(
        ramp, isk.plan_passes(ramp, [p.reversed()], sensor, policy="straight"), noise=False
    )
    assert back.orientation_median_deg == pytest.approx(10.0, abs=1e-6)
    # the straight pass sits W_d above the highest point: the rest is farther
    assert metrics.distance_median_mm > 10


def test_pose_arrays_need_their_passes():
    box = box_part()
    plan = isk.plan_passes(
        box, [isk.centre_pass(box)], isk.SensorSpec(n_points=64), policy="straight"
    )
    arrays = [t.T_part_sensor for t in plan]
    m = isk.evaluate(box, arrays, sensor=plan.sensor, passes=[t.scan_pass for t in plan])
    assert m.n_profiles == plan.n_profiles
    with pytest.raises(ValueError, match="pass `passes`"):
        isk.evaluate(box, arrays, sensor=plan.sensor)


def test_keeps_cloud_and_maps():
    box = box_part()
    plan = isk.plan_passes(
        box, [isk.centre_pass(box)], isk.SensorSpec(n_points=64), policy="straight"
    )
    m = isk.evaluate(box, plan, cloud_stride=8)
    assert m.cloud_points.shape == (m.n_points // 8, 3)
    assert len(m.cloud_distance_errors_m) == len(m.cloud_points)
    assert len(m.density_maps) == 1 and m.density_maps[0].max() > 0
    assert np.isfinite(list(m.summary().values())).all()


def test_incidence_sees_a_surface_tilted_across_the_line():
    """A plane tilted 12° across the laser line, scanned straight (pitch 0): the pitch-plane
    orientation error is 0, the incidence and its across-line part are 12°."""
    tilt = np.radians(12.0)
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.02))
    box.apply_transform(trimesh.transformations.rotation_matrix(tilt, [1, 0, 0]))
    box.apply_translation([0, 0, 0.05])
    part = from_arrays(box.vertices, box.faces, name="tilted")
    sensor = isk.SensorSpec(n_points=128)
    plan = isk.plan_passes(part, [isk.centre_pass(part)], sensor, policy="straight")
    m = isk.evaluate(part, plan, sensor, noise=False)
    assert m.n_points > 1000
    assert m.orientation_mae_deg == pytest.approx(0.0, abs=1e-3)
    assert m.incidence_mae_deg == pytest.approx(12.0, abs=1e-3)
    assert m.incidence_median_deg == pytest.approx(12.0, abs=1e-3)
    assert abs(m.across_tilt_mae_deg) == pytest.approx(12.0, abs=1e-3)
    assert abs(m.across_tilt_median_deg) == pytest.approx(12.0, abs=1e-3)
    assert len(m.incidence_rad) == m.n_points
    # on the flat top of a box every angle is 0
    flat = box_part()
    m0 = isk.evaluate(
        flat,
        isk.plan_passes(flat, [isk.centre_pass(flat)], sensor, policy="straight"),
        sensor,
        noise=False,
    )
    assert m0.incidence_mae_deg == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("stride", [1, 8])
def test_compiled_block_scoring_equals_numpy(stride):
    """The compiled per-block scoring gives numpy's errors, map counts and cloud."""
    from inspectsdk.metrics import _score_block

    part, sensor = isk.parts.pen_holder(), isk.SensorSpec()
    plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor, policy="straight")
    T, p = plan[0].T_part_sensor[:100], plan[0].scan_pass
    prof = isk.simulate_profiles(part, T, sensor, noise=True)
    d, a, start = p.direction, p.approach_unit, np.asarray(p.start)
    x = np.cross(d, a)
    cell, half = 1e-3, sensor.line_width_m / 2
    nu, nw = int(np.ceil(p.length_m / cell)), int(np.ceil(2 * half / cell))
    counts = np.zeros(nu * nw, np.int64)
    e, c = _score_block(prof, T, sensor, (d, x, start), (cell, nu, nw), stride, counts)

    # numpy's
    v = prof.valid
    assert 0 < v.sum() < v.size  # misses and valid points both
    n_s = prof.normals @ T[:, :3, :3]
    nv = n_s[v]
    assert np.array_equal(e["d"], (prof.depth[v] - sensor.working_distance_m).astype(np.float32))
    assert np.array_equal(e["a"], np.arctan2(nv[:, 1], -nv[:, 2]).astype(np.float32))
    assert np.array_equal(e["i"], np.arccos(np.clip(-nv[:, 2], -1, 1)).astype(np.float32))
    assert np.array_equal(e["x"], np.arctan2(nv[:, 0], -nv[:, 2]).astype(np.float32))
    u, w = prof.points @ d - start @ d, prof.points @ x - start @ x
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = np.where(v, u, 0.0).sum(axis=1) / v.sum(axis=1)
    np.testing.assert_allclose(e["centroid_u"], centroid, rtol=1e-12, atol=1e-15)
    iu, iw = np.floor(u[v] / cell).astype(int), np.floor((w[v] + half) / cell).astype(int)
    inside = (iu >= 0) & (iu < nu) & (iw >= 0) & (iw < nw)
    assert np.array_equal(counts, np.bincount(iu[inside] * nw + iw[inside], minlength=nu * nw))
    sub = v.copy()
    sub[:, np.arange(sensor.n_points) % stride != 0] = False
    assert np.array_equal(c["p"], prof.points[sub].astype(np.float32))
    assert np.array_equal(c["n"], prof.normals[sub].astype(np.float32))
    assert np.array_equal(c["d"], (prof.depth[sub] - sensor.working_distance_m).astype(np.float32))
    assert np.array_equal(c["a"], np.arctan2(n_s[..., 1], -n_s[..., 2])[sub].astype(np.float32))
    assert np.array_equal(c["profile"], np.nonzero(sub)[0].astype(np.uint32))


def test_median_equals_numpys_of_the_float64_copy():
    from inspectsdk.metrics import median

    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 1000, 1001):
        x = rng.normal(size=n).astype(np.float32)
        assert median(x) == float(np.median(x.astype(np.float64)))
    assert math.isnan(median(np.array([1.0, np.nan, 2.0], np.float32)))
    assert math.isnan(median(np.zeros(0, np.float32)))
