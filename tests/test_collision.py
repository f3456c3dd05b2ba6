"""Collision checking: coal's distances, the conservative advancement, the housing stop, and
hits named by shape and obstacle (the toy arm; the shipped arms' tests live beside them)."""

import numpy as np
import pytest
import trimesh

from inspectsdk import SensorSpec, _coal, centre_pass, evaluate, plan_passes
from inspectsdk.collision import CollisionError, check_collisions
from inspectsdk.part import from_arrays
from inspectsdk.robot import JointPath, JointPaths
from inspectsdk.testing import box_part, toy_robot


def path(q: np.ndarray, T_base_part=None) -> JointPaths:
    """Joint paths of one pass through joint positions q (n, 6) of the toy arm."""
    robot = toy_robot()
    q = np.asarray(q, float)
    jp = JointPath(q, np.ones(len(q), bool), (), 0, np.arange(len(q)))
    T = np.eye(4) if T_base_part is None else T_base_part
    return JointPaths((jp,), "toy", T, robot.description.T_flange_sensor)


def sweep(z0: float, z1: float, n: int = 200, x0=-0.15, x1=0.15) -> np.ndarray:
    """The toy arm looking straight down, its flange from (x0, 0, z0) to (x1, 0, z1)."""
    s = np.linspace(0, 1, n)[:, None]
    q = np.zeros((n, 6))
    q[:, 0:1] = x0 + s * (x1 - x0)
    q[:, 2:3] = z0 + s * (z1 - z0)
    q[:, 4] = np.pi  # z_s (the flange's z) down
    return q


def test_a_clear_path_passes_and_reports_its_clearance():
    robot, part = toy_robot(), box_part()  # top face z = 0
    # the flange 0.15 m up: the sensor window 0.10 m above the top, the housing 0.10 m clear
    report = check_collisions(robot, path(sweep(0.15, 0.15)), part, table_z_m=None)
    assert report.ok, report.report()
    assert report.clearance_m[0] == pytest.approx(0.10, abs=1e-6)
    assert report.closest[0] == ("sensor housing", "part")


def test_a_path_into_the_part_is_caught_with_the_right_pair():
    robot, part = toy_robot(), box_part()
    # down from 0.15 to 0.02 m: the housing's window reaches 0.03 m below the top face
    report = check_collisions(robot, path(sweep(0.15, 0.02)), part, table_z_m=None)
    assert not report.ok
    pairs = {(h.shape, h.obstacle) for h in report.hits}
    assert ("sensor housing", "part") in pairs
    first = min(h.first for h in report.hits if h.shape == "sensor housing")
    # the window is 10 mm (the margin) above the top where the flange is 0.06 m up
    z_first = np.linspace(0.15, 0.02, 200)[first]
    assert z_first == pytest.approx(0.06, abs=0.002)
    deepest = min(h.distance_m for h in report.hits)  # the true overlap: 0.03 m at the end
    assert -0.03 - 1e-6 <= deepest <= -0.02


def test_the_ram_through_a_tall_part_is_named():
    robot = toy_robot()
    tower = box_part((0.05, 0.05, 0.6), (0.0, 0.0, 0.3), "tower")  # 0.6 m tall
    q = sweep(0.7, 0.7, x0=-0.3, x1=0.3)  # the wrist above it, the ram sweeping through
    q[:, 2] = 0.7
    report = check_collisions(robot, path(q), tower, table_z_m=None)
    shapes = {h.shape for h in report.hits}
    assert "ram" not in shapes  # the ram starts 0.15 m above the flange point: above the tower
    q[:, 2] = 0.4  # lower: the ram now runs through the tower's top
    report = check_collisions(robot, path(q), tower, table_z_m=None)
    assert {h.shape for h in report.hits} >= {"ram"}
    assert all(h.obstacle == "part" for h in report.hits)


