"""Exact-geometry checks of the profile simulator, run on every backend."""

import math

import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.errors import PluginNotFoundError, PoseError
from inspectsdk.part import from_arrays
from inspectsdk.testing import sensor_pose


def analytic_plane(T, sensor, z_plane=0.0):
    """Depth, points and incidence of each ray of pose T on the plane z = z_plane."""
    d = sensor.ray_directions_sensor @ T[:3, :3].T
    o = T[:3, 3]
    t = (z_plane - o[2]) / d[:, 2]
    points = o + t[:, None] * d
    depth = t * sensor.ray_directions_sensor[:, 2]
    incidence = np.arccos(-d[:, 2])
    return depth, points, incidence


@pytest.mark.parametrize("pitch_deg", [0.0, 12.0, -25.0, 74.0, -46.0])
def test_plane_depths_normals_incidence(backend, box, pitch_deg):
    sensor = isk.SensorSpec(n_points=257)
    pitch = math.radians(pitch_deg)
    T = sensor_pose([0.01, 0.02, 0.098 * math.cos(pitch)], pitch_rad=pitch)
    prof = isk.simulate_profiles(box, T, sensor, backend=backend)
    depth, points, incidence = analytic_plane(T, sensor)
    np.testing.assert_allclose(prof.depth[0], depth, atol=1e-6, rtol=0)
    np.testing.assert_allclose(prof.points[0], points, atol=1e-6, rtol=0)
    np.testing.assert_allclose(prof.normals[0], np.tile([0, 0, 1.0], (257, 1)), atol=1e-6)
    to_emitter = T[:3, 3] - prof.points[0]
    to_emitter /= np.linalg.norm(to_emitter, axis=1, keepdims=True)
    got_incidence = np.arccos(np.einsum("ij,ij->i", prof.normals[0], to_emitter))
    np.testing.assert_allclose(got_incidence, incidence, atol=1e-6)
    # validity: depth window and the incidence limit to laser and camera
    cam = T[:3, :3] @ sensor.camera_position_sensor + T[:3, 3]
    to_cam = cam - points
    cam_inc = np.arccos(to_cam[:, 2] / np.linalg.norm(to_cam, axis=1))
    expect = (
        (depth >= sensor.depth_min_m)
        & (depth <= sensor.depth_max_m)
        & (incidence < sensor.max_incidence_rad)
        & (cam_inc < sensor.max_incidence_rad)
    )
    np.testing.assert_array_equal(prof.valid[0], expect)
    if pitch_deg == 74.0:  # the laser incidence limit cuts the ends of the line
        assert 0.5 < expect.mean() < 0.9
    elif pitch_deg == -46.0:  # the camera sees the plane at more than 75°
        assert not expect.any() and (incidence < sensor.max_incidence_rad).all()
    else:
        assert expect.all()


def test_orientation_error_of_tilted_plane(box):
    # pitch the sensor by +10°: the normal, seen from the sensor, leans by -10° in y_s–z_s
    sensor = isk.SensorSpec(n_points=129)
    T = sensor_pose([0.0, 0.0, 0.1], pitch_rad=math.radians(10))
    prof = isk.simulate_profiles(box, T, sensor)
    n_s = prof.normals[0] @ T[:3, :3]
    alpha = np.arctan2(n_s[:, 1], -n_s[:, 2])
    np.testing.assert_allclose(alpha, math.radians(-10), atol=1e-9)


@pytest.mark.parametrize("radius", [0.04, 0.06])
def test_sphere_analytic_depth(backend, radius):
    m = trimesh.creation.icosphere(subdivisions=6, radius=radius)
    sphere = from_arrays(m.vertices, m.faces, name="sphere")
    # the mesh lies inside the true sphere by at most its largest face sagitta
    facet_error = radius - np.linalg.norm(sphere.triangles_center, axis=1).min()
    sensor = isk.SensorSpec(n_points=401)
    T = sensor_pose([0.003, -0.002, radius + 0.1])
    prof = isk.simulate_profiles(sphere, T, sensor, backend=backend)
    d = sensor.ray_directions_sensor @ T[:3, :3].T
    o = T[:3, 3]
    b = d @ o
    disc = b**2 - (o @ o - radius**2)
    hit = disc > 0
    t = -b - np.sqrt(np.where(hit, disc, 0))
    depth = t * sensor.ray_directions_sensor[:, 2]
    p_true = o + t[:, None] * d
    cos_inc = np.einsum("ij,ij->i", -d, p_true / radius)
    h = hit & np.isfinite(prof.depth[0]) & (cos_inc > 0.2)
    assert h.sum() > 200
    # along the ray, a facet's sagitta shows up divided by the cosine of the incidence
    err = np.abs(prof.depth[0][h] - depth[h])
    assert np.all(err <= facet_error / cos_inc[h] + 1e-9)
    assert facet_error < 5e-6
    # every point lies on the mesh: between the inscribed and the true sphere
    r = np.linalg.norm(prof.points[0][np.isfinite(prof.depth[0])], axis=1)
    assert np.all((r <= radius + 1e-9) & (r >= radius - facet_error - 1e-9))
    np.testing.assert_array_equal(np.isfinite(prof.depth[0])[hit & (disc > 1e-6)], True)


