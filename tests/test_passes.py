import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.errors import PassError
from inspectsdk.testing import box_part


def test_pass_frame_is_right_handed():
    p = isk.Pass((0, 0, 0.1), (0.3, 0.4, 0.2))
    R = p.R_part_sensor
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 1], [0.6, 0.8, 0])  # y_s: the direction across approach
    np.testing.assert_allclose(R[:, 2], [0, 0, -1])  # z_s: the approach
    assert p.length_m == pytest.approx(0.5)
    assert p.reversed().start == p.end
    q = isk.Pass((0, 0, 0.1), (0.3, 0.4, 0.2), surface_m=(0.01, 0.03), pitch_limit_deg=(30, 0))
    assert q.reversed().surface_m == (0.03, 0.01)
    assert q.reversed().pitch_limit_deg == (0.0, 30.0)
    assert p.pitch_limit_deg is None and p.reversed().pitch_limit_deg is None
    assert not p.one_way and isk.Pass(p.start, p.end, one_way=True).reversed().one_way


def test_a_pass_starts_at_the_standoff_from_the_surface_it_is_for():
    """A step 40 mm tall under the start of a pass over a plate: the planner starts at the
    standoff from the step (the first surface under the line), or, given the plate's height,
    from the plate."""
    import trimesh

    from inspectsdk.part import from_arrays
    from inspectsdk.scan import BatchScan

    plate = trimesh.creation.box((0.3, 0.2, 0.02))
    plate.apply_translation((0.0, 0.0, 0.01))
    step = trimesh.creation.box((0.05, 0.2, 0.06))
    step.apply_translation((-0.125, 0.0, 0.03))
    m = trimesh.util.concatenate([plate, step])
    both = from_arrays(m.vertices, m.faces, name="step")
    W_d = isk.SensorSpec().working_distance_m
    plain = isk.Pass((-0.14, 0.0, 0.1), (0.14, 0.0, 0.1))
    given = isk.Pass((-0.14, 0.0, 0.1), (0.14, 0.0, 0.1), surface_m=(0.02, 0.02))
    scan = BatchScan(both, [plain, given], isk.SensorSpec())
    np.testing.assert_allclose(scan.h0, [0.06 + W_d, 0.02 + W_d], atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"start": (0, 0, np.nan), "end": (1, 0, 0)}, "start must be 3 finite"),
        ({"start": (0, 0), "end": (1, 0, 0)}, "start must be 3 finite"),
        ({"start": (0, 0, 0), "end": (0, 0, 1)}, "coincide across the approach"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "approach": (0, 0, 0)}, "non-zero"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "ends": "edge"}, "ends must be one of"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "surface_m": (0.1,)}, "surface_m must be 2"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "surface_m": (0.1, np.inf)}, "surface_m must"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "pitch_limit_deg": (10, -1)}, "pitch_limit_deg"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "pitch_limit_deg": (np.nan, 5)}, "2 limits"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "pitch_limit_deg": 10}, "in \\[0, 90\\]"),
        ({"start": (0, 0, 0), "end": (1, 0, 0), "one_way": "yes"}, "one_way must be True"),
    ],
)
def test_bad_pass(kwargs, words):
    with pytest.raises(PassError, match=words):
        isk.Pass(**kwargs)


def test_boustrophedon_on_door():
    door = isk.parts.car_door()
    sensor = isk.SensorSpec()
    passes = isk.boustrophedon(door, sensor, direction=(1, 0, 0), overlap=0.2)
    assert len(passes) == 13  # ceil((1060 - 100) / 80) + 1
    ys = np.array([p.start[1] for p in passes])
    np.testing.assert_allclose(np.diff(ys), 0.08, atol=1e-12)
    assert ys.mean() == pytest.approx(0.0, abs=1e-12)
    for i, p in enumerate(passes):
        assert p.direction[0] == pytest.approx(1.0 if i % 2 == 0 else -1.0)
        xs = sorted([p.start[0], p.end[0]])
        # clipped to where the strip meets the part, plus the 10 mm margin
        assert xs[0] == pytest.approx(-0.73, abs=1.5e-3) and xs[1] == pytest.approx(
            0.73, abs=1.5e-3
        )
        assert p.start[2] == pytest.approx(0.19)


def test_boustrophedon_clips_to_the_part_under_each_strip():
    # an L-shaped footprint: the upper strip is shorter
    import trimesh

    from inspectsdk.part import from_arrays

    a = trimesh.creation.box(extents=(0.6, 0.1, 0.02))
    b = trimesh.creation.box(extents=(0.2, 0.1, 0.02))
    b.apply_translation([-0.2, 0.1, 0])
    m = trimesh.boolean.union([a, b], engine="manifold")
    passes = isk.boustrophedon(from_arrays(m.vertices, m.faces), overlap=0.0, margin_m=0.0)
    assert len(passes) == 2
    lengths = sorted(p.length_m for p in passes)
    assert lengths[0] == pytest.approx(0.2, abs=2e-3) and lengths[1] == pytest.approx(0.6, abs=2e-3)


def _diamond():
    """A 100 x 100 mm plate turned 45° about Z (its corners on the axes), top at z = 0.02."""
    import trimesh

    from inspectsdk.part import from_arrays

    m = trimesh.creation.box(extents=(0.1, 0.1, 0.02))
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 4, (0, 0, 1)))
    m.apply_translation((0, 0, 0.01))
    return from_arrays(m.vertices, m.faces, name="diamond")