def test_the_table_and_a_fixture_are_obstacles():
    robot, part = toy_robot(), box_part()
    low = path(sweep(0.05, 0.05))  # over the part at 0.05 m: the window 0 m above the top
    report = check_collisions(robot, low, part, table_z_m=0.03)
    assert "table" in {h.obstacle for h in report.hits}
    fixture = box_part((0.1, 0.1, 0.2), (0.3, 0.0, 0.1), "fixture")
    q = sweep(0.2, 0.2, x0=-0.1, x1=0.4)  # over the part, then into the fixture
    report = check_collisions(robot, path(q), part, table_z_m=None, fixture=fixture)
    assert {h.obstacle for h in report.hits} == {"fixture"}


def test_advancement_finds_the_hits_that_querying_every_pose_finds():
    robot, part = toy_robot(), box_part()
    rng = np.random.default_rng(0)
    z = 0.09 + 0.05 * np.sin(np.linspace(0, 6 * np.pi, 300)) + rng.normal(0, 1e-3, 300)
    q = sweep(0.0, 0.0, n=300)
    q[:, 2] = z
    q[:, 5] = 0.3 * np.sin(np.linspace(0, 4 * np.pi, 300))  # rolling too
    fast = check_collisions(robot, path(q), part, table_z_m=None)
    every = check_collisions(robot, path(q), part, table_z_m=None, every_pose=True)
    assert not every.ok

    def hit_poses(r):
        return {(h.shape, i) for h in r.hits for i in range(h.first, h.last + 1)}

    from inspectsdk.collision import HIT_STRIDE

    exact, found = hit_poses(every), hit_poses(fast)
    assert exact <= found  # no hit missed
    for shape, i in found - exact:  # a run may end late, by fewer than HIT_STRIDE poses
        assert any((shape, i - k) in exact for k in range(1, HIT_STRIDE))
    assert fast.queries < every.queries
    assert fast.clearance_m[0] >= every.clearance_m[0] - 1e-9


def dense(mesh: trimesh.Trimesh, spacing: float) -> np.ndarray:
    """Points on a mesh's faces no farther than ``spacing`` apart (its subdivided vertices)."""
    v, _ = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=spacing)
    return v


def brute(a: np.ndarray, b: np.ndarray) -> float:
    """The smallest distance between two point sets."""
    from scipy.spatial import cKDTree

    return float(cKDTree(b).query(a)[0].min())


def test_coal_distance_agrees_with_brute_force_mesh_to_mesh():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    box = trimesh.creation.box((0.04, 0.06, 0.02))
    shape, obstacle = (
        _coal.primitive("box", (0.04, 0.06, 0.02)),
        _coal.mesh(sphere.vertices, sphere.faces),
    )
    dist = _coal.Distance(shape, obstacle)
    rng = np.random.default_rng(1)
    box_pts, sphere_pts = dense(box, 0.001), dense(sphere, 0.001)
    for _ in range(5):
        T = trimesh.transformations.random_rotation_matrix(rng.random(3))
        T[:3, 3] = rng.normal(size=3) * 0.02 + [0.0, 0.0, 0.09]
        d = dist(T)
        b = brute(trimesh.transform_points(box_pts, T), sphere_pts)  # >= the true distance
        assert d <= b + 1e-9
        assert d == pytest.approx(b, abs=1e-3)  # within the points' spacing