@pytest.mark.parametrize("height", [0.06, 0.14, 0.135])
def test_outside_depth_of_field_is_invalid(backend, box, height):
    prof = isk.simulate_profiles(
        box, sensor_pose([0, 0, height]), isk.SensorSpec(n_points=64), backend=backend
    )
    # the centre ray hits the plane at exactly `height`
    assert prof.depth[0, 31:33] == pytest.approx(height * np.cos(0.005), abs=2e-3)
    assert not prof.valid[0, 31:33].any()


def step_scene(with_wall: bool):
    floor = trimesh.creation.box(extents=(0.4, 0.4, 0.02))
    floor.apply_translation([0, 0, -0.01])
    meshes = [floor]
    if with_wall:
        # a wall between the laser plane (x = 0 in the part frame) and the camera (at -X)
        wall = trimesh.creation.box(extents=(0.03, 0.3, 0.06))
        wall.apply_translation([-0.025, 0, 0.03])
        meshes.append(wall)
    m = trimesh.util.concatenate(meshes)
    return from_arrays(m.vertices, m.faces, name="step")


def test_point_hidden_from_camera_behind_step(backend):
    sensor = isk.SensorSpec(n_points=65)
    T = sensor_pose([0.0, 0.0, 0.1])  # scan along +X: camera at x = -57.7 mm
    assert (T[:3, :3] @ sensor.camera_position_sensor)[0] < 0
    open_floor = isk.simulate_profiles(step_scene(False), T, sensor, backend=backend)
    walled = isk.simulate_profiles(step_scene(True), T, sensor, backend=backend)
    assert open_floor.valid[0].all()
    # the laser still reaches the floor, at the same depth, but the camera cannot see it
    np.testing.assert_allclose(walled.depth[0], open_floor.depth[0], atol=1e-9)
    assert not walled.valid[0].any()


def test_gaussian_noise_has_configured_sigma(box):
    sensor = isk.SensorSpec(n_points=2048, speckle_amplitude_m=0.0, depth_noise_sigma_m=20e-6)
    T = np.stack([sensor_pose([x, 0.0, 0.1]) for x in np.linspace(-0.1, 0.1, 40)])
    clean = isk.simulate_profiles(box, T, sensor, noise=False)
    noisy = isk.simulate_profiles(box, T, sensor, noise=True, seed=3)
    e = (noisy.depth - clean.depth)[clean.valid]
    assert e.std() == pytest.approx(20e-6, rel=0.02)
    assert abs(e.mean()) < 1e-6
    # the points move along their rays by the depth error
    moved = np.linalg.norm(noisy.points - clean.points, axis=2)[clean.valid]
    assert np.all(moved >= np.abs(e) - 1e-12)


def test_speckle_is_spatially_correlated(box):
    sensor = isk.SensorSpec(n_points=2048, depth_noise_sigma_m=0.0, speckle_amplitude_m=10e-6)
    T = sensor_pose([0.0, 0.0, 0.1])
    clean = isk.simulate_profiles(box, T, sensor)
    e = isk.simulate_profiles(box, T, sensor, noise=True).depth[0] - clean.depth[0]
    assert 1e-6 < e.std() and np.abs(e).max() <= 10e-6
    spacing = sensor.line_width_m / (sensor.n_points - 1)  # ~0.05 mm << 0.3 mm correlation

    def corr(x, lag_m):
        lag = max(1, round(lag_m / spacing))
        return np.corrcoef(x[:-lag], x[lag:])[0, 1]

    # correlation falls with distance: neighbours share the speckle, points 5 mm apart don't
    near, mid, far = corr(e, spacing), corr(e, 0.15e-3), corr(e, 5e-3)
    assert near > 0.6 and near > mid and abs(far) < 0.2
    # while Gaussian depth noise is white
    white = isk.SensorSpec(speckle_amplitude_m=0.0)
    g = isk.simulate_profiles(box, T, white, noise=True).depth[0] - clean.depth[0]
    assert abs(corr(g, spacing)) < 0.1


