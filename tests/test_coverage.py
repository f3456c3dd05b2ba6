"""Surface coverage (inspectsdk.coverage) and coverage passes (inspectsdk.coverage_passes)."""

import dataclasses
import itertools
import math

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import parts
from inspectsdk.coverage import (
    REASONS,
    RegionError,
    coverage_radius_m,
    housing_fits,
    sample_surface,
    select_faces,
    surface_coverage,
)
from inspectsdk.coverage_passes import candidate_views
from inspectsdk.policy import PolicyError
from inspectsdk.testing import box_part, boxes_part

SENSOR = isk.SensorSpec()


@pytest.fixture(scope="module")
def plate():
    """A 300 × 200 mm plate, 20 mm thick, its top at z = 0.02, resting on z = 0."""
    return box_part((0.3, 0.2, 0.02), (0.0, 0.0, 0.01), name="plate")


def _top(part):
    return select_faces(part, normal=(0, 0, 1), angle_deg=1.0)


def test_radius_from_the_point_spacing():
    assert coverage_radius_m(SENSOR) == pytest.approx(3 * SENSOR.profile_spacing_m)
    wide = SENSOR.line_width_m / SENSOR.n_points * 64
    assert coverage_radius_m(SENSOR, cloud_stride=64) == pytest.approx(3 * wide)


def test_samples_spread_evenly_and_add_up_to_the_area(plate):
    s = sample_surface(plate, spacing_m=2e-3)
    assert s.area_m2.sum() == pytest.approx(plate.area)
    top = s.take(s.normals[:, 2] > 0.99)
    assert top.area_m2.sum() == pytest.approx(0.3 * 0.2)
    # uniform on the top: a quarter of it holds a quarter of its samples
    quarter = (top.points[:, 0] > 0) & (top.points[:, 1] > 0)
    assert quarter.mean() == pytest.approx(0.25, abs=0.01)
    coarse = sample_surface(plate, spacing_m=1e-4, max_samples=5000)
    assert len(coarse) <= 5000 + len(plate.faces) and coarse.spacing_m > 1e-4


def test_known_answer_of_a_grid_of_points(plate):
    """Points on a 0.5 mm grid over the strip |y| <= 25 mm of the top: the covered share is
    the strip widened by the radius at both edges, over the top's area."""
    x, y = np.meshgrid(np.arange(-0.15, 0.15, 5e-4), np.arange(-0.025, 0.025 + 1e-9, 5e-4))
    pts = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.02)], 1)
    r = coverage_radius_m(SENSOR)
    cov = surface_coverage(plate, pts, [(0, 0, -1)], SENSOR, region=_top(plate))
    assert cov.share == pytest.approx((0.05 + 2 * r) / 0.2, abs=0.01)
    # the default region from above is the top (the sides are at 90°): the same answer
    default = surface_coverage(plate, pts, [(0, 0, -1)], SENSOR)
    assert default.default_region and default.region_m2 == pytest.approx(0.06, rel=1e-6)
    assert default.share == pytest.approx(cov.share, abs=0.01)
    # per face: the faces under the strip are partly covered, the ones beside it not at all
    top = _top(plate)
    assert np.isfinite(cov.face_share[top]).all()
    assert np.isnan(np.delete(cov.face_share, top)).all()
    # no passes given: all that is missed is in sight, in no pass's strip
    missed = cov.region_m2 * (1 - cov.share)
    assert cov.uncovered_m2["between passes"] == pytest.approx(missed, rel=1e-6)
    assert set(cov.uncovered_m2) == set(REASONS)


def test_a_simulated_pass_over_a_plate(plate):
    """The real path: one centre pass, planned and simulated, covers a strip one line wide."""
    passes = [isk.centre_pass(plate)]
    plan = isk.plan_passes(plate, passes, SENSOR, policy="straight")
    m = isk.evaluate(plate, plan, region=_top(plate))
    expected = (SENSOR.line_width_m + 2 * coverage_radius_m(SENSOR)) / 0.2
    assert m.surface_coverage == pytest.approx(expected, abs=0.02)
    assert 0.0 < m.coverage_map.share < 1.0
    assert m.summary()["surface_coverage"] == m.surface_coverage
    # the rest of the top lies beside the pass's strip
    assert m.coverage_map.uncovered_m2["between passes"] == pytest.approx(
        0.06 * (1 - m.surface_coverage), rel=0.05
    )


def test_uncovered_reasons_beyond_the_limit_and_occluded():
    """A bottom face is beyond the incidence limit from above; the floor of a deep, narrow
    slot is in no line of sight of the camera from above."""
    plate = box_part((0.3, 0.2, 0.02), (0.0, 0.0, 0.01))
    bottom = select_faces(plate, normal=(0, 0, -1), angle_deg=1.0)
    cov = surface_coverage(plate, np.zeros((0, 3)), [(0, 0, -1)], SENSOR, region=bottom)
    assert cov.share == 0.0
    assert cov.uncovered_m2["beyond the incidence limit"] == pytest.approx(0.06)
    # a pit 4 mm square and 60 mm deep: its floor hides from the camera, not the laser
    xs = np.array([-0.1, -0.0021, -0.002, 0.002, 0.0021, 0.1])
    zs = np.full((6, 6), 0.08)
    zs[2:4, 2:4] = 0.02
    part = isk.part.from_arrays(*parts.heightfield_solid(xs, xs, zs), name="pit")
    floor = select_faces(
        part, normal=(0, 0, 1), box=((-0.002, -0.002, 0.019), (0.002, 0.002, 0.021))
    )
    cov = surface_coverage(part, np.zeros((0, 3)), [(0, 0, -1)], SENSOR, region=floor)
    assert cov.uncovered_m2["occluded"] == pytest.approx(cov.region_m2)
    # without a region the pit's floor is no part of what the sensor can see
    seen = surface_coverage(part, np.zeros((0, 3)), [(0, 0, -1)], SENSOR)
    assert seen.region_m2 < part.area_faces[select_faces(part, normal=(0, 0, 1))].sum()