def long_hull(seed: int) -> trimesh.Trimesh:
    """A long, thin convex hull at a random angle (a link's shape)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(300, 3)) * (0.2, 0.04, 0.03)
    v = v @ trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3].T
    return trimesh.Trimesh(v).convex_hull


def test_a_convex_shapes_surface_gives_its_distance_and_its_depth():
    hull = long_hull(5)
    plate = trimesh.creation.box((1.0, 1.0, 0.01))
    plate = plate.subdivide().subdivide().subdivide()  # a dense, large obstacle
    shape, obstacle = _coal.convex(hull.vertices), _coal.mesh(plate.vertices, plate.faces)
    plain = _coal.Distance(shape, obstacle)
    fast = _coal.Distance(shape, obstacle, _coal.mesh(hull.vertices, hull.faces))
    rng = np.random.default_rng(6)
    d = []
    for _ in range(40):
        T = trimesh.transformations.random_rotation_matrix(rng.random(3))
        T[:3, 3] = [*rng.uniform(-0.2, 0.2, 2), rng.uniform(0.0, 0.6)]
        d.append((plain(T), fast(T)))
    d = np.array(d)
    assert (d[:, 0] > 0).sum() >= 10 and (d[:, 0] < 0).sum() >= 5  # apart and overlapping
    np.testing.assert_allclose(d[:, 1], d[:, 0], atol=1e-7)  # the depth where they overlap


def test_a_piece_small_enough_to_lie_inside_a_shape_is_not_missed():
    """A surface query sees no piece wholly inside the shape: the check asks it only where
    every piece of the obstacle is longer than the shape is wide."""
    hull = long_hull(7)
    tiny = trimesh.creation.box((0.004, 0.004, 0.004))  # inside the hull, at its centre
    tiny.apply_translation(hull.vertices.mean(axis=0) - tiny.centroid)
    plate = trimesh.creation.box((1.0, 1.0, 0.01))
    plate.apply_translation((0.0, 0.0, -0.5))
    both = trimesh.util.concatenate([plate, tiny])
    assert _coal.smallest_piece(both.vertices, both.faces) == pytest.approx(0.004)
    assert _coal.smallest_piece(plate.vertices, plate.faces) == pytest.approx(1.0)
    shape, obstacle = _coal.convex(hull.vertices), _coal.mesh(both.vertices, both.faces)
    surface = _coal.mesh(hull.vertices, hull.faces)
    assert _coal.Distance(shape, obstacle)(np.eye(4)) < 0  # the shape holds the cube
    assert _coal.Distance(shape, obstacle, surface)(np.eye(4)) > 0  # its surface does not


def u_channel() -> trimesh.Trimesh:
    """A U of three boxes (walls x in ±[0.03, 0.05], z 0–0.1 m; a floor 20 mm high): its
    convex hull fills the mouth between the walls, 60 mm wide."""
    boxes = []
    for size, centre in (
        ((0.02, 0.04, 0.1), (-0.04, 0.0, 0.05)),
        ((0.02, 0.04, 0.1), (0.04, 0.0, 0.05)),
        ((0.06, 0.04, 0.02), (0.0, 0.0, 0.01)),
    ):
        b = trimesh.creation.box(size)
        b.apply_translation(centre)
        boxes.append(b)
    return trimesh.util.concatenate(boxes)


def at(x: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[[0, 2], 3] = x, z
    return T


@pytest.mark.parametrize("as_mesh", [True, False], ids=["mesh", "primitive"])
def test_two_of_the_arms_shapes_are_settled_by_the_mesh_where_its_hull_meets_the_other(as_mesh):
    """A cube in the U's mouth is inside the U's hull but 20 mm from its walls; across a
    wall their triangles cross; a small cube inside a wall is deeper than its distance to
    the wall's faces. The cube as a mesh and as a coal box alike."""
    u = u_channel()
    wall = _coal.Solid(_coal.convex(u.vertices), (u.vertices, u.faces))

    def cube(side: float) -> _coal.Solid:
        c = trimesh.creation.box((side, side, side))
        if as_mesh:
            return _coal.Solid(_coal.convex(c.vertices), (c.vertices, c.faces))
        return _coal.Solid(_coal.primitive("box", (side, side, side)))

    d = _coal.Refined(cube(0.02), wall)
    assert _coal.Distance(cube(0.02).shape, wall.shape)(at(0.0, 0.07)) < 0  # the hulls meet
    assert d(at(0.0, 0.07)) == pytest.approx(0.02, abs=1e-9)  # 10 mm from each wall
    assert d(at(0.0, 0.15)) == pytest.approx(0.04, abs=1e-9)  # above the hull: the hull's
    assert d(at(0.03, 0.07)) == _coal.CROSSING_M  # through the inner face of a wall
    inside = _coal.Refined(cube(0.004), wall)(at(0.04, 0.05))  # 8 mm from the wall's faces
    assert inside == pytest.approx(-0.008, abs=1e-9)
    assert _coal.Refined(wall, cube(0.004))(np.linalg.inv(at(0.04, 0.05))) == pytest.approx(inside)
    housing = _coal.Solid(_coal.primitive("box", (0.1, 0.1, 0.1)))  # a primitive holds a mesh
    small = trimesh.creation.box((0.004, 0.004, 0.004))
    small = _coal.Solid(_coal.convex(small.vertices), (small.vertices, small.faces))
    assert _coal.Refined(small, housing)(at(0.02, 0.0)) == _coal.CROSSING_M  # a hit