@pytest.mark.parametrize(("ends", "half_span"), [("centre", 0.0707 - 0.03), ("strip", 0.0707)])
def test_a_pass_starts_and_ends_where_its_centre_or_its_strip_meets_the_part(ends, half_span):
    """A pass along X, 30 mm off the diamond's centre: its centre line crosses the top over
    |x| <= 40.7 mm, its 100 mm wide strip (y from -20 to 80 mm) over |x| <= 70.7 mm. The
    closed loop scans from one end to the other, and the strip-ended pass covers the top."""
    part = _diamond()
    p = isk.Pass((-0.1, 0.03, 0.05), (0.1, 0.03, 0.05), ends=ends)
    assert p.reversed().ends == ends
    (t,) = isk.plan_passes(part, [p], policy="feedback")
    assert t.status == "complete"
    x = t.T_part_sensor[:, 0, 3]
    assert x[0] == pytest.approx(-half_span + 0.003, abs=0.002)  # EnvConfig.start_inset_m
    assert x[-1] == pytest.approx(half_span, abs=0.004)
    # the top's share under the strip (y >= -20 mm): all but a corner of 50.7 mm² legs
    under = 1 - 0.0507**2 / 0.1**2
    share = isk.evaluate(part, (t,), region=select_top(part)).surface_coverage
    if ends == "strip":
        assert share == pytest.approx(under, abs=0.02)
    else:  # |x| <= 40.7 mm of it
        assert share < under - 0.15


def select_top(part):
    from inspectsdk.coverage import select_faces

    return select_faces(part, normal=(0, 0, 1), angle_deg=1.0)


def test_bad_overlap():
    with pytest.raises(PassError, match=r"overlap must lie in \[0, 1\)"):
        isk.boustrophedon(box_part(), overlap=1.0)


def test_pass_that_misses_the_part():
    box = box_part()
    passes = [isk.centre_pass(box), isk.Pass((2.0, 2.0, 0.1), (2.5, 2.0, 0.1))]
    with pytest.raises(
        PassError, match=r"Pass 1: from \(2\.0, 2\.0, 0\.1\).*does not cross the part"
    ):
        isk.plan_passes(box, passes, policy="straight")


def test_no_passes():
    with pytest.raises(PassError, match="no passes"):
        isk.plan_passes(box_part(), [], policy="straight")


def _roof(slope_deg: float, along_y: bool):
    """A 0.3 × 0.3 m block whose top slopes by ``slope_deg`` along Y (or along X)."""
    from inspectsdk.part import from_arrays
    from inspectsdk.parts import heightfield_solid

    xs = ys = np.linspace(-0.15, 0.15, 31)
    x, y = np.meshgrid(xs, ys, indexing="ij")
    z = 0.1 + np.tan(np.radians(slope_deg)) * (y if along_y else x)
    return from_arrays(*heightfield_solid(xs, ys, z), name="roof")


def test_raster_direction_puts_the_slope_along_the_passes():
    assert isk.raster_direction(box_part()) == (1.0, 0.0, 0.0)  # flat: a tie, X first
    assert isk.raster_direction(_roof(20.0, along_y=True)) == (0.0, 1.0, 0.0)
    assert isk.raster_direction(_roof(20.0, along_y=False)) == (1.0, 0.0, 0.0)
    door = isk.parts.car_door()
    assert isk.raster_direction(door) == (0.0, 1.0, 0.0)  # its lower quarter turns down in Y
    passes = isk.boustrophedon(door)  # the default direction is raster_direction's
    assert len(passes) == 18  # ceil((1440 - 100) / 80) + 1
    assert passes[0].direction[1] == pytest.approx(1.0)
    # looking along -X, the candidates start from Y
    assert isk.raster_direction(box_part(), approach=(-1, 0, 0)) == (0.0, 1.0, 0.0)


def test_raster_direction_lowers_the_distance_error():
    """Why: on a roof sloping 20° along Y, the line of an X pass is tilted 20° and, without the
    roll, its points spread in depth (about 100 mm · tan 20° = 36 mm); a Y pass pitches with
    the slope. With the roll both directions level the line."""
    roof = _roof(20.0, along_y=True)
    sensor = isk.SensorSpec(n_points=256)
    mae = {}
    for roll in (False, True):
        for d in [(1.0, 0.0, 0.0), isk.raster_direction(roof)]:
            passes = [isk.centre_pass(roof, direction=d)]
            plan = isk.plan_passes(roof, passes, sensor, policy="feedback", roll=roll)
            mae[d, roll] = isk.evaluate(roof, plan, sensor, noise=False).distance_mae_mm
    assert mae[(0.0, 1.0, 0.0), False] < 1.0 < 5.0 < mae[(1.0, 0.0, 0.0), False]
    assert mae[(1.0, 0.0, 0.0), True] < 0.1 and mae[(0.0, 1.0, 0.0), True] < 1.0


def test_raster_direction_bad_input():
    with pytest.raises(PassError, match=r"step_deg must lie in \(0, 90\]"):
        isk.raster_direction(box_part(), step_deg=0.0)
    with pytest.raises(PassError, match="approach must be a non-zero"):
        isk.raster_direction(box_part(), approach=(0, 0, 0))


def test_a_pass_along_the_approach_is_refused():
    with pytest.raises(PassError, match="parallel to approach"):
        isk.centre_pass(box_part(), direction=(0, 0, 1))
    with pytest.raises(PassError, match="direction must be 3 finite"):
        isk.boustrophedon(box_part(), direction=(1, np.nan, 0))


def test_raster_direction_needs_a_face_towards_the_sensor():
    from inspectsdk.errors import NotWatertightWarning
    from inspectsdk.part import from_arrays

    v = np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.1], [0.0, 0.1, 0.1]])
    with pytest.warns(NotWatertightWarning):
        ceiling = from_arrays(v, np.array([[0, 2, 1]]), name="ceiling")  # faces down
    with pytest.raises(PassError, match="no face of 'ceiling' faces the sensor"):
        isk.raster_direction(ceiling)