def test_a_pass_that_stopped_before_its_first_profile(plate):
    """The strip of a pass with no profile is "after the pass stopped", not "between
    passes"; the plate's top beyond the strip stays between passes."""
    p = isk.Pass((-0.15, 0.0, 0.05), (0.15, 0.0, 0.05))
    cov = surface_coverage(
        plate,
        np.zeros((0, 3)),
        [(0, 0, -1)],
        SENSOR,
        region=_top(plate),
        trajectories=[(np.zeros((0, 4, 4)), p)],
    )
    stopped, between = (cov.uncovered_m2[r] for r in ("after the pass stopped", "between passes"))
    assert stopped == pytest.approx(0.3 * SENSOR.line_width_m, rel=0.03)
    assert between == pytest.approx(0.3 * 0.2 - 0.3 * SENSOR.line_width_m, rel=0.03)


def test_the_housing_needs_room():
    """From the side, a point 10 mm above the floor leaves no room for the housing below
    it; one 80 mm up does; from above, both fit."""
    part = box_part((0.2, 0.2, 0.2), (0.0, 0.0, 0.1))
    pts = np.array([[0.1, 0.0, 0.01], [0.1, 0.0, 0.08]])
    assert housing_fits(part, pts, np.array([-1.0, 0, 0]), SENSOR).tolist() == [False, True]
    top = np.array([[0.0, 0.0, 0.2], [0.05, 0.05, 0.2]])
    assert housing_fits(part, top, np.array([0, 0, -1.0]), SENSOR).all()


@pytest.mark.parametrize(("width", "fits"), [(0.11, False), (0.2, True)])
def test_the_housing_box_needs_room_in_a_pit(width, fits):
    """The floor of a pit 250 mm deep seen from above, at the far end of the depth of
    field: the housing's window is then 120 mm down the pit. A pit 110 mm wide holds a disc
    of the housing's half length but not its 100 x 140 mm footprint (offset 20 mm towards
    the camera) in any turn; one 200 mm wide holds it."""
    h = width / 2
    xs = np.array([-0.3, -h - 1e-3, -h, h, h + 1e-3, 0.3])
    zs = np.full((6, 6), 0.3)
    zs[2:4, 2:4] = 0.05
    pit = isk.part.from_arrays(*parts.heightfield_solid(xs, xs, zs), name="pit")
    floor = np.array([[0.0, 0.0, 0.05]])
    assert housing_fits(pit, floor, np.array([0, 0, -1.0]), SENSOR).tolist() == [fits]


def test_bad_regions(plate):
    with pytest.raises(RegionError, match="selects no face"):
        select_faces(plate, normal=(0, 0, 1), box=((1, 1, 1), (2, 2, 2)))
    with pytest.raises(RegionError, match="face ids must be integers"):
        select_faces(plate, faces=[0, 10_000])
    with pytest.raises(RegionError, match="face mask needs"):
        select_faces(plate, faces=np.ones(3, bool))
    with pytest.raises(RegionError, match="normal must be"):
        select_faces(plate, normal=(0, 0, 0))
    with pytest.raises(RegionError, match="selects no face"):
        isk.evaluate(plate, [np.eye(4)[None]], passes=[isk.centre_pass(plate)], region=[])
    bottom = select_faces(plate, normal=(0, 0, -1), angle_deg=1.0)
    with pytest.raises(RegionError, match="no candidate view sees its faces"):
        isk.plan_coverage(plate, region=bottom)


def test_candidate_views():
    v = candidate_views()
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0)
    assert (v[:, 2] <= 1e-12).all()  # never from below the horizon
    assert v[0].tolist() == [0.0, 0.0, -1.0]
    assert len(v) == 1 + 8 * 4
    with pytest.raises(ValueError, match="tilts must lie"):
        candidate_views((0.0, 120.0))


@pytest.fixture(scope="module")
def cube_scan():
    """A 150 mm cube on the table, its coverage passes planned, followed and scanned."""
    cube = box_part((0.15, 0.15, 0.15), (0.0, 0.0, 0.075), name="cube")
    passes = isk.plan_coverage(cube, SENSOR)
    plan = isk.plan_passes(cube, passes, SENSOR)
    return cube, passes, plan, isk.evaluate(cube, plan)


def test_the_cube_top_and_every_side_is_covered(cube_scan):
    cube, passes, plan, m = cube_scan
    # the top and the four sides (the bottom rests on the table)
    assert passes.seen_share == pytest.approx(1.0, abs=1e-3)
    assert passes.region_m2 == pytest.approx(5 * 0.15**2, rel=0.01)
    assert all(t.status == "complete" for t in plan)
    assert all(p.ends == "strip" for p in passes)  # each runs to where its strip leaves the face
    cov = m.coverage_map
    # what the views of the passes see: the faces but for a band along the table that only
    # views no pass was laid from see with the housing clear of the table
    assert 0.9 * 5 * 0.15**2 < cov.region_m2 <= 5 * 0.15**2 + 1e-9
    assert m.surface_coverage >= 0.95
    trajectories = [(t.T_part_sensor, t.scan_pass) for t in plan]
    full = surface_coverage(
        cube, m.cloud_points, candidate_views(), SENSOR, trajectories=trajectories
    )
    assert full.region_m2 == pytest.approx(5 * 0.15**2, rel=0.01)
    assert full.share >= 0.95
    for n in ((0, 0, 1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)):
        faces = select_faces(cube, normal=n, angle_deg=1.0)
        area = cube.area_faces[faces]
        share = float((cov.face_share[faces] * area).sum() / area.sum())
        assert share >= 0.9, (n, share)
    # the passes look from more than one side, each within the sensor's limits
    assert len(passes.views) >= 3
    assert {tuple(np.round(p.approach, 6)) for p in passes} == {
        tuple(np.round(v, 6)) for v in passes.views
    }
    # today's default passes see the top only
    default = isk.evaluate(cube, isk.plan_passes(cube, isk.default_passes(cube, SENSOR), SENSOR))
    full = surface_coverage(cube, default.cloud_points, candidate_views(), SENSOR)
    assert full.share < 0.3