def test_a_mesh_link_is_settled_by_its_own_triangles_where_its_hull_meets_the_part():
    """The toy arm with a U-channel link (its mouth up) where its ram was: a plate 1 m wide
    standing in the mouth is inside the U's hull, 20 mm above its floor and 25 mm from its
    walls: clear; lowered to 5 mm above the floor, a hit at that distance."""
    from dataclasses import replace

    from inspectsdk.robot import Robot
    from inspectsdk.robot.chain import Shape
    from inspectsdk.testing import ToyArmKinematics

    toy = toy_robot()
    d = toy.description
    u, ram = u_channel(), d.chain.shapes[0]
    hull = trimesh.Trimesh(u.vertices).convex_hull.vertices
    link = Shape(ram.link, "mesh", (), ram.origin, hull, "channel", (u.vertices, u.faces))
    d = replace(d, chain=replace(d.chain, shapes=(link, *d.chain.shapes[1:])))
    robot = Robot(d, ToyArmKinematics(d))
    q = np.array(d.home)[None].repeat(3, axis=0)
    T = d.chain.link_poses(q[:1])[0][d.chain.links.index(ram.link)] @ ram.origin

    def plate_above_the_floor(gap: float):
        plate = box_part((0.01, 1.0, 1.0), T[:3, 3] + (0.0, 0.0, 0.02 + gap + 0.5))
        return check_collisions(robot, path(q), plate, table_z_m=None, every_pose=True)

    report = plate_above_the_floor(0.02)
    assert report.ok and report.clearance_m[0] == pytest.approx(0.02, abs=1e-6)
    assert report.closest[0] == ("channel", "part")
    report = plate_above_the_floor(0.005)
    assert [(h.shape, h.obstacle) for h in report.hits] == [("channel", "part")]
    assert report.hits[0].distance_m == pytest.approx(0.005, abs=1e-6)


def test_the_winding_number_says_inside_and_outside():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    tri = sphere.vertices[sphere.faces]
    assert _coal.winding(tri, np.zeros(3)) == pytest.approx(1.0)
    assert _coal.winding(tri[:, ::-1], np.zeros(3)) == pytest.approx(-1.0)  # wound inward
    assert abs(_coal.winding(tri, np.array([0.3, 0.0, 0.0]))) < 1e-9


def test_the_surface_bound_is_a_lower_bound():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.1)  # ~16 mm edges: split
    bound = _coal.SurfaceBound(sphere.vertices, sphere.faces, max_edge_m=0.005)
    rng = np.random.default_rng(2)
    p = rng.normal(size=(200, 3))
    p *= (0.1 + rng.uniform(0.0, 0.1, (200, 1))) / np.linalg.norm(p, axis=1, keepdims=True)
    from scipy.spatial import cKDTree

    near = cKDTree(dense(sphere, 0.0005)).query(p)[0]  # the distance, to 0.5 mm
    b = bound(p, 0.0)
    assert (b <= near - 0.0003).all()  # the true distance is within 0.3 mm below ``near``
    assert (near - b).max() < 0.006