def test_compiled_speckle_equals_numpy_to_the_bit():
    """The numba kernel does numpy's float32 operations in numpy's order: the same noise."""
    pytest.importorskip("numba")
    from inspectsdk.simulate import noise

    perm, _ = noise._tables(7, 4)
    rng = np.random.default_rng(0)
    pts = np.concatenate([(rng.random((50_000, 3)) - 0.5) * 600, rng.random((10, 3)) * 1e-6])
    compiled = noise.perlin3(pts, perm)
    assert noise._compiled() is not None
    assert compiled.dtype == np.float32
    assert np.array_equal(compiled, noise.perlin3_numpy(pts, perm))
    assert np.abs(compiled).max() <= 1.0 and compiled.std() > 0.1
    # every octave's lattice coordinates made inside the kernel: numpy's float64 ones
    freq, shifts = 2.0 ** np.arange(4) / 3e-4, rng.uniform(0, 256, (4, 3))
    surface = (rng.random((20_000, 3)) - 0.5) * 0.4
    fused = noise.octave_noise(surface, freq, shifts, perm)
    lattice = (surface[None] * freq[:, None, None] + shifts[:, None, :]).reshape(-1, 3)
    assert fused.shape == (4, 20_000)
    assert np.array_equal(fused, noise.perlin3_numpy(lattice, perm).reshape(4, -1))


def test_gaussian_rows_draw_what_numpys_own_seeded_generators_draw():
    """Each row's draws are ``default_rng(key).normal``'s to the bit, for keys of one to
    six words up to 2**32 - 1 (the compiled seed hashing), and past it (numpy's own)."""
    pytest.importorskip("numba")
    from inspectsdk.simulate.noise import gaussian_rows

    rng = np.random.default_rng(3)
    for top in (9, 2**16, 2**31, 2**32 - 1, 2**40):
        for width in range(1, 7):
            keys = rng.integers(0, top, (5, width), endpoint=True)
            sizes = rng.integers(0, 70, 5)
            rows = gaussian_rows(keys, 2e-5, sizes)
            for k, m, got in zip(keys, sizes, rows, strict=True):
                want = np.random.default_rng([int(v) for v in k]).normal(0.0, 2e-5, m)
                assert got.shape == (m,) and np.array_equal(got, want)
    assert gaussian_rows(np.zeros((0, 3), int), 1e-5, []) == []


def test_speckle_rows_is_each_runs_own_speckle_to_the_bit():
    """Runs of points under their own seeds (empty runs among them) get what speckle gives
    each run alone, the compiled octaves of all runs in one call."""
    pytest.importorskip("numba")
    from inspectsdk.simulate.noise import speckle, speckle_rows

    rng = np.random.default_rng(5)
    sizes = [7, 0, 64, 1, 0, 33]
    cut = np.concatenate([[0], np.cumsum(sizes)])
    points = rng.uniform(-0.2, 0.2, (cut[-1], 3))
    seeds = rng.integers(0, 2**31, len(sizes))
    s = isk.SensorSpec()
    args = (s.speckle_amplitude_m, s.speckle_correlation_m, s.speckle_octaves)
    got = speckle_rows(points, cut, *args, s.speckle_persistence, seeds)
    for a, b, seed in zip(cut[:-1], cut[1:], seeds, strict=True):
        want = speckle(points[a:b], *args, s.speckle_persistence, int(seed))
        assert np.array_equal(got[a:b], want)
    assert np.abs(got).max() > 0.1 * s.speckle_amplitude_m
    assert not speckle_rows(points, cut, 0.0, *args[1:], 0.5, seeds).any()


def test_same_seed_same_scan_other_seed_differs(box):
    T = np.stack([sensor_pose([x, 0.0, 0.1]) for x in np.linspace(-0.1, 0.1, 70)])
    a = isk.simulate_profiles(box, T, noise=True, seed=7)
    b = isk.simulate_profiles(box, T, noise=True, seed=7, threads=1)
    c = isk.simulate_profiles(box, T, noise=True, seed=8)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert np.nanmax(np.abs(a.depth - c.depth)) > 1e-6