def test_the_cube_sides_are_scanned_down_them_with_the_line_level(cube_scan):
    """The cube's sides rise from the table: a line along a side, rolled level, would put
    the housing below the table top near the side's foot, where the planner turns the roll
    back and the line stays tilted (2.7 mm distance MAE on the sides). Their passes run down
    the sides instead, one way, the line level across the face whatever the pitch, the pitch
    the planner may take going to 0 at the foot; the sides' points lie near the standoff."""
    _, passes, plan, m = cube_scan
    tilted = [i for i, p in enumerate(passes) if p.approach[2] > -0.99]
    assert len(tilted) >= 4
    for i in tilted:
        p = passes[i]
        assert p.direction[2] < -0.8  # down the side
        assert p.one_way  # planned only the way it was laid
        assert p.pitch_limit_deg is not None
        assert p.pitch_limit_deg[1] < p.pitch_limit_deg[0]  # less room near the table
        t = plan[i]
        assert t.status == "complete"
        assert np.degrees(np.abs(t.pitch_rad)).max() <= p.pitch_limit_deg[0] + 1.0
    sel = np.isin(m.cloud_pass, tilted)
    assert sel.any()
    assert float(np.abs(m.cloud_distance_errors_m[sel]).mean()) < 1e-3
    assert m.surface_coverage >= 0.95


def test_a_flat_face_and_the_pitch_its_housing_leaves_room_for():
    """A plate is flat, a cylinder's side is not; a pass's pitch limits follow what its
    samples allow, within 5°, down to 0 where the foot allows none over a longer stretch."""
    from inspectsdk.coverage import sample_surface
    from inspectsdk.coverage_passes import _flat, _pitch_limits

    plate = box_part((0.2, 0.1, 0.01), (0.0, 0.0, 0.005), name="plate")
    top = sample_surface(plate, select_faces(plate, normal=(0, 0, 1), angle_deg=1.0), 3e-3)
    assert _flat(top)
    import trimesh

    from inspectsdk.part import from_arrays

    c = trimesh.creation.cylinder(radius=0.05, height=0.1, sections=64)
    drum = from_arrays(c.vertices, c.faces, name="drum")
    side = sample_surface(drum, select_faces(drum, normal=(1, 0, 0), angle_deg=60.0), 3e-3)
    assert not _flat(side)
    u = np.linspace(0.0, 0.1, 11)
    foot = np.array([45.0] * 6 + [20.0, 20.0, 10.0, 0.0, 0.0])
    assert _pitch_limits(u, foot, 0.0, 0.1) == pytest.approx((45.0, 0.0))
    assert _pitch_limits(u, np.full(11, 45.0), 0.0, 0.1) is None
    longer = np.array([45.0] * 5 + [0.0] * 6)
    assert _pitch_limits(u, longer, 0.0, 0.1) == pytest.approx((0.0, 0.0))


def test_the_passes_are_ordered_nearest_first(cube_scan):
    """Five parallel passes, laid out of order and all one way: the tour takes them side by
    side, each the other way from the last (a boustrophedon), with 4 spacings of air."""
    from inspectsdk.coverage_passes import _order

    def laid(both: bool = True):
        segs = []
        for y in (0.0, 0.3, 0.1, 0.4, 0.2):
            s0, s1 = np.array([0.0, y, 0.1]), np.array([0.5, y, 0.1])
            segs.append((isk.Pass(tuple(s0), tuple(s1)), s0, s1, 0, both))
        return segs

    segs = laid()
    order, air = _order(segs, lever_m=0.1)
    assert order == [0, 2, 4, 1, 3]
    assert air == pytest.approx(0.4)
    starts = [segs[k][0].start[0] for k in order]
    assert starts == [0.0, 0.5, 0.0, 0.5, 0.0]
    # passes the housing has room for one way only keep it: each starts at x = 0
    segs = laid(both=False)
    order, air = _order(segs, lever_m=0.1)
    assert [segs[k][0].start[0] for k in order] == [0.0] * 5
    assert air == pytest.approx(4 * np.hypot(0.5, 0.1))
    _, passes, _, _ = cube_scan
    assert len(passes.view_of_pass) == len(passes)
    assert "passes from" in passes.report()


def test_coverage_of_a_curved_part_beats_the_default():
    """The drone body: the coverage passes see its flanks too."""
    part = parts.drone_body(step_m=2e-3)
    passes = isk.plan_coverage(part, SENSOR)
    assert passes.seen_share > 0.99
    assert 1 < len(passes.views) <= 12
    dirs = {tuple(np.round(p.approach, 3)) for p in passes}
    assert (0.0, 0.0, -1.0) in dirs
    assert all(math.isfinite(p.length_m) and p.length_m >= 0.04 - 1e-9 for p in passes)


@pytest.mark.parametrize("kind", parts.CLOSED_SHAPES)
def test_closed_shapes_are_closed_and_rest_on_the_table(kind):
    p = parts.closed_shape(np.random.default_rng(3), kind)
    assert p.is_watertight
    assert p.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(p.bounds[:, :2].mean(axis=0), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="closed_shape"):
        parts.closed_shape(np.random.default_rng(0), "torus")


def test_a_standing_cylinder_is_scanned_around_with_the_line_rolled_along_it():
    """The planner rolls to level the line, so a side's tilt across the line costs nothing
    and its curvature does: the side passes run around the cylinder (the line along its
    straight generators), and the scan's distance error drops several times against
    passes laid for a planner that does not roll, planned without the roll. The cylinder
    stands on a post, the table far below (beside a table the housing leaves no room to roll
    the line square to the lower band of its side), and is seen from tilted views only."""
    import trimesh

    from inspectsdk.part import from_arrays

    m = trimesh.creation.cylinder(radius=0.035, height=0.12, sections=96)
    m.apply_translation((0, 0, 0.06))
    cyl = from_arrays(m.vertices, m.faces, name="cylinder")
    tilted = candidate_views(tilts_deg=(0.0, 30.0, 60.0))  # no level views: the roll matters
    rolled = isk.plan_coverage(cyl, SENSOR, views=tilted, floor_z_m=-1.0)
    flat = isk.plan_coverage(cyl, SENSOR, views=tilted, roll_limit_deg=None, floor_z_m=-1.0)
    side = [p for p in rolled if p.approach[2] > -0.99]
    assert side and all(abs(p.direction[2]) < 1e-9 for p in side)
    assert any(abs(p.direction[2]) > 0.3 for p in flat if p.approach[2] > -0.99)
    plan_rolled = isk.plan_passes(cyl, rolled, SENSOR, floor_z_m=-1.0)
    plan_flat = isk.plan_passes(cyl, flat, SENSOR, roll=False, floor_z_m=-1.0)
    m_rolled = isk.evaluate(cyl, plan_rolled, cloud_stride=16)
    m_flat = isk.evaluate(cyl, plan_flat, cloud_stride=16)
    assert m_rolled.surface_coverage >= 0.95
    assert m_rolled.distance_mae_mm < 0.5
    assert m_rolled.distance_mae_mm < 0.25 * m_flat.distance_mae_mm