def test_the_spheres_that_cover_a_mesh_shape_hold_it():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(300, 3)) * (0.2, 0.04, 0.03)  # a long, thin hull at an angle
    v = v @ trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3].T
    hull = trimesh.Trimesh(v).convex_hull
    centres, r = _coal.cover("convex", (), hull.vertices)
    points = np.concatenate([hull.vertices, hull.sample(2000, seed=4)])
    # every point of the hull, its surface's included, lies in one of the spheres
    assert (np.linalg.norm(points[:, None] - centres[None], axis=2).min(axis=1) <= r).all()
    assert r < 0.5 * hull.bounding_sphere.primitive.radius  # finer than one sphere


def test_far_from_a_large_mesh_the_clearance_is_a_bound_and_said_so(monkeypatch):
    from inspectsdk import collision

    robot, part = toy_robot(), box_part()
    q = path(sweep(0.3, 0.3))  # the housing 0.25 m above the top: beyond margin + NEAR_M
    every = check_collisions(robot, q, part, table_z_m=None, every_pose=True)
    exact = check_collisions(robot, q, part, table_z_m=None)
    assert exact.exact[0] and exact.clearance_m[0] == pytest.approx(every.clearance_m[0])
    monkeypatch.setattr(collision, "LARGE_FACES", 10)  # the box counts as a large mesh
    bound = check_collisions(robot, q, part, table_z_m=None)
    assert bound.ok and not bound.exact[0]
    m = collision.MARGIN_M + collision.NEAR_M
    assert m <= bound.clearance_m[0] <= every.clearance_m[0]  # a lower bound, far enough
    assert ">= " in bound.report() and ">= " not in exact.report()
    assert bound.summary()["exact"] == {"0": False}
    assert bound.smallest() == (bound.clearance_m[0], False)
    assert bound.smallest_text().startswith(">= ")


def test_a_mesh_model_is_built_once_and_again_when_the_mesh_changes():
    from inspectsdk import collision

    robot, part = toy_robot(), box_part()
    q = path(sweep(0.15, 0.15))
    first = check_collisions(robot, q, part, table_z_m=None)
    bvh = collision._MODELS[part][1]
    again = check_collisions(robot, q, part, table_z_m=None)
    assert collision._MODELS[part][1] is bvh  # kept
    assert again.clearance_m == first.clearance_m
    part.vertices[:, 2] += 0.02  # the top 20 mm higher: a new model, a new answer
    moved = check_collisions(robot, q, part, table_z_m=None)
    assert collision._MODELS[part][1] is not bvh
    assert moved.clearance_m[0] == pytest.approx(first.clearance_m[0] - 0.02, abs=1e-6)


def test_bad_input_is_refused_with_a_clear_error():
    robot, part = toy_robot(), box_part()
    with pytest.raises(CollisionError, match="margin"):
        check_collisions(robot, path(sweep(0.15, 0.15)), part, margin_m=float("nan"))
    with pytest.raises(CollisionError, match="not a path"):
        check_collisions(robot, np.zeros((3, 6)), part)  # type: ignore[arg-type]


def post_on_a_plate():
    plate = trimesh.creation.box((0.3, 0.1, 0.01))
    plate.apply_translation((0, 0, 0.005))
    post = trimesh.creation.cylinder(0.02, 0.15, sections=32)
    post.apply_translation((0.05, 0, 0.075))
    m = trimesh.util.concatenate([plate, post])
    with pytest.warns(UserWarning, match="bodies"):
        return from_arrays(m.vertices, m.faces, "post_on_a_plate")


def test_a_pass_stops_before_the_housing_meets_a_tall_post():
    part, sensor = post_on_a_plate(), SensorSpec(n_points=256)
    plan = plan_passes(part, [centre_pass(part)], sensor, policy="feedback")
    tr = plan[0]
    assert tr.status == "housing"
    # the last pose kept is clear of the post, which starts at x = 0.03 m
    from inspectsdk._coal import housing_hit

    assert housing_hit(part, tr.T_part_sensor, sensor, 0.005) is None
    assert tr.T_part_sensor[-1, 0, 3] < 0.03


