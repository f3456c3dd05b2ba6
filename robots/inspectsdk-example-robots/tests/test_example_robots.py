"""The UR5, UR10 and Panda read from example-robot-data's URDFs, and the UR10 on the car door."""

import itertools

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import _plugins
from inspectsdk.robot import load_robot


def test_registered_by_name():
    assert {"ur5", "ur10", "panda"} <= set(_plugins.available("inspectsdk.robots"))


def test_example_robot_data_is_read_in_place():
    from inspectsdk_example_robots import panda, ur5

    d = ur5()
    assert "example-robot-data" in str(d.urdf_path) and d.urdf_path.is_file()
    assert panda().dof == 7 and d.dof == 6


def test_car_door_on_a_fixture_is_reached_by_the_ur10():
    """The benchmark's placement: the outermost passes (the hardest) reach with no jump."""
    pytest.importorskip("inspectsdk_pinocchio", reason="the pinocchio kinematics plugin")
    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    passes = isk.boustrophedon(door, sensor)
    plan = isk.plan_passes(door, [passes[0], passes[-1]], sensor, policy="straight")
    T_bp = np.eye(4)  # standing up 0.8 m in front of the base, centre 0.2 m up
    T_bp[:3, :3] = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T_bp[:3, 3] = [0.8, 0.0, 0.2]
    joints = load_robot("ur10", "pinocchio").solve(plan, T_bp)
    assert joints.ok, joints.report()
    assert all(len(p.q) > 2000 for p in joints)


def test_a_cb_series_program_runs_at_125_hz(tmp_path):
    """The UR10 of example-robot-data is a CB-series arm: its trajectory is sampled at its
    controller's 125 Hz, and so is the time of its program's waypoints."""
    pytest.importorskip("inspectsdk_pinocchio", reason="the pinocchio kinematics plugin")
    from inspectsdk.export import waypoints

    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="feedback")
    robot = load_robot("ur10", "pinocchio")
    assert robot.description.control_rate_hz == 125.0
    joints = robot.solve(plan, robot.description.T_base_part)
    assert joints.ok, joints.report()
    tr = isk.time_parameterize(joints, robot)
    assert tr.rate_hz == 125.0
    dt = np.diff(tr.t)  # 8 ms apart; a segment's last sample at its end, sooner
    assert np.median(dt) == pytest.approx(1 / 125) and dt.max() <= 1 / 125 + 1e-9
    text = isk.export(tr, tmp_path / "ur10.script").read_text()
    assert "servoj(q, t=0.0080, lookahead_time=0.1, gain=300)" in text  # tick(): one period
    t = [float(ln.split("], ")[1][:-1]) for ln in text.splitlines() if ln.startswith("  step(")]
    ticks = text.count("  tick(")
    assert len(t) + ticks == len(waypoints(tr, 5e-5 - 5e-6)) - 1 and min(t) >= 1 / 125 - 1e-4