def test_bad_roll_limit_and_lift():
    box = box_part((0.1, 0.1, 0.05), (0.0, 0.0, 0.025))
    with pytest.raises(ValueError, match="roll_limit_deg"):
        isk.plan_coverage(box, SENSOR, roll_limit_deg=-5.0)
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="lift_m must be a distance"):
            isk.plan_coverage(box, SENSOR, lift_m=bad)


@pytest.fixture(scope="module")
def tray():
    """A 160 × 120 mm tray: a floor 10 mm thick and walls 10 mm thick, 50 mm tall — a pocket
    40 mm deep, its floor 140 × 100 mm."""
    walls = [((0.16, 0.01, 0.05), (0.0, y, 0.025)) for y in (0.055, -0.055)] + [
        ((0.01, 0.12, 0.05), (x, 0.0, 0.025)) for x in (0.075, -0.075)
    ]
    return boxes_part("tray", ((0.16, 0.12, 0.01), (0.0, 0.0, 0.005)), *walls)


def test_a_pocket_floor_is_rastered_apart_from_its_rim_and_covered(tray):
    """Seen from above, the floor lies 40 mm below the rim: a line over both holds the rim
    at the standoff and leaves the floor beyond the range. The floor is its own raster, its
    passes start at the floor's standoff (not the rim's, which the line meets first) and run
    on where the rim hides the line from the camera at first. The tray stands on a
    fixture, the table far below (the table's own limits: the tests below)."""
    passes = isk.plan_coverage(tray, SENSOR, floor_z_m=-1.0)
    floor_passes = [
        p for p in passes
        if p.approach[2] < -0.99 and p.surface_m is not None and max(p.surface_m) < 0.02
    ]  # fmt: skip
    assert floor_passes
    # planned as `--passes coverage` plans (the way per pass: a pass along the floor towards
    # a wall, the camera behind the line, loses sight of it over the rim; run the other way
    # it does not), no pass stops: where the housing has no room 10 mm beyond W_d (the inner
    # walls from the tilted views) no pass is laid, and where it has room only there the
    # planner backs away
    plan = isk.plan_passes(tray, passes, SENSOR, floor_z_m=-1.0, roll="each", way="each")
    assert [t.status for t in plan] == ["complete"] * len(plan)
    m = isk.evaluate(tray, plan, cloud_stride=8)
    floor = select_faces(tray, normal=(0, 0, 1), box=((-0.069, -0.049, 0.0), (0.069, 0.049, 0.011)))
    area = tray.area_faces[floor]
    share = float((m.coverage_map.face_share[floor] * area).sum() / area.sum())
    assert share > 0.9, share


def test_passes_beside_a_tall_wall_run_along_it():
    """An L bracket: a 200 × 80 mm plate and a wall 120 mm tall at one end. Passes over the
    plate towards the wall would bring the housing (140 mm along the scan) against it: they
    run along the wall, and the plate is covered up to where the housing allows. On a
    fixture, the table far below (beside the table: the tests below)."""
    bracket = boxes_part(
        "bracket", ((0.2, 0.08, 0.01), (0.0, 0.0, 0.005)), ((0.01, 0.08, 0.12), (-0.095, 0, 0.06))
    )
    passes = isk.plan_coverage(bracket, SENSOR, floor_z_m=-1.0)
    plate = [p for p in passes if p.approach[2] < -0.99 and p.surface_m and p.surface_m[0] < 0.02]
    assert plate and all(abs(p.direction[0]) < 0.1 for p in plate)
    plan = isk.plan_passes(bracket, passes, SENSOR, floor_z_m=-1.0)
    assert all(plan[passes.passes.index(p)].status == "complete" for p in plate)
    m = isk.evaluate(bracket, plan, cloud_stride=8)
    assert m.surface_coverage > 0.95


def test_a_thin_wall_between_the_housing_lines_is_found():
    """A fin 4 mm thick, 120 mm tall, 30 mm beside the sensor's axis: between the lines
    through the housing's depth (its footprint's middle and edges, 50 mm apart along the
    line) but across the box's edges."""
    from inspectsdk.coverage import housing_clear

    fin = boxes_part(
        "fin", ((0.3, 0.2, 0.01), (0.0, 0.0, 0.005)), ((0.004, 0.2, 0.12), (0.03, 0, 0.06))
    )
    down, y = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    pts = np.array([[0.0, 0.0, 0.01], [-0.03, 0.0, 0.01]])
    assert housing_clear(fin, pts, down, y, SENSOR, SENSOR.working_distance_m).tolist() == [
        False,
        True,
    ]


def test_a_pass_the_housing_cannot_start_at_either_end_is_not_laid():
    """A rod 2 mm thick hangs along a pass over a plate, 25 mm beside its line and 135 mm
    above it: inside the housing's box at the standoff and backed away by the planner's
    whole lift, but between the layout's housing lines. coal's test, the one the planner
    stops a pass by, finds it: that pass is left out; one clear of the rod is laid."""
    from inspectsdk.coverage import housing_clear
    from inspectsdk.coverage_passes import ROOM_M, _startable
    from inspectsdk.passes import Pass
    from inspectsdk.planner import HOUSING_LIFT_M

    with pytest.warns(isk.errors.MultipleBodiesWarning):
        part = boxes_part(
            "rod", ((0.3, 0.3, 0.01), (0.0, 0.0, 0.005)), ((0.002, 0.4, 0.002), (0.025, 0, 0.145))
        )
    down, y = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    W_d = SENSOR.working_distance_m
    on_plate = np.array([[0.0, y0, 0.01] for y0 in (-0.08, 0.0, 0.08)])
    assert housing_clear(part, on_plate, down, y, SENSOR, W_d, -np.inf, ROOM_M).all()
    segments = [
        (Pass((x, -0.08, 0.2), (x, 0.08, 0.2), (0.0, 0.0, -1.0), "strip"), None, None, 0)
        for x in (0.0, -0.1)
    ]
    kept = _startable(part, segments, SENSOR, 0.0, HOUSING_LIFT_M)
    assert [seg[0].start[0] for seg in kept] == [-0.1]
    assert _startable(part, [], SENSOR, 0.0, HOUSING_LIFT_M) == []