def test_the_housing_check_finds_the_first_pose_within_the_margin_that_the_distance_finds():
    """coal's collision test with a margin (what the planner asks at every step) against
    coal's distance, pose by pose, down a tilted path onto a box's top face."""
    part, sensor = box_part(), SensorSpec(n_points=64)
    check = _coal.HousingCheck(part, sensor)
    n, margin = 400, 0.005
    T = np.tile(np.eye(4), (n, 1, 1))
    c, s = np.cos(0.3), np.sin(0.3)  # pitched 0.3 rad about y: a corner leads down
    T[:, :3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    T[:, 0, 3] = np.linspace(-0.05, 0.05, n)
    T[:, 2, 3] = np.linspace(0.25, 0.05, n)
    d = np.array([check.exact(t @ check.T_sensor_box) for t in T])
    assert d.max() > 0.05 and d.min() < 0  # from well clear to an overlap
    np.testing.assert_array_equal(check.clear(T, margin), d >= margin)
    assert _coal.housing_hit(part, T, sensor, margin) == int(np.flatnonzero(d < margin)[0])
    assert _coal.housing_hit(part, T[:50], sensor, margin) is None
    assert _coal.housing_hit(part, T[:0], sensor, margin) is None


def test_find_placement_on_the_toy_arm():
    from inspectsdk.placement import PlacementError, find_placement

    robot, part = toy_robot(reach_m=0.6), box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.025))
    sensor = SensorSpec(n_points=64)
    plan = plan_passes(part, [centre_pass(part)], sensor, policy="feedback")
    found = find_placement(plan, robot, part, sensor, step_m=0.2, yaws=2, finalists=2)
    best = found.best
    assert best is not None and best.ok and best.motion_s is not None
    # the gantry's x-y travel is +-0.6 m: a part centred beyond it is screened out
    beyond = [p for p in found if abs(p.x_m) > 0.7 or abs(p.y_m) > 0.7]
    assert beyond and not any(p.screened for p in beyond)
    assert "--part-pose" not in found.report()  # the report lists placements, not CLI flags
    with pytest.raises(PlacementError, match="yaws"):
        find_placement(plan, robot, part, sensor, yaws=0)


def test_a_part_whose_origin_is_not_at_its_foot_is_placed_on_the_table():
    """A mesh centred on its origin (half of it below z = 0, as many CAD exports are) rests
    on the table in the search's placements, not sunk into it: they work and clear it."""
    from inspectsdk.placement import find_placement

    robot, part = toy_robot(reach_m=0.6), box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.0))
    sensor = SensorSpec(n_points=64)
    plan = plan_passes(part, [centre_pass(part)], sensor, policy="feedback")
    search = dict(step_m=0.2, yaws=1, finalists=1)
    for table_z in (0.0, 0.1):
        found = find_placement(plan, robot, part, sensor, table_z_m=table_z, **search)
        assert found.best is not None and found.best.ok
        assert {round(float(p.T_base_part[2, 3]), 9) for p in found} == {table_z + 0.025}
    # a start pose given keeps its height
    given = find_placement(plan, robot, part, sensor, T_start=np.eye(4), **search)
    assert {float(p.T_base_part[2, 3]) for p in given} == {0.0}


