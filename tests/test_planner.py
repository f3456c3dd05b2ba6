import math
from dataclasses import replace

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.planner import PITCH_SMOOTHING, smooth_pitch, straight_trajectory
from inspectsdk.testing import box_part


def _rx(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@pytest.fixture(scope="module")
def box():
    return box_part(size=(0.3, 0.2, 0.05))


def _pitched(box, pitch):
    """The straight trajectory over the box with its poses pitched by ``pitch`` (n,)."""
    sensor = isk.SensorSpec()
    t = straight_trajectory(box, isk.centre_pass(box), sensor)
    t = replace(t, T_part_sensor=t.T_part_sensor[: len(pitch)], profile_index=np.arange(len(pitch)))
    T = t.T_part_sensor.copy()
    T[:, :3, :3] = T[:, :3, :3] @ np.stack([_rx(a) for a in pitch])
    return replace(t, T_part_sensor=T, pitch_rad=np.asarray(pitch, float)), t


def test_smooth_pitch_turns_each_pose_about_its_own_x_axis(box):
    n = 60
    ramp = np.linspace(-0.1, 0.2, n)
    zigzag = ramp + 0.004 * (-1.0) ** np.arange(n)
    traj, flat = _pitched(box, zigzag)
    out = smooth_pitch(traj, 1.0)
    # the sensor's origin stays where it was; each rotation is the pass's Rx(smoothed pitch)
    np.testing.assert_array_equal(out.T_part_sensor[:, :3, 3], traj.T_part_sensor[:, :3, 3])
    for k in range(n):
        expect = flat.T_part_sensor[k, :3, :3] @ _rx(out.pitch_rad[k])
        np.testing.assert_allclose(out.T_part_sensor[k, :3, :3], expect, atol=1e-12)
    # a Gaussian of σ = 1 profile keeps a steady turn and all but removes a zig-zag between
    # profiles (a sampled Gaussian passes 2·exp(-π²σ²/2) = 0.014 of it)
    inner = slice(5, n - 5)
    np.testing.assert_allclose(out.pitch_rad[inner], ramp[inner], atol=0.004 * 0.02)
    assert np.abs(np.diff(out.pitch_rad, 2)).mean() < 0.1 * np.abs(np.diff(zigzag, 2)).mean()
    assert smooth_pitch(traj, 0.0) is traj


@pytest.mark.parametrize("sigma", [-1.0, math.nan, math.inf])
def test_smooth_pitch_refuses_a_bad_sigma(box, sigma):
    traj, _ = _pitched(box, np.zeros(10))
    with pytest.raises(ValueError, match="pitch_smoothing"):
        smooth_pitch(traj, sigma)
    with pytest.raises(ValueError, match="pitch_smoothing"):
        isk.plan_passes(box, [isk.centre_pass(box)], policy="feedback", pitch_smoothing=sigma)


def test_plan_passes_smooths_the_closed_loop_pitch_only():
    part = isk.parts.drone_body()
    passes = [isk.centre_pass(part)]
    raw = isk.plan_passes(part, passes, policy="feedback", pitch_smoothing=0.0)
    smooth = isk.plan_passes(part, passes, policy="feedback")
    assert PITCH_SMOOTHING > 0
    expect = smooth_pitch(raw[0], PITCH_SMOOTHING, isk.SensorSpec().working_distance_m)
    np.testing.assert_allclose(smooth[0].pitch_rad, expect.pitch_rad, atol=1e-12)
    np.testing.assert_allclose(smooth[0].T_part_sensor, expect.T_part_sensor, atol=1e-12)
    assert not np.allclose(smooth[0].pitch_rad, raw[0].pitch_rad)
    j = isk.metrics.pitch_jitter_deg
    assert j(smooth) < 0.5 * j(raw)  # the drone's closed-loop pitch zig-zags
    straight = isk.plan_passes(part, passes, policy="straight")
    np.testing.assert_array_equal(straight[0].pitch_rad, 0.0)


def test_a_coverage_pass_crosses_a_gap_in_its_patch_at_its_height():
    """Two blocks 30 mm apart (the layout keeps a pass whole over gaps up to half the line's
    width): a pass laid over a patch (ends "strip") crosses the gap blind at its height and
    scans the second block; a pass of the paper's (ends "centre") stops 10 profiles into it."""
    from inspectsdk.testing import boxes_part

    with pytest.warns(isk.errors.MultipleBodiesWarning):
        part = boxes_part(
            "two blocks",
            ((0.1, 0.06, 0.02), (-0.065, 0.0, 0.01)),
            ((0.1, 0.06, 0.02), (0.065, 0.0, 0.01)),
        )
    sensor = isk.SensorSpec()
    runs = {}
    for ends in ("strip", "centre"):
        p = isk.Pass((-0.12, 0.0, 0.1), (0.12, 0.0, 0.1), (0.0, 0.0, -1.0), ends)
        (runs[ends],) = isk.plan_passes(part, [p], sensor)
    strip, centre = runs["strip"], runs["centre"]
    x, z = strip.T_part_sensor[:, 0, 3], strip.T_part_sensor[:, 2, 3]
    assert strip.status == "complete"
    assert x.max() > 0.1  # over the second block's far end
    over_gap = np.abs(x) < 0.012
    assert over_gap.sum() > 20
    assert np.allclose(z[over_gap], 0.02 + sensor.working_distance_m, atol=1e-3)
    assert centre.status == "blind"
    assert centre.T_part_sensor[:, 0, 3].max() < 0.0
    m = isk.evaluate(part, [strip], sensor, noise=False)
    assert (m.cloud_points[:, 0] > 0.05).any()  # the second block is scanned


def test_a_coverage_pass_up_a_slope_has_the_step_cap_of_the_surface_under_it():
    """A ramp at 60° to the pass: the planner keeps its profiles 0.5 mm apart on the surface,
    so it advances 0.25 mm a profile; a pass laid over a patch (ends "strip") gets the step
    cap of the surface's length (twice the pass's), a pass of the paper's that of its own."""
    from inspectsdk.part import from_arrays
    from inspectsdk.parts import heightfield_solid
    from inspectsdk.scan import BatchScan

    xs, ys = np.linspace(-0.05, 0.05, 101), np.linspace(-0.1, 0.1, 21)
    z = 0.02 + math.tan(math.radians(60)) * (xs[:, None] + 0.05) * np.ones((1, len(ys)))
    part = from_arrays(*heightfield_solid(xs, ys, z), name="ramp")
    sensor = isk.SensorSpec()
    caps = {}
    for ends in ("strip", "centre"):
        p = isk.Pass((-0.04, 0.0, 0.3), (0.04, 0.0, 0.3), (0.0, 0.0, -1.0), ends)
        scan = BatchScan(part, [p], sensor)
        caps[ends] = (scan.max_steps[0] - 10) / (3.0 / sensor.profile_spacing_m)
        length = scan.u_end[0] - scan.u0[0]
    assert caps["centre"] == pytest.approx(length, abs=2e-3)
    assert caps["strip"] == pytest.approx(2.0 * length, rel=0.05)


@pytest.mark.parametrize("policy", ["feedback", None])
def test_the_planner_keeps_a_pass_within_its_pitch_limits(policy):
    """A ramp at 20° along a pass: the planner pitches to face it; given the pass's pitch
    limits it pitches no farther than them, 5° all along, or from 0 at the start to 20° at
    the end, linear between (the limit at each profile's place along the pass). Held at a
    limit, the shipped policy (None), which was trained without them, still keeps the
    profiles about Δs_opt apart and runs the pass in full."""
    from inspectsdk.part import from_arrays
    from inspectsdk.parts import heightfield_solid

    xs, ys = np.linspace(-0.1, 0.1, 201), np.linspace(-0.1, 0.1, 21)
    z = 0.02 + math.tan(math.radians(20)) * (xs[:, None] + 0.1) * np.ones((1, len(ys)))
    part = from_arrays(*heightfield_solid(xs, ys, z), name="ramp")
    sensor = isk.SensorSpec()
    start, end = (-0.08, 0.0, 0.3), (0.08, 0.0, 0.3)
    kw = dict(pitch_smoothing=0, **({} if policy is None else {"policy": policy}))
    free = isk.plan_passes(part, [isk.Pass(start, end)], sensor, **kw)[0]
    assert np.degrees(np.abs(free.pitch_rad)).max() > 15.0
    for lim in ((5.0, 5.0), (0.0, 20.0)):
        p = isk.Pass(start, end, pitch_limit_deg=lim)
        t = isk.plan_passes(part, [p], sensor, **kw)[0]
        assert t.status == "complete"
        f = np.clip((t.T_part_sensor[:, 0, 3] - start[0]) / p.length_m, 0.0, 1.0)
        allowed = lim[0] + f * (lim[1] - lim[0])
        assert (np.degrees(np.abs(t.pitch_rad)) <= allowed + 0.5).all(), lim
        assert np.degrees(np.abs(t.pitch_rad)).max() > 0.8 * max(lim)  # it pitches up to it
        m = isk.evaluate(part, [t], sensor, noise=False)
        assert m.spacing_mean_mm == pytest.approx(0.5, abs=0.1), lim
        assert m.distance_mae_mm < 0.5, lim


def test_a_coverage_pass_that_makes_no_headway_stops():
    """A policy that does not move the sensor: a pass laid over a patch (ends "strip")
    stops "stalled" after half a line width's profiles; a pass of the paper's runs to its
    step cap, as the training's episodes do."""
    from inspectsdk.testing import boxes_part

    part = boxes_part("block", ((0.12, 0.06, 0.02), (0.0, 0.0, 0.01)))
    sensor = isk.SensorSpec()
    runs = {}
    for ends in ("strip", "centre"):
        p = isk.Pass((-0.04, 0.0, 0.1), (0.04, 0.0, 0.1), (0.0, 0.0, -1.0), ends)
        (runs[ends],) = isk.plan_passes(
            part, [p], sensor, policy=lambda obs: np.zeros((len(obs), 3)), roll=False
        )
    half_line = math.ceil(0.5 * sensor.line_width_m / sensor.profile_spacing_m)
    assert runs["strip"].status == "stalled" and len(runs["strip"]) == half_line + 1
    assert runs["centre"].status == "step_cap" and len(runs["centre"]) > 4 * half_line


def _past_its_end(ends: str):
    """A scan of a block whose sensor stands 5 mm past its pass's end, pitched 35° so that
    its line looks back 65 mm (the profile's centre short of the end)."""
    from inspectsdk.scan import BatchScan
    from inspectsdk.testing import boxes_part

    part = boxes_part("block", ((0.2, 0.06, 0.02), (0.0, 0.0, 0.01)))
    p = isk.Pass((-0.04, 0.0, 0.1), (0.04, 0.0, 0.1), (0.0, 0.0, -1.0), ends)
    scan = BatchScan(part, [p], isk.SensorSpec())
    scan.reset()
    scan.u[0] = scan.u_end[0] + 0.005
    scan.theta[0] = math.radians(35.0)
    return scan


def test_a_coverage_pass_past_its_end_is_complete_once_its_sensor_stops():
    """The sensor past the pass's end, its line looking back: a pass laid over a patch ends
    complete once the sensor has not moved for half a line width's profiles; a pass of the
    paper's does not."""
    sensor = isk.SensorSpec()
    half_line = math.ceil(0.5 * sensor.line_width_m / sensor.profile_spacing_m)
    for ends in ("strip", "centre"):
        scan = _past_its_end(ends)
        for _ in range(half_line + 1):  # the first step moves it: its mark
            _, _, term, trunc, info = scan.step(np.zeros((1, 3)))
            assert scan.seen[0] and scan.centroid[0] < scan.u_end[0] - 0.05
            if term[0] or trunc[0]:
                break
        if ends == "strip":
            assert scan.steps[0] == half_line + 1 and term[0] and info["success"][0]
        else:
            assert not (term[0] or trunc[0])


def test_a_coverage_pass_past_its_end_at_its_step_cap_is_complete():
    """As above, the step cap met first: complete for a pass laid over a patch, cut short
    (truncated, no success) for a pass of the paper's."""
    for ends in ("strip", "centre"):
        scan = _past_its_end(ends)
        scan.max_steps[0] = scan.steps[0] + 20
        for _ in range(20):
            _, _, term, trunc, info = scan.step(np.zeros((1, 3)))
        assert scan.centroid[0] < scan.u_end[0] - 0.05
        if ends == "strip":
            assert term[0] and info["success"][0]
        else:
            assert trunc[0] and not term[0] and not info["success"][0]


def test_a_pass_that_runs_one_way_is_planned_only_that_way(monkeypatch):
    """``way="each"`` plans every pass reversed too but one that runs one way
    (``Pass.one_way``): its own plan stands in for it among the reversed candidates."""
    from inspectsdk import planner
    from inspectsdk.testing import box_part

    box = box_part()
    sensor = isk.SensorSpec(n_points=128)
    down = isk.Pass((-0.1, -0.05, 0.1), (0.1, -0.05, 0.1), one_way=True)
    both = isk.Pass((0.1, 0.05, 0.1), (-0.1, 0.05, 0.1))
    calls = []
    inner = planner.plan_passes

    def spy(part, passes, *args, **kwargs):
        calls.append(list(passes))
        return inner(part, passes, *args, **kwargs)

    monkeypatch.setattr(planner, "plan_passes", spy)
    plan = inner(box, [down, both], sensor, policy="feedback", way="each")
    # the given passes, then the reversed ones: the second alone
    assert calls == [[down, both], [both.reversed()]]
    assert plan[0].scan_pass == down and len(plan) == 2
    assert all(t.status == "complete" for t in plan)


@pytest.mark.filterwarnings("ignore:Part 'two' holds 2 separate bodies")
def test_with_way_each_only_the_kept_plans_stops_are_warned_of(caplog):
    """A pass that goes blind over a gap both ways: the candidates' stops are told as info,
    the kept plan's once, as a warning, under the pass's own index."""
    from inspectsdk.testing import boxes_part

    part = boxes_part(
        "two", ((0.06, 0.06, 0.03), (-0.05, 0, 0.015)), ((0.06, 0.06, 0.03), (0.1, 0, 0.015))
    )
    p = isk.Pass((-0.07, 0.0, 0.1), (0.12, 0.0, 0.1))
    with caplog.at_level("INFO", logger="inspectsdk.planner"):
        plan = isk.plan_passes(
            part, [p, p], isk.SensorSpec(n_points=64), policy="feedback", way="each"
        )
    assert [t.status for t in plan] == ["blind", "blind"]
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert warned == [
        f"pass {k}: stopped early (blind) after {len(plan[k])} profiles (the plan kept of its 2)"
        for k in (0, 1)
    ]
    told = [r.getMessage() for r in caplog.records if r.levelname == "INFO"]
    assert sum("planning stopped early (blind)" in m for m in told) == 4