def test_batched_equals_one_by_one(box):
    sensor = isk.SensorSpec(n_points=128)
    T = np.stack([sensor_pose([x, 0.01, 0.1], pitch_rad=x) for x in np.linspace(-0.1, 0.1, 40)])
    batch = isk.simulate_profiles(box, T, sensor)
    for i in (0, 17, 39):
        one = isk.simulate_profiles(box, T[i], sensor)
        np.testing.assert_array_equal(one.depth[0], batch.depth[i])
        np.testing.assert_array_equal(one.valid[0], batch.valid[i])


def test_face_ids_and_misses(box):
    prof = isk.simulate_profiles(box, sensor_pose([0.0, 0.19, 0.1]), isk.SensorSpec(n_points=64))
    miss = ~np.isfinite(prof.depth[0])
    assert miss.any() and (~miss).any()  # the line runs off the box's edge
    assert (prof.face_ids[0][miss] == -1).all()
    assert (prof.face_ids[0][~miss] >= 0).all()
    assert not prof.valid[0][miss].any()


@pytest.mark.needs("inspectsdk_pybullet")
def test_backends_agree_on_a_real_part():
    part = isk.parts.pen_holder()
    sensor = isk.SensorSpec(n_points=512)
    rng = np.random.default_rng(0)
    T = np.stack(
        [
            sensor_pose(
                [x, rng.uniform(-0.005, 0.005), 0.175 + rng.uniform(-0.01, 0.01)],
                pitch_rad=rng.uniform(-0.3, 0.3),
            )
            for x in np.linspace(-0.07, 0.07, 30)
        ]
    )
    a = isk.simulate_profiles(part, T, sensor, backend="embree")
    b = isk.simulate_profiles(part, T, sensor, backend="pybullet")
    both = a.valid & b.valid
    assert both.sum() > 0.3 * a.valid.size  # the line is wider than the part
    assert (a.valid == b.valid).mean() > 0.999
    np.testing.assert_allclose(a.points[both], b.points[both], atol=1e-6, rtol=0)
    np.testing.assert_allclose(a.depth[both], b.depth[both], atol=1e-6, rtol=0)


@pytest.mark.parametrize(
    ("T", "words"),
    [
        (np.full((4, 4), np.nan), "NaN"),
        (np.eye(3), r"got \(3, 3\)"),
        (np.diag([2.0, 1, 1, 1]), "not a rigid transform"),
        (np.diag([-1.0, 1, 1, 1]), "not a rigid transform"),
    ],
)
def test_bad_poses(box, T, words):
    with pytest.raises(PoseError, match=words):
        isk.simulate_profiles(box, T)


def test_unknown_backend_lists_installed(box):
    expect = r"'embre'.*Installed: .*embree.*Did you mean: embree"
    with pytest.raises(PluginNotFoundError, match=expect):
        isk.simulate_profiles(box, np.eye(4), backend="embre")