def test_a_plan_no_placement_reaches_splits_in_two_setups_that_do():
    """Passes 0.7 m apart on the toy arm's gantry of +-0.3 m: no one placement takes both,
    one setup per pass does (split by what the closest candidate reaches, or by where the
    passes lie); one pass is not split."""
    from inspectsdk import Pass
    from inspectsdk.placement import Placement, PlacementError, find_placement, split_setups

    robot, part = toy_robot(reach_m=0.3), box_part((0.9, 0.1, 0.05), (0.0, 0.0, 0.025))
    sensor = SensorSpec(n_points=64)
    passes = [Pass((x, -0.04, 0.0), (x, 0.04, 0.0)) for x in (-0.35, 0.35)]
    plan = plan_passes(part, passes, sensor, policy="feedback")
    search = dict(step_m=0.1, yaws=1, finalists=1)
    whole = find_placement(plan, robot, part, sensor, **search)
    assert whole.best is None and whole[0].reachable == pytest.approx(0.5)
    one, two = split_setups(plan, robot, part, sensor, whole[0], **search)
    assert sorted(one.passes + two.passes) == [0, 1] and len(one.passes) == 1
    for setup in (one, two):
        assert setup.best is not None and setup.best.ok
        sub = setup.plan(plan)
        assert len(sub) == 1 and sub[0] is plan[setup.passes[0]]
        assert robot.solve(sub, setup.best.T_base_part).ok
    # a closest candidate that reaches no pass: the passes either side along the part's length
    far = np.eye(4)
    far[0, 3] = 5.0
    nowhere = Placement(far, 5.0, 0.0, 0.0, 0.0, -1.0, 0.0)
    one, two = split_setups(plan, robot, part, sensor, nowhere, **search)
    assert (one.passes, two.passes) == ((0,), (1,))
    assert one.best is not None and two.best is not None
    with pytest.raises(PlacementError, match="has 1 pass: nothing to split"):
        split_setups(plan_passes(part, passes[:1], sensor, policy="feedback"), robot, part)


def test_passes_no_two_setups_take_split_in_three():
    from inspectsdk import Pass
    from inspectsdk.placement import PlacementError, split_setups

    robot, part = toy_robot(reach_m=0.3), box_part((1.6, 0.1, 0.05), (0.0, 0.0, 0.025))
    sensor = SensorSpec(n_points=64)
    passes = [Pass((x, -0.04, 0.0), (x, 0.04, 0.0)) for x in (0.7, -0.7, 0.0)]
    plan = plan_passes(part, passes, sensor, policy="feedback")
    search = dict(step_m=0.1, yaws=1, finalists=1)
    two = split_setups(plan, robot, part, sensor, **search)
    assert len(two) == 2 and any(s.best is None for s in two)  # the first split, failed
    tried: list = []
    three = split_setups(plan, robot, part, sensor, most=3, on_setup=tried.append, **search)
    assert sorted(s.passes for s in three) == [(0,), (1,), (2,)]
    # each search is told once, as it ends, the setups it returns among them
    assert len({s.passes for s in tried}) == len(tried) >= 4
    assert {s.passes for s in three} <= {s.passes for s in tried}
    assert all(s.best is not None for s in tried if s.passes in {t.passes for t in three})
    assert all(s.best is not None and robot.solve(s.plan(plan), s.best.T_base_part).ok
               for s in three)  # fmt: skip
    with pytest.raises(PlacementError, match="split in 2 setups or more"):
        split_setups(plan, robot, part, sensor, most=1)
    # out of searches after the first split: that split, with a warning
    with pytest.warns(UserWarning, match="in 2 placement searches; stopped there"):
        first = split_setups(plan, robot, part, sensor, most=3, searches=2, **search)
    assert [s.passes for s in first] == [s.passes for s in two]
    assert any(s.best is None for s in first)
    with pytest.raises(PlacementError, match="searches"):
        split_setups(plan, robot, part, sensor, most=3, searches=1)


def test_a_placement_near_a_singularity_says_so():
    from inspectsdk.placement import MIN_MANIPULABILITY, Placement

    T = np.eye(4)
    near = Placement(T, 0.1, 0.0, 0.0, 1.0, 0.5 * MIN_MANIPULABILITY, 0.1)
    assert not near.screened
    assert str(near).endswith(f"(below {MIN_MANIPULABILITY:g}: near a singularity)")
    clear = Placement(T, 0.1, 0.0, 0.0, 0.9, 2 * MIN_MANIPULABILITY, 0.1)
    assert "singularity" not in str(clear) and "90 % of the sampled poses" in str(clear)
    assert "singularity" not in str(Placement(T, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0))  # none reached