def test_a_pass_for_a_floor_under_a_shelf_nearer_than_its_range_is_not_laid():
    """Passes laid for a plate's top (its height given, as a patch's), under a shelf 50 mm
    above it: where the shelf spans the whole pass, every lane under the line lies 50 mm
    nearer than the plate's standoff, inside the measuring range's near end, for all of the
    first half line width either way — the planner would hold its height blind and stop it.
    Rims 10 mm wide at a pass's ends, the plate between them, leave it laid."""
    from inspectsdk.coverage_passes import _startable
    from inspectsdk.passes import Pass
    from inspectsdk.planner import HOUSING_LIFT_M

    with pytest.warns(isk.errors.MultipleBodiesWarning):
        part = boxes_part(
            "shelf",
            ((0.4, 0.4, 0.01), (0.0, 0.0, 0.005)),
            ((0.12, 0.3, 0.005), (-0.1, 0.0, 0.0575)),  # over the pass at x = -0.1
            ((0.12, 0.01, 0.005), (0.1, -0.085, 0.0575)),  # rims at the ends of x = 0.1
            ((0.12, 0.01, 0.005), (0.1, 0.085, 0.0575)),
        )
    assert SENSOR.working_distance_m - 0.05 < SENSOR.depth_min_m
    segments = [
        (Pass((x, -0.09, 0.2), (x, 0.09, 0.2), (0, 0, -1.0), "strip", (0.01, 0.01)), None, None, 0)
        for x in (-0.1, 0.1)
    ]
    kept = _startable(part, segments, SENSOR, 0.0, HOUSING_LIFT_M)
    assert [seg[0].start[0] for seg in kept] == [0.1]


def test_a_pass_splits_where_the_patch_jumps_in_depth():
    """A view's samples along a pass: a wall, then 15 mm on a second wall 95 mm farther
    along the view — two passes; a slope as steep as the incidence limit allows — one."""
    from inspectsdk.coverage_passes import _depth_runs

    u = np.arange(0.0, 0.1, 1e-3)
    jump = np.where(np.arange(len(u)) < 50, 0.0, -0.095)
    runs = _depth_runs(np.arange(len(u)), u, jump, 3e-3, SENSOR.measuring_range_m)
    assert len(runs) == 2 and abs(len(runs[0]) - 50) <= 3  # at the 3 mm step of the jump
    assert np.array_equal(np.concatenate(runs), np.arange(len(u)))
    steep = -u * math.tan(SENSOR.max_incidence_rad)
    assert len(_depth_runs(np.arange(len(u)), u, steep, 3e-3, SENSOR.measuring_range_m)) == 1


def test_a_pass_is_cut_where_the_housing_has_no_room():
    """A plate 500 mm long with a wall 150 mm tall across its middle: the housing (140 mm
    along the scan, 7 mm to spare) has no room over the plate within ~100 mm of the wall
    either way along the pass, so a pass over the plate is two, one each side, clear of it."""
    from inspectsdk.coverage import SurfaceSamples
    from inspectsdk.coverage_passes import _roomy_runs

    part = boxes_part(
        "wall", ((0.5, 0.2, 0.01), (0.0, 0.0, 0.005)), ((0.01, 0.2, 0.15), (0, 0, 0.075))
    )
    x = np.linspace(-0.24, 0.24, 161)
    pts = np.stack([x, np.zeros_like(x), np.full_like(x, 0.01)], axis=1)
    normal = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    samples = SurfaceSamples(pts, normal, np.zeros(len(x), int), np.full(len(x), 1e-5), 3e-3)
    down, d, c = np.array([0.0, 0, -1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    laid = _roomy_runs(part, samples, np.arange(len(x)), d, c, down, 0.0, SENSOR, 0.05)
    assert [(way, both) for _, way, both in laid] == [(0, True), (0, True)]
    pieces = [run for run, _, _ in laid]
    assert len(pieces) == 2
    assert x[pieces[0]].max() < -0.09 and x[pieces[1]].min() > 0.09
    assert x[pieces[0]].min() == x[0] and x[pieces[1]].max() == x[-1]
    # one way or the other: each side's pass runs towards the wall, the housing's short side
    # (50 of its 140 mm ahead of the line) leading, and reaches 40 mm nearer to it
    one = _roomy_runs(part, samples, np.arange(len(x)), d, c, down, 0.0, SENSOR, 0.05, one_way=True)
    assert [(way, both) for _, way, both in one] == [(0, False), (1, False)]
    assert x[one[0][0]].max() > x[pieces[0]].max() + 0.035
    assert x[one[1][0]].min() < x[pieces[1]].min() - 0.035
    assert x[one[0][0]].min() == x[0] and x[one[1][0]].max() == x[-1]


def test_a_pass_up_a_rise_taller_than_the_planners_workspace_is_cut():
    """A ramp rising 0.3 m along 0.5 m: the planner stops a pass 0.2 m above or below its
    start height, so the run is cut into pieces each rising less than that less the depth of
    field; a run of less relief is kept whole."""
    from inspectsdk.coverage_passes import _height_runs
    from inspectsdk.scan import EnvConfig

    u = np.linspace(0.0, 0.5, 501)
    rise = EnvConfig.workspace_h_m - SENSOR.measuring_range_m
    pieces = _height_runs(np.arange(len(u)), u, 0.6 * u, 3e-3, rise)
    assert len(pieces) == 3
    assert sorted(np.concatenate(pieces).tolist()) == list(range(len(u)))
    assert all(np.ptp(0.6 * u[p]) <= rise + 4e-3 for p in pieces)
    assert len(_height_runs(np.arange(len(u)), u, 0.05 * np.sin(6 * u), 3e-3, rise)) == 1


def _housing_low(plan, sensor=SENSOR):
    """Per pass of ``plan``: the lowest part-frame height its sensor housing reaches."""
    c = sensor.housing_corners
    return [
        float((t.T_part_sensor[:, 2, :3] @ c.T + t.T_part_sensor[:, 2, 3:]).min())
        for t in plan
        if len(t)
    ]


def test_the_planner_keeps_the_housing_above_the_table():
    """A box 50 mm tall on the table, a pass along its side from a view tilted 60° from the
    vertical: to face the side the planner would roll 30° and put the housing through the
    table top. It holds the roll back so that the housing stays the floor margin above."""
    from inspectsdk.planner import FLOOR_MARGIN_M

    box = box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.025), name="low box")
    a = np.array([0.0, math.sin(math.radians(60)), -math.cos(math.radians(60))])
    # the line's centre on the side's middle (y = -0.05, z = 0.025), the pass along x
    centre = np.array([0.0, -0.05, 0.025]) - a * SENSOR.working_distance_m
    along = np.array([0.09, 0.0, 0.0])
    p = isk.Pass(tuple(centre - along), tuple(centre + along), tuple(a))
    free = isk.plan_passes(box, [p], SENSOR, floor_margin_m=None)[0]
    held = isk.plan_passes(box, [p], SENSOR)[0]
    assert free.status == held.status == "complete"
    assert np.degrees(np.abs(free.roll_rad)).max() > 20  # it rolls to face the side
    assert _housing_low([free])[0] < 0.0  # ... through the table top
    assert _housing_low([held])[0] >= FLOOR_MARGIN_M - 2e-3  # the pitch smoothing's slack
    assert np.abs(held.roll_rad).max() < np.abs(free.roll_rad).max()
    m = isk.evaluate(box, isk.Plan((held,), SENSOR, "held"), cloud_stride=8)
    assert m.n_points > 0.5 * len(held) * SENSOR.n_points / 8
    with pytest.raises(ValueError, match="floor"):
        isk.plan_passes(box, [p], SENSOR, floor_margin_m=-0.01)