def test_a_mesh_link_is_checked_against_small_and_large_pieces():
    """The UR10's links are bounded by their meshes' convex hulls: a cube small enough to
    lie inside the upper arm, beside a plate far away, is a hit (the check asks the hull
    itself, not its surface); a long bar through the arm is a hit where it crosses the
    arm's own triangles (an overlap of a depth not known)."""
    from inspectsdk import _coal
    from inspectsdk.collision import check_collisions
    from inspectsdk.part import from_arrays
    from inspectsdk.robot import JointPath, JointPaths
    from inspectsdk.testing import box_part

    robot = load_robot("ur10", "pinocchio")
    d = robot.description
    q = np.array(d.home)[None].repeat(3, axis=0)
    T_link = d.chain.link_poses(q[:1])[0]
    shape = next(s for s in d.chain.shapes if s.link == "upper_arm_link")
    T = T_link[d.chain.links.index("upper_arm_link")] @ shape.origin
    centre = T[:3, :3] @ shape.vertices.mean(axis=0) + T[:3, 3]
    jp = JointPaths(
        (JointPath(q, np.ones(3, bool), (), 0, np.arange(3)),), "ur10", np.eye(4), d.T_flange_sensor
    )
    tiny = box_part((0.004, 0.004, 0.004), centre)
    plate = box_part((1.0, 1.0, 0.01), centre + np.array([3.0, 0.0, 0.0]))
    both = from_arrays(
        np.concatenate([tiny.vertices, plate.vertices]),
        np.concatenate([tiny.faces, plate.faces + len(tiny.vertices)]),
        name="cube and plate",
    )
    report = check_collisions(robot, jp, both, table_z_m=None)
    assert ("upper_arm_link", "part") in {(h.shape, h.obstacle) for h in report.hits}
    bar = box_part((2.0, 0.02, 0.02), centre)  # longer than the arm is wide
    report = check_collisions(robot, jp, bar, table_z_m=None, every_pose=True)
    depth = min(h.distance_m for h in report.hits if h.shape == "upper_arm_link")
    assert depth == _coal.CROSSING_M
    assert "upper_arm_link and the part: overlap" in report.report()
    own = _coal.Distance(_coal.mesh(*shape.surface), _coal.mesh(bar.vertices, bar.faces))
    assert own(T) == 0  # coal's distance between crossing triangles


def test_the_doors_passes_are_turned_to_shorten_the_moves(monkeypatch):
    """On the door's raster the UR10's wrist 1 comes out of each pass's own IK search 3.6 rad
    from where the pass before ended; a whole turn on it makes that 2.7 rad: the same poses,
    and no joint turns further over the moves between passes than unturned."""
    pytest.importorskip("inspectsdk_pinocchio", reason="the pinocchio kinematics plugin")
    from inspectsdk.robot import ik

    door = isk.parts.car_door()
    sensor = isk.SensorSpec(n_points=64)
    plan = isk.plan_passes(door, isk.boustrophedon(door, sensor)[:3], sensor, policy="straight")
    T_bp = np.eye(4)
    T_bp[:3, :3] = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T_bp[:3, 3] = [0.8, 0.0, 0.2]
    robot = load_robot("ur10")
    turned = robot.solve(plan, T_bp)
    monkeypatch.setattr(ik, "_turned", lambda qs, *args: qs)
    as_solved = robot.solve(plan, T_bp)
    assert turned.ok and as_solved.ok

    def moves(j):
        return np.array([np.abs(b.q[0] - a.q[-1]) for a, b in itertools.pairwise(j.paths)])

    # per joint, the turning over both moves: no more, and on wrist 1 (6.7 rad) 0.8 less
    assert (moves(turned).sum(axis=0) <= moves(as_solved).sum(axis=0) + 1e-9).all()
    assert moves(turned).sum() < moves(as_solved).sum() - 0.5
    for a, b in zip(turned, as_solved, strict=True):  # whole turns: the same poses
        turns = (a.q - b.q) / (2 * np.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)
        T_fs = robot.description.T_flange_sensor
        for i in (0, len(a.q) - 1):
            np.testing.assert_allclose(
                robot.kinematics.forward(a.q[i]) @ T_fs,
                robot.kinematics.forward(b.q[i]) @ T_fs,
                atol=1e-9,
            )


def test_a_pass_starts_on_a_branch_that_keeps_the_arm_above_its_base():
    """A pose low beside the UR5 whose IK branch nearest the home pose points the upper arm
    down under the shoulder (through the table): the pass starts on a branch that keeps every
    link above the plane the arm stands on."""
    from inspectsdk.plan import Plan, SensorTrajectory
    from inspectsdk.robot.ik import BASE_CLEARANCE_M

    robot = load_robot("ur5")
    d = robot.description
    q_low = np.array([0.78, -4.078, 1.807, -0.215, -0.891, 1.122])  # upper arm pointing down
    assert d.chain.lowest_z(q_low[None])[0] < -0.1
    T = robot.kinematics.forward(q_low) @ d.T_flange_sensor
    Ts = np.stack([T, T])
    Ts[1, :3, 3] += 0.001 * T[:3, 1]
    there = isk.Pass(tuple(Ts[0, :3, 3]), tuple(Ts[1, :3, 3]))
    plan = Plan((SensorTrajectory(Ts, np.zeros(2), np.arange(2), there),), isk.SensorSpec(), "x")
    q = robot.solve(plan, np.eye(4))[0].q
    assert np.isfinite(q).all()
    assert d.chain.lowest_z(q).min() >= BASE_CLEARANCE_M
    np.testing.assert_allclose(robot.kinematics.forward(q[0]) @ d.T_flange_sensor, T, atol=1e-9)
    # the branch nearest the home pose is the low one
    home = d.home
    found = [robot.kinematics.inverse(T @ np.linalg.inv(d.T_flange_sensor), home)]
    assert d.chain.lowest_z(np.array(found))[0] < BASE_CLEARANCE_M


