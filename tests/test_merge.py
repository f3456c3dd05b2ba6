import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.coverage import surface_coverage
from inspectsdk.merge import merge_passes
from inspectsdk.testing import box_part


def test_where_two_passes_measure_one_spot_the_one_nearer_the_standoff_is_kept():
    # two passes over one 1 mm cube, one beside it measured by the second pass alone
    p = np.array([[0.2, 0.2, 0.2], [0.4, 0.3, 0.1], [0.6, 0.6, 0.6], [1.5, 0.5, 0.5]]) * 1e-3
    e = np.array([0.1, -0.2, 3.0, 4.0]) * 1e-3
    k = np.array([0, 0, 1, 1])
    assert merge_passes(p, e, k).tolist() == [True, True, False, True]
    # the sign does not count: -3 mm is as far from the standoff as +3 mm
    assert merge_passes(p, -e, k).tolist() == [True, True, False, True]
    # within the slack of the other pass's nearest point, a point stays
    e2 = np.array([0.1, -0.2, 0.55, 4.0]) * 1e-3
    assert merge_passes(p, e2, k).tolist() == [True, True, True, True]
    assert merge_passes(p, e2, k, slack_m=0.4e-3).tolist() == [True, True, False, True]
    # points of one pass never give way to each other
    assert merge_passes(p, e, np.zeros(4, int)).all()
    # a coarser cube takes in the fourth point too
    assert merge_passes(p, e, k, cell_m=2e-3).tolist() == [True, True, False, False]


def test_every_cube_measured_keeps_a_point_and_the_nearest_always_stays():
    rng = np.random.default_rng(3)
    p = rng.uniform(0, 0.01, (5000, 3))
    e = rng.normal(0, 2e-3, 5000)
    k = rng.integers(0, 5, 5000)
    keep = merge_passes(p, e, k)
    assert 0.2 < keep.mean() < 0.9
    cube = [tuple(c) for c in np.floor(p / 1e-3).astype(int)]
    for c in set(cube):
        mine = np.array([x == c for x in cube])
        assert keep[mine].any()
        # the point nearest the standoff in each cube is kept, and every point of another
        # pass more than the slack farther from it is not
        near = np.abs(e[mine]).min()
        best = k[mine][np.argmin(np.abs(e[mine]))]
        others = mine & (k != best)
        assert keep[mine & (np.abs(e) == near)].all()
        assert not keep[others & (np.abs(e) > near + 0.5e-3)].any()


def test_bad_input_to_the_merge_is_refused():
    p, e, k = np.zeros((3, 3)), np.zeros(3), np.zeros(3, int)
    with pytest.raises(ValueError, match=r"points \(n, 3\)"):
        merge_passes(p[:, :2], e, k)
    with pytest.raises(ValueError, match="pass_index"):
        merge_passes(p, e, k[:2])
    with pytest.raises(ValueError, match="finite"):
        merge_passes(p, np.array([0.0, np.nan, 0.0]), k)
    with pytest.raises(ValueError, match="cell_m"):
        merge_passes(p, e, k, cell_m=0.0)
    with pytest.raises(ValueError, match="slack_m"):
        merge_passes(p, e, k, slack_m=-1e-3)
    with pytest.raises(ValueError, match="integers >= 0"):
        merge_passes(p, e, np.array([0, -1, 2]))
    with pytest.raises(ValueError, match="integers >= 0"):
        merge_passes(p, e, np.array([0.0, 0.5, 1.0]))
    assert merge_passes(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int)).shape == (0,)


def test_the_scan_of_two_overlapping_passes_merged():
    # a pass at the standoff, and beside it one 5 mm higher whose line covers half of the
    # first's strip: the merged cloud keeps the first pass whole and the second's own half
    box = box_part()
    sensor = isk.SensorSpec(n_points=256)
    plan = isk.plan_passes(box, [isk.centre_pass(box)], sensor, policy="straight")
    T = plan[0].T_part_sensor
    T2 = T.copy()
    T2[:, :3, 3] += [0.0, 0.05, 0.005]  # the line along y: +50 mm across, 5 mm up
    passes = [plan[0].scan_pass, plan[0].scan_pass]
    m = isk.evaluate(box, [T, T2], sensor, passes=passes, noise=False, cloud_stride=1)
    e = np.abs(m.cloud_distance_errors_m)
    first = m.cloud_pass == 0
    assert e[first].max() < 1e-6 and np.allclose(e[~first], 5e-3, atol=1e-5)
    assert m.cloud_merged[first].all()
    # of the second pass, what lies beyond the first's line is kept
    y = m.cloud_points[:, 1]
    assert m.cloud_merged[~first & (y > 0.0515)].all()
    assert not m.cloud_merged[~first & (y < 0.0485)].any()
    assert m.cloud_merged[~first].mean() == pytest.approx(0.5, abs=0.02)
    assert m.distance_mae_mm == pytest.approx(2.5, rel=0.01)
    assert m.merged_distance_mae_mm == pytest.approx(5.0 / 3.0, rel=0.03)
    assert m.summary()["merged_distance_mae_mm"] == m.merged_distance_mae_mm
    # the merged cloud covers what the whole one does
    views = [(0.0, 0.0, -1.0)]
    whole = surface_coverage(box, m.cloud_points, views, sensor)
    merged = surface_coverage(box, m.cloud_points[m.cloud_merged], views, sensor)
    assert merged.share == pytest.approx(whole.share, abs=1e-3)