def test_the_hold_back_raises_a_housing_turned_down_to_the_table():
    """Beside the low box's side (a 60° view), a scan pitched 45° and 30 mm nearer than the
    pass's start: turned back about the sensor's origin its housing would still be within
    the floor margin (11.7 mm), so the hold-back turns it back moving the sensor along the
    pass's axis, the point at W_d on its optical axis keeping its depth, and it clears (the
    release before kept the pitch: the housing 6 mm below the table). A pass laid where
    the housing meets the table whatever the orientation stops there (status "floor")."""
    from inspectsdk.planner import FLOOR_MARGIN_M, HOUSING_MARGIN_M
    from inspectsdk.scan import EnvConfig
    from inspectsdk.scan.batch import BatchScan

    box = box_part((0.2, 0.1, 0.05), (0.0, 0.0, 0.025), name="low box")
    W_d = SENSOR.working_distance_m

    def side_pass(tilt_deg, z):
        a = np.array([0.0, math.sin(math.radians(tilt_deg)), -math.cos(math.radians(tilt_deg))])
        centre = np.array([0.0, -0.05, z]) - a * W_d
        along = np.array([0.09, 0.0, 0.0])
        return isk.Pass(tuple(centre - along), tuple(centre + along), tuple(a))

    scan = BatchScan(
        box, [side_pass(60, 0.02)], SENSOR, EnvConfig(noise=False), floor_z_m=0.0,
        floor_margin_m=FLOOR_MARGIN_M,
    )  # fmt: skip
    scan.reset()
    i = np.array([0])
    scan.theta[i], scan.phi[i], scan.h[i] = math.radians(45), 0.0, scan.h[i] - 0.03
    assert scan.housing_low(i)[0] < 0.0
    u, depth = scan.u.copy(), scan.h - W_d * np.cos(scan.theta)
    scan.hold_back(i)
    assert scan.housing_low(i)[0] >= FLOOR_MARGIN_M
    assert 0.0 <= scan.theta[0] < math.radians(45)
    assert scan.u == pytest.approx(u, abs=1e-15)
    assert scan.h - W_d * np.cos(scan.theta) == pytest.approx(depth, abs=1e-12)

    low = side_pass(75, 0.01)  # the housing at W_d meets the table at every orientation
    t = isk.plan_passes(box, [low], SENSOR)[0]
    assert t.status == "floor" and len(t) == 0
    free = isk.plan_passes(box, [low], SENSOR, floor_margin_m=None)[0]
    assert free.status == "complete" and min(_housing_low([free])) < 0.0
    ok = isk.plan_passes(box, [side_pass(60, 0.02)], SENSOR)[0]
    assert ok.status == "complete" and min(_housing_low([ok])) >= HOUSING_MARGIN_M


def test_coverage_passes_beside_the_table_keep_the_housing_above_it():
    """The L bracket on the table: no pass of its coverage plan brings the housing within
    the collision check's 10 mm of the table top, and none stops for it; laid as if there
    were no table, passes would, and the planner stops them there (status "floor"). Most
    of it is still covered."""
    from inspectsdk.collision import MARGIN_M

    bracket = boxes_part(
        "bracket", ((0.2, 0.08, 0.01), (0.0, 0.0, 0.005)), ((0.01, 0.08, 0.12), (-0.095, 0, 0.06))
    )
    passes = isk.plan_coverage(bracket, SENSOR)
    plan = isk.plan_passes(bracket, passes, SENSOR)
    assert min(_housing_low(plan)) >= MARGIN_M
    assert not any(t.status == "floor" for t in plan)
    free = isk.plan_passes(bracket, isk.plan_coverage(bracket, SENSOR, floor_z_m=-1.0), SENSOR)
    assert sum(t.status == "floor" for t in free) >= 2
    assert min(_housing_low(free)) >= MARGIN_M
    unwatched = isk.plan_passes(
        bracket, isk.plan_coverage(bracket, SENSOR, floor_z_m=-1.0), SENSOR, floor_margin_m=None
    )
    assert min(_housing_low(unwatched)) < MARGIN_M
    full = surface_coverage(
        bracket,
        isk.evaluate(bracket, plan, cloud_stride=8).cloud_points,
        candidate_views(),
        SENSOR,
    )
    assert full.share > 0.85, full.share


def test_the_floor_test_of_the_housing():
    """Looking straight down at a point 100 mm above the floor, the housing's window is at
    200 mm; looking level at a point 60 mm up, the housing reaches 50 mm below it (its
    100 mm length along the line, the line vertical) or 90 mm (its 140 mm width, off
    centre by 20 mm, along the scan, the scan vertical)."""
    from inspectsdk.coverage import housing_above

    down, level = np.array([0.0, 0, -1]), np.array([1.0, 0, 0])
    pt = np.array([[0.0, 0.0, 0.1]])
    W_d = SENSOR.working_distance_m
    assert housing_above(pt, down, np.array([1.0, 0, 0]), SENSOR, W_d, 0.1999)[0]
    assert not housing_above(pt, down, np.array([1.0, 0, 0]), SENSOR, W_d, 0.2001)[0]
    pt = np.array([[0.0, 0.0, 0.06]])
    along = np.array([0.0, 1.0, 0.0])  # scan horizontal: the line vertical
    assert housing_above(pt, level, along, SENSOR, W_d, 0.0099)[0]
    assert not housing_above(pt, level, along, SENSOR, W_d, 0.0101)[0]
    up = np.array([0.0, 0.0, 1.0])  # scan upwards: the box's width vertical, 20 mm lower
    assert housing_above(pt, level, up, SENSOR, W_d, -0.0301)[0]
    assert not housing_above(pt, level, up, SENSOR, W_d, -0.0299)[0]