def test_the_ur5s_mesh_links_whose_hulls_meet_are_settled_by_their_meshes():
    """At this pose the UR5's forearm and wrist 2 hulls overlap by 10 mm while the meshes
    keep 11 mm apart (trimesh's closest points agree): the check against itself is clear.
    Where the forearm's and wrist's meshes cross (points of one inside the other), it is a
    hit."""
    import trimesh

    from inspectsdk import _coal
    from inspectsdk.collision import CollisionScene, _in_frame_of, check_collisions
    from inspectsdk.robot import JointPath, JointPaths

    robot = load_robot("ur5", "pinocchio")
    d = robot.description
    scene = CollisionScene(robot, None, isk.SensorSpec(), d.T_flange_sensor, None, None)
    names = [s[0] for s in scene.shapes]
    q = np.array([-4.076, -5.392, -2.674, -5.415, -5.153, 4.198])
    poses = d.chain.link_poses(q[None])[0]
    a, b = names.index("forearm_link"), names.index("wrist_2_link")
    (_, la, Ta, hull_a, _), (_, lb, Tb, hull_b, _) = scene.shapes[a], scene.shapes[b]
    T = _in_frame_of(poses[lb] @ Tb, poses[la] @ Ta)  # the forearm in the wrist's frame
    assert _coal.Distance(hull_a, hull_b)(T) < -0.009
    fine = scene._pair_distance(a, b, poses)
    surface = {s.name: s.surface for s in d.chain.shapes}
    forearm = trimesh.Trimesh(*surface["forearm_link"])
    wrist = trimesh.Trimesh(*surface["wrist_2_link"])
    from scipy.spatial import cKDTree

    def dense(m):  # points on the surface about 0.7 mm apart
        return trimesh.sample.sample_surface_even(m, int(m.area / 5e-7), seed=0)[0]

    near = cKDTree(dense(wrist)).query(dense(forearm) @ T[:3, :3].T + T[:3, 3])[0].min()
    assert 0.01 < fine <= near + 1e-9 and near < fine + 0.002
    assert scene.self_distance(q, 1.0) == pytest.approx(fine, abs=1e-9)

    def own_hits(q_path):
        jp = JointPath(q_path, np.ones(len(q_path), bool), (), 0, np.arange(len(q_path)))
        paths = JointPaths((jp,), "ur5", np.eye(4), d.T_flange_sensor)
        report = check_collisions(robot, paths, None, table_z_m=None, every_pose=True)
        return report, [h for h in report.hits if h.obstacle in names]

    report, hits = own_hits(q[None].repeat(3, axis=0))
    assert not hits and report.self_clearance_m == pytest.approx(fine, abs=1e-9)
    crossed = np.array([-0.847, 2.127, -0.485, 1.674, 5.874, 2.3])  # the meshes cross
    poses = d.chain.link_poses(crossed[None])[0]
    T = _in_frame_of(poses[lb] @ Tb, poses[la] @ Ta)
    assert wrist.contains(dense(forearm) @ T[:3, :3].T + T[:3, 3]).any()
    report, hits = own_hits(crossed[None].repeat(3, axis=0))
    assert ("forearm_link", "wrist_2_link") in {(h.shape, h.obstacle) for h in hits}
    assert "forearm_link and the wrist_2_link: overlap" in report.report()
