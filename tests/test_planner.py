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