def test_manipulability_takes_the_arms_size_out():
    """The linear rows count in units of the arm's reach: an arm twice as large (its
    Jacobian's linear rows doubled) scores the same, and a lost direction scores 0."""
    from inspectsdk.placement import manipulability

    rng = np.random.default_rng(3)
    J = rng.normal(size=(4, 6, 6))
    big = J.copy()
    big[:, :3] *= 2.0
    assert manipulability(big, 1.4) == pytest.approx(manipulability(J, 0.7), rel=1e-12)
    for L in (0.5, 1.0, 1.5):
        assert manipulability(np.diag([L, L, L, 1, 1, 1])[None], L) == pytest.approx(1.0)
    J[2, :, 4] = 0.0  # one joint that moves nothing: a singularity
    kept = J.copy()
    assert manipulability(J, 0.7) == pytest.approx(0.0, abs=1e-12)
    assert np.array_equal(J, kept) and manipulability(J[:2], 0.7) > 0.0


def test_a_placement_whose_motion_cannot_be_timed_is_a_failed_finalist(monkeypatch):
    """toppra may find a move infeasible at one placement (an instance that is not
    controllable): that finalist fails with the reason, the search goes on to the next."""
    import inspectsdk.timing as timing
    from inspectsdk.placement import find_placement

    robot, part = toy_robot(reach_m=0.6), box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.025))
    sensor = SensorSpec(n_points=64)
    plan = plan_passes(part, [centre_pass(part)], sensor, policy="feedback")
    real, calls = timing.time_parameterize, []

    def first_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise timing.TimingError("move between passes", "toppra found no feasible one")
        return real(*args, **kwargs)

    monkeypatch.setattr(timing, "time_parameterize", first_fails)
    found = find_placement(plan, robot, part, sensor, step_m=0.2, yaws=2, finalists=2)
    failed = [p for p in found if p.failure.startswith("not timed: ")]
    assert len(failed) == 1 and "toppra" in failed[0].failure
    assert found.best is not None and found.best.ok


@pytest.mark.parametrize("policy, roll", [("default", None), ("feedback", None), ("paper", False)])
def test_a_pass_over_a_floor_with_no_room_at_the_standoff_backs_away(trough, policy, roll):
    from inspectsdk._coal import housing_hit
    from inspectsdk.scan.config import HOLD_SLACK_M, HOUSING_LIFT_M, HOUSING_MARGIN_M

    part, sensor = trough, SensorSpec(n_points=256)
    p = centre_pass(part)
    plan = plan_passes(part, [p], sensor, policy=policy, roll=roll)
    tr = plan[0]
    assert tr.status == "complete" and len(tr) > 200  # from its first pose, rolling or not
    # the housing keeps its margin from the walls all along
    assert housing_hit(part, tr.T_part_sensor, sensor, HOUSING_MARGIN_M) is None
    # the sensor stands off from the floor (z = 0.01) by the least lift that gives the
    # housing its margin (and the planner's slack) over the walls' tops, 5 mm above it at W_d
    over = tr.T_part_sensor[:, 2, 3] - 0.01 - sensor.working_distance_m
    least = HOUSING_MARGIN_M + HOLD_SLACK_M - 0.005
    assert least - 1e-4 < over.min() and over.max() < least + 1e-3 < HOUSING_LIFT_M
    # the floor is scanned, within the depth of field
    m = evaluate(part, plan, sensor, noise=False)
    assert m.n_points > 100 * len(tr)
    assert m.distance_mae_mm < 1e3 * HOUSING_LIFT_M
    # without the lift the pass stops at its first pose
    stopped = plan_passes(part, [p], sensor, policy=policy, roll=roll, housing_lift_m=0.0)[0]
    assert stopped.status == "housing" and len(stopped) == 0
    with pytest.raises(ValueError, match="housing_lift_m"):
        plan_passes(part, [p], sensor, policy=policy, housing_lift_m=float("nan"))
    with pytest.raises(ValueError, match="housing_lift_m"):
        plan_passes(part, [p], sensor, policy=policy, housing_lift_m=None)  # type: ignore[arg-type]