def test_the_roll_chosen_per_pass_covers_a_corner_the_rolled_line_misses():
    """A plate with a wall along one edge: seen from a tilted view, a rolled line levels on
    the plate and leaves the wall's foot beyond the incidence limit. With ``roll="each"``
    each pass keeps its plan with the roll or without it, whichever covers more that the
    others do not: more than the rolled plan covers, as much as the level one."""
    part = boxes_part(
        "plate and wall", ((0.16, 0.12, 0.01), (0.0, 0.0, 0.005)),
        ((0.16, 0.01, 0.06), (0.0, 0.055, 0.03)),
    )  # fmt: skip
    passes = isk.plan_coverage(part, SENSOR)
    rolled = isk.plan_passes(part, passes, SENSOR)
    level = isk.plan_passes(part, passes, SENSOR, roll=False)
    each = isk.plan_passes(part, passes, SENSOR, roll="each")
    assert each.planner == "default (roll per pass)"
    kept = []
    for t, r, lv in zip(each, rolled, level, strict=True):
        same = [np.array_equal(t.T_part_sensor, x.T_part_sensor) for x in (r, lv)]
        assert any(same)
        kept.append("rolled" if same[0] else "level")
    assert set(kept) == {"rolled", "level"}

    def share(plan):
        m = isk.evaluate(part, plan, SENSOR, cloud_stride=8)
        return surface_coverage(part, m.cloud_points, candidate_views(), SENSOR).share

    s_rolled, s_level, s_each = share(rolled), share(level), share(each)
    assert s_each > s_rolled + 0.05, (s_rolled, s_each)
    assert s_each >= s_level - 0.005, (s_level, s_each)


def test_the_roll_per_pass_keeps_the_rolled_plan_where_it_covers_as_much(plate):
    passes = isk.default_passes(plate, SENSOR)
    rolled = isk.plan_passes(plate, passes, SENSOR)
    each = isk.plan_passes(plate, passes, SENSOR, roll="each")
    assert all(
        np.array_equal(a.T_part_sensor, b.T_part_sensor) for a, b in zip(each, rolled, strict=True)
    )
    with pytest.raises(PolicyError, match="needs a planner that rolls"):
        isk.plan_passes(plate, passes, SENSOR, policy="paper", roll="each")
    with pytest.raises(ValueError, match="roll must be True, False, None or 'each'"):
        isk.plan_passes(plate, passes, SENSOR, roll="sideways")
    # both ways cover a flat plate alike: the given way kept, the plan the same to the bit
    both = isk.plan_passes(plate, passes, SENSOR, roll="each", way="each")
    assert both.planner == "default (roll and way per pass)"
    assert all(
        np.array_equal(a.T_part_sensor, b.T_part_sensor) for a, b in zip(both, rolled, strict=True)
    )
    with pytest.raises(ValueError, match="way must be 'given' or 'each'"):
        isk.plan_passes(plate, passes, SENSOR, way="backwards")
    more = isk.Plan(rolled.trajectories * 2, SENSOR, "each pass twice")
    n = len(rolled)
    with pytest.raises(ValueError, match=f"the candidate plans have {n}, {2 * n} passes"):
        isk.planner.choose_plans(plate, (rolled, more))


