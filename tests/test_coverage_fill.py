"""Fill passes (inspectsdk.coverage_fill): what a coverage plan's scan left uncovered, laid
again where one sensor pose sees it."""

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import parts
from inspectsdk.coverage import coverage_radius_m, region_views, surface_coverage
from inspectsdk.coverage_fill import FILL_TURNS, fill_passes, fill_plan
from inspectsdk.coverage_passes import candidate_views, part_heading_deg
from inspectsdk.testing import box_part

SENSOR = isk.SensorSpec()


def _views(part):
    return candidate_views(turn_deg=part_heading_deg(part))


def _region(part):
    v = _views(part)
    return region_views(part, None, v / np.linalg.norm(v, axis=1, keepdims=True), SENSOR,
                        coverage_radius_m(SENSOR))[1]  # fmt: skip


def test_an_unscanned_block_gets_one_way_passes_over_every_sample_once():
    """With no scan point at all, the passes are laid over the samples that one sensor pose
    sees — each sample at most once, each pass one-way (the camera's side is its point),
    along a candidate view and a turn about it, the targets lying in its strip."""
    block = box_part((0.16, 0.12, 0.05), (0.0, 0.0, 0.025), name="block")
    views = np.array([[0, 0, -1.0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    passes, targets = fill_passes(block, np.zeros((0, 3)), SENSOR, views=views, max_passes=200)
    assert passes and len(passes) == len(targets)
    samples = region_views(block, None, views, SENSOR, coverage_radius_m(SENSOR))[1]
    ids = np.concatenate([t[:-1] for t in targets])
    assert len(np.unique(ids)) == len(ids)  # no sample laid for twice
    assert samples.area_m2[ids].sum() > 0.9 * samples.area_m2.sum()
    for p, t in zip(passes, targets, strict=True):
        assert p.one_way and p.ends == "strip"
        j = int(t[-1]) // FILL_TURNS
        assert np.allclose(p.approach_unit, views[j])
        strip, _ = isk.coverage.in_strip(samples.points[t[:-1]], p, SENSOR.line_width_m / 2)
        assert strip.all()


def test_nothing_to_fill_where_the_scan_covered_the_region():
    """A scan that covers every sample leaves nothing to fill; NaN points are ignored."""
    block = box_part((0.16, 0.12, 0.05), (0.0, 0.0, 0.025), name="block")
    samples = _region(block)
    points = np.concatenate([samples.points, np.full((3, 3), np.nan)])
    assert fill_passes(block, points, SENSOR) == ([], [])
    plan = isk.plan_passes(block, [isk.passes.centre_pass(block)], SENSOR, policy="straight")
    with pytest.raises(ValueError, match="rounds must be"):
        fill_plan(block, plan, SENSOR, rounds=-1)
    same = fill_plan(block, plan, SENSOR, rounds=0)
    assert len(same) == len(plan) and same[0] is plan[0]


def test_fill_passes_cover_more_of_a_cup_and_each_kept_one_adds():
    """The tuning cup's coverage plan leaves much of its inside uncovered; a round of fill
    passes covers clearly more of it. The plan's own trajectories come first, unchanged;
    each fill trajectory kept ran in full, is one-way, and adds its share."""
    cup = parts.closed_shape(np.random.default_rng(0), "cup")
    views = _views(cup)
    laid = isk.plan_coverage(cup, SENSOR)
    plan = isk.plan_passes(cup, laid, SENSOR, roll="each", way="each")
    filled = fill_plan(cup, plan, SENSOR, rounds=1, roll="each", way="each")
    n = len(plan)
    assert len(filled) > n
    assert all(a is b for a, b in zip(filled.trajectories[:n], plan.trajectories, strict=False))
    assert filled.planner == plan.planner
    for t in filled.trajectories[n:]:
        assert t.status == "complete" and t.scan_pass.one_way

    def share(p):
        m = isk.evaluate(cup, p, SENSOR, cloud_stride=8)
        return surface_coverage(cup, m.cloud_points, views, SENSOR).share

    before, after = share(plan), share(filled)
    assert after > before + 0.05, (before, after)