def _numpy_profiles(part, T, sensor, seed):
    """simulate_profiles' arithmetic in numpy, one chunk (noise on): the reference of the
    compiled per-ray kernels."""
    from inspectsdk.simulate.noise import speckle
    from inspectsdk.simulate.profiles import _CAMERA_RAY_EPS_M
    from inspectsdk.simulate.raycaster import get_raycaster

    caster, s, (m, N) = get_raycaster(part), sensor, (len(T), sensor.n_points)
    ds = s.ray_directions_sensor
    R, o = T[:, :3, :3], T[:, :3, 3]
    d = (ds @ R.transpose(0, 2, 1)).reshape(-1, 3)
    orig = np.repeat(o, N, axis=0)
    t, _, normal = caster.first_hit(orig, d)
    hit = np.isfinite(t)
    t_h = np.where(hit, t, np.nan)
    depth = (t_h.reshape(m, N) * ds[:, 2]).reshape(-1)
    p = orig + t_h[:, None] * d
    cos_max = math.cos(s.max_incidence_rad)
    with np.errstate(invalid="ignore"):
        cand = hit & (depth >= s.depth_min_m) & (depth <= s.depth_max_m)
        cand &= -np.einsum("ij,ij->i", normal, d) >= cos_max
    cam = o + R @ s.camera_position_sensor
    idx = np.flatnonzero(cand)
    v = cam[idx // N] - p[idx]
    dist = np.linalg.norm(v, axis=1)
    u = v / dist[:, None]
    see = np.einsum("ij,ij->i", normal[idx], u) >= cos_max
    idx, u, dist = idx[see], u[see], dist[see]
    eps = _CAMERA_RAY_EPS_M
    blocked = caster.occluded(p[idx] + eps * u, u, dist - 2 * eps)
    valid = np.zeros(m * N, dtype=bool)
    valid[idx[~blocked]] = True
    vi = np.flatnonzero(valid)
    rng = np.random.default_rng([seed, 0, 0])
    dz = rng.normal(0.0, s.depth_noise_sigma_m, len(vi)) + speckle(
        p[vi], s.speckle_amplitude_m, s.speckle_correlation_m, s.speckle_octaves,
        s.speckle_persistence, seed,
    )  # fmt: skip
    depth[vi] += dz
    p[vi] += (dz / np.tile(ds[:, 2], m)[vi])[:, None] * d[vi]
    return depth.reshape(m, N), p.reshape(m, N, 3), valid.reshape(m, N)


def test_compiled_rays_equal_numpy_to_the_bit():
    """The per-ray kernels do numpy's float64 operations in numpy's order: the same scan
    (tilted poses over the pen holder: misses, grazing rays, shadows and noise)."""
    part, sensor = isk.parts.pen_holder(), isk.SensorSpec()
    plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
    T = plan[0].T_part_sensor[::10][:32]  # one chunk
    got = isk.simulate_profiles(part, T, sensor, noise=True, seed=5)
    depth, points, valid = _numpy_profiles(part, T, sensor, 5)
    assert 0 < valid.sum() < valid.size
    assert np.array_equal(got.valid, valid)
    assert np.array_equal(got.depth, depth, equal_nan=True)
    assert np.array_equal(got.points, points, equal_nan=True)


def test_compiled_plane_solve_equals_numpy_to_the_bit():
    """The Embree caster's float64 plane solve, compiled, as its numpy form computes it:
    random rays at the door (grazing ones among them), misses, and zero denominators."""
    from inspectsdk._jit import compiled
    from inspectsdk.simulate._kernels import plane_hits
    from inspectsdk.simulate.raycaster import get_raycaster

    part = isk.parts.car_door()
    caster = get_raycaster(part)
    rng = np.random.default_rng(3)
    lo, hi = part.bounds
    o = rng.uniform(lo - 0.05, hi + 0.05, size=(20_000, 3))
    d = rng.normal(size=(20_000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    face = caster._scene.run((o - caster._offset).astype(np.float32), d.astype(np.float32))
    face = face.astype(np.int64)
    # rays along their face's plane: zero denominators over positive, negative, zero offsets
    normals, c = caster._normals, caster._plane_c
    k = np.flatnonzero(face >= 0)[:6]
    d[k] = np.cross(normals[face[k]], [0.0, 0.0, 1.0]) + np.cross(normals[face[k]], [1.0, 0, 0])
    d[k[:2]] = -d[k[:2]]
    o[k[4]] = normals[face[k[4]]] * c[face[k[4]]]  # on the plane: 0 / 0
    t, n = compiled(plane_hits)(face, o, d, normals, c)

    miss = face < 0
    n_ref = normals[np.maximum(face, 0)]
    denom = np.einsum("ij,ij->i", n_ref, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ref = (c[np.maximum(face, 0)] - np.einsum("ij,ij->i", n_ref, o)) / denom
    t_ref[miss], n_ref[miss] = np.inf, np.nan
    assert miss.any() and (face >= 0).sum() > 5_000
    assert np.isinf(t_ref[k]).sum() >= 3 and np.isnan(t_ref[k]).any()
    assert np.array_equal(t, t_ref, equal_nan=True)
    assert np.array_equal(n, n_ref, equal_nan=True)


def test_a_pickled_embree_caster_casts_the_same_rays():
    """The caster travels between processes as its arrays and builds its scene again."""
    import pickle

    from inspectsdk.simulate import get_raycaster

    part = isk.parts.random_surface(np.random.default_rng(4), 0.15)
    caster = get_raycaster(part, "embree")
    copy = pickle.loads(pickle.dumps(caster))
    rng = np.random.default_rng(0)
    o = np.column_stack(
        [rng.uniform(-0.08, 0.08, 500), rng.uniform(-0.07, 0.07, 500), np.full(500, 0.3)]
    )
    d = np.tile([0.0, 0.0, -1.0], (500, 1)) + rng.normal(0, 0.2, (500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for a, b in zip(caster.first_hit(o, d), copy.first_hit(o, d), strict=True):
        assert np.array_equal(a, b, equal_nan=True)
    assert (np.isfinite(caster.first_hit(o, d)[0])).sum() > 100
    dist = np.full(500, 0.25)
    assert np.array_equal(caster.occluded(o, d, dist), copy.occluded(o, d, dist))