def test_a_pass_that_ran_in_full_is_chosen_over_one_that_stopped(plate):
    """Two candidates that cover alike: the first is kept, unless its pass stopped (a
    stalled planner, its step cap) and the other's ran in full; where both stopped, the
    first. A pass that stopped but covers clearly more than the one that ran in full (one
    that stopped at the housing, most of it scanned) is kept; one whose planner made no
    headway (its step cap, stalled) is not."""
    p = isk.default_passes(plate, SENSOR)[0]
    plan = isk.plan_passes(plate, [p, p.reversed()], SENSOR)
    assert [t.status for t in plan] == ["complete", "complete"]
    stalled = isk.Plan(
        (plan[0].take(slice(None), status="step_cap"), plan[1]), SENSOR, plan.planner
    )
    chosen = isk.planner.choose_plans(plate, (stalled, plan))
    assert [t.status for t in chosen] == ["complete", "complete"]
    assert chosen[1] is stalled[1]  # alike and both complete: the first candidate's
    both = isk.Plan((stalled[0], plan[1].take(slice(None), status="blind")), SENSOR, "x")
    chosen = isk.planner.choose_plans(plate, (stalled, both))
    assert chosen[0] is stalled[0] and chosen[1] is stalled[1]
    short = isk.Plan(
        (plan[0].take(slice(0, len(plan[0]) // 3)), plan[1]), SENSOR, plan.planner
    )  # "complete", a third as long
    stopped = isk.Plan((plan[0].take(slice(None), status="housing"), plan[1]), SENSOR, plan.planner)
    chosen = isk.planner.choose_plans(plate, (stopped, short))
    assert chosen[0] is stopped[0]  # stopped, and it covers three times as much
    for status in isk.planner.NO_HEADWAY:  # no headway: the full run, whatever it covers
        capped = isk.Plan((plan[0].take(slice(None), status=status), plan[1]), SENSOR, plan.planner)
        assert isk.planner.choose_plans(plate, (capped, short))[0] is short[0]
        assert isk.planner.choose_plans(plate, (short, capped))[0] is short[0]


def test_of_plans_that_cover_alike_the_one_at_the_standoff_is_chosen():
    """A plank narrower than the laser line: the pass planned at W_d and the same poses
    12 mm farther off (within the depth of field) cover it alike; the one at the standoff is
    chosen, first candidate or not. One nearer the standoff that covers clearly less (a
    third of the pass) is not."""
    plank = box_part((0.3, 0.06, 0.02), (0.0, 0.0, 0.01), name="plank")
    near = isk.plan_passes(plank, isk.default_passes(plank, SENSOR)[:1], SENSOR)
    T = near[0].T_part_sensor.copy()
    T[:, :3, 3] -= 0.012 * T[:, :3, 2]  # back along the optical axis
    far = isk.Plan((dataclasses.replace(near[0], T_part_sensor=T),), SENSOR, near.planner)
    (cov_near, cov_far), error = isk.coverage.pass_coverage(
        plank, [near[0].T_part_sensor, T], sample_surface(plank), SENSOR, distance=True
    )
    assert cov_near.sum() == pytest.approx(cov_far.sum(), rel=0.01)
    assert error[0] < 1e-3 and error[1] == pytest.approx(error[0] + 0.012, abs=1e-3)
    assert isk.planner.choose_plans(plank, (far, near))[0] is near[0]
    assert isk.planner.choose_plans(plank, (near, far))[0] is near[0]
    short = isk.Plan((near[0].take(slice(0, len(near[0]) // 3)),), SENSOR, near.planner)
    assert isk.planner.choose_plans(plank, (far, short))[0] is far[0]


def test_a_cups_inner_wall_no_pass_of_its_view_reaches_is_laid_again_from_another():
    """Inside a cup the views that see its inner wall straightest (tilted 60°, across the
    rim) have no room for the housing at W_d: their passes are cut away. The samples left
    so are laid again from the views that see them too (steeper, over the rim), as the
    CLI plans them (the roll chosen per pass)."""
    cup = parts.closed_shape(np.random.default_rng(0), "cup")
    views = candidate_views(turn_deg=isk.coverage_passes.part_heading_deg(cup))
    once = isk.plan_coverage(cup, SENSOR, relay=0)
    again = isk.plan_coverage(cup, SENSOR)
    assert len(again) > len(once)
    assert set(map(tuple, once.views.round(9))) < set(map(tuple, again.views.round(9)))

    def share(passes):
        plan = isk.plan_passes(cup, passes, SENSOR, roll="each")
        m = isk.evaluate(cup, plan, SENSOR, cloud_stride=8)
        return surface_coverage(cup, m.cloud_points, views, SENSOR).share

    s_once, s_again = share(once), share(again)
    assert s_again > s_once + 0.1, (s_once, s_again)


def test_samples_a_relay_round_picks_no_view_for_are_offered_again(monkeypatch):
    """A relay round picks views for the samples left; those of its samples none of the
    picked views may take are offered again in the next round, with the same views (on the
    tuning cup they were dropped from the relay)."""
    cup = parts.closed_shape(np.random.default_rng(1), "cup")
    pick, rounds = isk.coverage_passes._pick_views, []

    def spy(ok, *args):
        picked = pick(ok, *args)
        rounds.append((ok.copy(), picked))
        return picked

    monkeypatch.setattr(isk.coverage_passes, "_pick_views", spy)
    isk.plan_coverage(cup, SENSOR)
    relays = rounds[1:]  # the first call picks the views of the first layout
    checked = 0
    for (ok, picked), (ok_next, _) in itertools.pairwise(relays):
        unpicked = ok.any(axis=1) & ~ok[:, picked].any(axis=1)
        assert (ok_next[unpicked] == ok[unpicked]).all()
        checked += int(unpicked.sum())
    assert checked > 0, "no relay round left samples without a view"


def test_the_way_chosen_per_pass_covers_what_the_camera_missed_the_given_way():
    """The camera looks from behind the laser plane: which side of a cup's wall it sees, and
    where a pass stops before the wall, follows the way the pass runs. With ``way="each"``
    every trajectory is one of the four plans of its pass (with the roll or without, either
    way), some reversed, each carrying the pass the way it travels; the tuning cup is
    covered clearly more than with the roll per pass alone."""
    cup = parts.closed_shape(np.random.default_rng(0), "cup")
    views = candidate_views(turn_deg=isk.coverage_passes.part_heading_deg(cup))
    passes = isk.plan_coverage(cup, SENSOR)
    roll_only = isk.plan_passes(cup, passes, SENSOR, roll="each")
    both = isk.plan_passes(cup, passes, SENSOR, roll="each", way="each")
    assert both.planner == "default (roll and way per pass)"
    reversed_ = 0
    for t, p in zip(both, passes, strict=True):
        back = np.allclose(t.scan_pass.start, p.end) and np.allclose(t.scan_pass.end, p.start)
        assert back or t.scan_pass == p
        reversed_ += back
        if back:  # travelled from the pass's end: its first pose nearer the end
            ends = [np.linalg.norm(np.cross(t.T_part_sensor[0, :3, 3] - q, p.approach_unit))
                    for q in (p.end, p.start)]  # fmt: skip
            assert ends[0] < ends[1]
    assert 0 < reversed_ < len(passes)

    def share(plan):
        m = isk.evaluate(cup, plan, SENSOR, cloud_stride=8)
        return surface_coverage(cup, m.cloud_points, views, SENSOR).share

    s_roll, s_both = share(roll_only), share(both)
    assert s_both > s_roll + 0.04, (s_roll, s_both)


def test_a_floor_the_housing_has_room_over_only_beyond_the_standoff_gets_passes(trough):
    """The trough: a floor 80 mm wide between walls 95 mm taller, the housing 100 mm
    across the line. At W_d its bottom would pass 5 mm over the walls' tops; 10 mm farther
    off it has its margin. The layout looks for room there and the planner backs away to it;
    with neither (``lift_m=0``) no pass is laid over the floor."""
    floor = select_faces(trough, normal=(0, 0, 1), box=((-0.15, -0.04, 0.0), (0.15, 0.04, 0.011)))

    def over_floor(passes):
        return [p for p in passes if p.surface_m is not None and max(p.surface_m) < 0.02]

    assert not over_floor(isk.plan_coverage(trough, SENSOR, floor_z_m=-1.0, lift_m=0.0))
    passes = isk.plan_coverage(trough, SENSOR, floor_z_m=-1.0)
    assert over_floor(passes)
    plan = isk.plan_passes(trough, over_floor(passes), SENSOR, floor_z_m=-1.0)
    assert all(t.status == "complete" for t in plan)
    m = isk.evaluate(trough, plan, cloud_stride=8)
    area = trough.area_faces[floor]
    share = float((m.coverage_map.face_share[floor] * area).sum() / area.sum())
    assert share > 0.9, share
