"""The scan task of docs/method.md §5 (contract checks, reward formulas, clipping,
termination) and the controller."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import inspectsdk as isk
from inspectsdk.control import Controller
from inspectsdk.parts import random_surface
from inspectsdk.rl import ProfilometerEnv
from inspectsdk.scan import BatchScan, EnvConfig, clip_action, reward_terms
from inspectsdk.testing import box_part

S = isk.SensorSpec()
CFG = EnvConfig()


def test_gymnasium_and_sb3_check_env():
    env = gym.make("inspectsdk/Profilometer-v0").unwrapped
    check_env(env, skip_render_check=True)
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(ProfilometerEnv(), warn=True)


def test_seeded_rollouts_reproduce():
    def rollout(seed):
        env = ProfilometerEnv()
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(40):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.concatenate(out)

    np.testing.assert_array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))


@pytest.mark.parametrize(
    ("D_mm", "alpha_deg", "ds_mm"),
    [(100, 0, 0.5), (110, 10, 0.75), (85, -20, 0.1), (129, 29, 0.99), (70.5, -3, 0.0)],
)
def test_reward_terms_follow_the_formulas(D_mm, alpha_deg, ds_mm):
    r_d, r_t, r_s = reward_terms(
        np.array([D_mm * 1e-3]),
        np.array([math.radians(alpha_deg)]),
        np.array([ds_mm * 1e-3]),
        np.array([True]),
        S,
        CFG,
    )
    assert r_d[0] == pytest.approx(-(((D_mm - 100) / 30) ** 2))
    assert r_t[0] == pytest.approx(-abs(alpha_deg) / 30)
    assert r_s[0] == pytest.approx(-(((ds_mm - 0.5) / 0.5) ** 2))


@pytest.mark.parametrize(
    ("D_mm", "alpha_deg", "ds_mm", "seen", "which"),
    [
        (140, 0, 0.5, True, 0),
        (60, 0, 0.5, True, 0),
        (100, 31, 0.5, True, 1),
        (100, -40, 0.5, True, 1),
        (100, 0, -0.1, True, 2),
        (100, 0, 1.01, True, 2),
        (100, 0, 0.5, False, 0),
        (100, 0, 0.5, False, 1),
        (100, 0, 0.5, False, 2),
    ],
)
def test_reward_terms_saturate_at_minus_one(D_mm, alpha_deg, ds_mm, seen, which):
    terms = reward_terms(
        np.array([D_mm * 1e-3]),
        np.array([math.radians(alpha_deg)]),
        np.array([ds_mm * 1e-3]),
        np.array([seen]),
        S,
        CFG,
    )
    assert terms[which][0] == -1.0


def test_dynamic_clipping_rules():
    a = np.array(
        [[0.3, -0.7, -0.5], [0.3, 0.7, 0.5], [0.3, 0.7, -0.5], [0.3, -0.7, 0.5], [2.0, -3.0, 0.9]]
    )
    D = np.array([0.11, 0.09, 0.09, 0.11, np.nan])
    alpha = np.array([0.1, -0.1, 0.1, -0.1, 0.0])
    seen = np.array([True, True, True, True, False])
    c = clip_action(a, D, alpha, seen, 0.1)
    # too far: may only approach (Δz >= 0); α > 0: may only pitch up (Δθ >= 0)
    np.testing.assert_array_equal(c[0], [0.3, 0.0, 0.0])
    # too close: may only retreat; α < 0: may only pitch down
    np.testing.assert_array_equal(c[1], [0.3, 0.0, 0.0])
    np.testing.assert_array_equal(c[2], [0.3, 0.0, 0.0])
    np.testing.assert_array_equal(c[3], [0.3, 0.0, 0.0])
    # nothing seen: only the [-1, 1] bounds apply
    np.testing.assert_array_equal(c[4], [1.0, -1.0, 0.9])


def test_pitch_up_reduces_positive_alpha():
    # the sign convention behind the clipping rule, on a real simulated ramp
    ramp = box_part()
    scan = BatchScan(ramp, [isk.centre_pass(ramp)], S, EnvConfig(noise=False))
    scan.reset()
    scan.theta[:] = math.radians(-5)  # pitched down 5°: the flat floor shows α = +5°
    scan.sense(np.array([0]))
    assert math.degrees(scan.alpha[0]) == pytest.approx(5.0, abs=1e-6)
    scan.step(np.array([[0.5, 0.0, 1.0]]))  # Δθ = +1°
    assert math.degrees(scan.alpha[0]) == pytest.approx(4.0, abs=1e-6)


def flat_scan(**cfg):
    box = box_part()
    return BatchScan(box, [isk.centre_pass(box)], S, EnvConfig(noise=False, **cfg))


def test_episode_starts_at_working_distance_and_succeeds_at_the_end():
    scan = flat_scan()
    obs = scan.reset()
    assert scan.D[0] == pytest.approx(S.working_distance_m, abs=1e-9)
    assert obs[0, 4] == pytest.approx(0.0, abs=1e-6) and scan.theta[0] == 0
    steps = 0
    while True:
        _, r, term, trunc, info = scan.step(np.array([[0.5, 0.0, 0.0]]))
        steps += 1
        assert r[0] == pytest.approx(0.0, abs=1e-6)  # on target: every term 0
        if term[0] or trunc[0]:
            break
    assert term[0] and info["success"][0] and not trunc[0]
    # the 0.4 m box, from 3 mm inside its edge, at 0.5 mm a profile
    assert steps == pytest.approx((0.4 - CFG.start_inset_m) / 0.5e-3, abs=2)


def test_blind_termination():
    scan = flat_scan(max_blind_steps=3)
    scan.reset()
    scan.h[:] += 0.2 - 1e-3  # lift the sensor: nothing within the depth of field
    for _k in range(3):
        _, r, term, _, info = scan.step(np.array([[0.5, 0.0, 0.0]]))
    assert term[0] and info["blind"][0] and r[0] == -CFG.failure_penalty


def test_workspace_termination():
    scan = flat_scan(workspace_h_m=0.01, max_blind_steps=100)
    scan.reset()
    _, r, term, _, info = scan.step(np.array([[0.5, -1.0, 0.0]]))  # 1 mm up: still inside
    assert not term[0] and r[0] > -1
    scan.h[:] += 0.0095  # the sensor is now 10.5 mm above its start height
    _, r, term, _, info = scan.step(np.array([[0.5, 0.0, 0.0]]))
    assert term[0] and info["out_of_workspace"][0] and not info["success"][0]
    assert r[0] == -CFG.failure_penalty


def test_step_cap_truncates():
    scan = flat_scan(max_steps_factor=0.01)
    scan.reset()
    for _ in range(scan.max_steps[0]):
        _, _, term, trunc, _ = scan.step(np.array([[0.0, 0.0, 0.0]]))
    assert trunc[0] and not term[0]


def test_random_surfaces_are_valid_and_varied():
    rng = np.random.default_rng(0)
    a, b = random_surface(rng), random_surface(rng)
    assert a.is_watertight and b.is_watertight
    assert not np.array_equal(a.vertices[:50], b.vertices[:50])


def test_observe_position_false_hides_only_the_position():
    """EnvConfig(observe_position=False): u, v, h read 0; the rest of the state, the
    rewards and the motion are those of the paper's state."""
    part = box_part(size=(0.12, 0.3, 0.05))
    runs = []
    for seen in (True, False):
        scan = BatchScan(part, [isk.centre_pass(part)], S, EnvConfig(observe_position=seen))
        obs, rows = scan.reset(), []
        for _ in range(30):
            obs, r, *_ = scan.step(np.array([[1.0, 0.3, 0.2]]))
            rows.append(np.append(obs[0], r))
        runs.append(np.array(rows))
    paper, hidden = runs
    assert np.abs(paper[:, 0]).max() > 0 and np.abs(paper[:, 2]).max() > 0  # u, h move
    np.testing.assert_array_equal(hidden[:, :3], 0.0)
    np.testing.assert_array_equal(hidden[:, 3:], paper[:, 3:])
    from inspectsdk.scan import observation_mask

    np.testing.assert_array_equal(observation_mask(EnvConfig()), np.ones(7))
    np.testing.assert_array_equal(
        observation_mask(EnvConfig(observe_position=False)), [0, 0, 0, 1, 1, 1, 1]
    )


def test_recovery_action_turns_the_pitch_back_to_nominal():
    from inspectsdk.control import recovery_action

    cfg, sensor = EnvConfig(), isk.SensorSpec()
    obs = np.zeros((3, 7))
    obs[:, 4], obs[:, 6] = 1.0, 0.0  # a blind profile: D at the far end, no spacing
    obs[:, 3] = np.radians([10.0, 0.5, -0.25]) / cfg.pitch_limit_rad
    a = recovery_action(obs, sensor, cfg)
    fb = Controller(sensor, cfg)(obs)
    np.testing.assert_allclose(a[:, :2], fb[:, :2])  # the controller's advance and approach
    assert a[0, 1] == 1.0  # full approach
    step = cfg.step_limits[2]
    np.testing.assert_allclose(
        a[:, 2], [-1.0, -math.radians(0.5) / step, math.radians(0.25) / step]
    )


def test_a_blind_profile_too_near_backs_away():
    """A profile that sees nothing because the part lies nearer than the measuring range is
    told apart from one that sees nothing beyond it (both read as far in the state), and the
    planner's fallback backs away from the near one at the full rate."""
    from inspectsdk.control import recovery_action

    cfg, sensor = EnvConfig(noise=False), isk.SensorSpec()
    box = box_part()
    scan = BatchScan(box, [isk.centre_pass(box)] * 3, sensor, cfg)
    obs = scan.reset()
    assert scan.seen.all() and not scan.near.any()
    # 10 mm from the top (range 70-130 mm), at W_d, 20 mm beyond the range
    scan.h[:] = np.array([0.010, sensor.working_distance_m, sensor.depth_max_m + 0.02])
    scan.sense(np.arange(3))
    np.testing.assert_array_equal(scan.seen, [False, True, False])
    np.testing.assert_array_equal(scan.near, [True, False, False])
    obs = scan.observation()
    a = recovery_action(obs, sensor, cfg, near=scan.near)
    assert a[0, 1] == -1.0  # back away along the optical axis
    assert a[2, 1] == 1.0  # approach: the part is beyond the range
    np.testing.assert_allclose(a[1:], recovery_action(obs[1:], sensor, cfg))


def _ramp_part(angle_deg: float = 20.0):
    """Flat at 50 mm for x < 0, then rising along +X at ``angle_deg`` to x = 0.1 m, then flat;
    extruded across Y (the laser line's direction on a pass along X)."""
    from inspectsdk.part import from_arrays
    from inspectsdk.parts import heightfield_solid

    xs = np.array([-0.15, 0.0, 0.1, 0.15])
    z = 0.05 + np.tan(math.radians(angle_deg)) * np.clip(xs, 0.0, 0.1)
    v, f = heightfield_solid(xs, np.array([-0.08, 0.08]), np.repeat(z[:, None], 2, 1))
    return from_arrays(v, f, name="ramp")


def test_preview_sees_the_surface_ahead():
    """EnvConfig(preview_m=L): the state's last two entries are α and D - W_d of the
    surface L ahead, at the present height and pitch, checked against the ramp's geometry."""
    from inspectsdk.scan import OBS_NAMES, PREVIEW_NAMES, obs_dim, obs_names

    part = _ramp_part(20.0)
    L = 0.2
    cfg = EnvConfig(noise=False, preview_m=L)
    assert obs_dim(EnvConfig()) == 7 and obs_names(cfg) == OBS_NAMES + PREVIEW_NAMES
    scan = BatchScan(part, [isk.centre_pass(part)], S, cfg)
    obs = scan.reset()
    assert obs.shape == (1, 9)
    x_ahead = scan.poses()[0, 0, 3] + L
    assert 0.0 < x_ahead < 0.1  # on the ramp
    z_ahead = 0.05 + math.tan(math.radians(20.0)) * x_ahead
    D_ahead = scan.poses()[0, 2, 3] - z_ahead  # pitch 0: depth = height above the surface
    # the ramp rises towards the scan direction: it faces back, α < 0
    assert math.degrees(scan.alpha_ahead[0]) == pytest.approx(-20.0, abs=1e-3)
    assert scan.D_ahead[0] == pytest.approx(D_ahead, abs=1e-6)
    assert obs[0, 7] == pytest.approx(math.radians(-20.0) / cfg.alpha_norm_rad, abs=1e-5)
    half = S.measuring_range_m / 2
    assert obs[0, 8] == pytest.approx((D_ahead - S.working_distance_m) / half, abs=1e-5)
    # the present profile, on the flat: α 0, D = W_d
    assert obs[0, 5] == pytest.approx(0.0, abs=1e-6) and obs[0, 4] == pytest.approx(0, abs=1e-6)


def test_preview_off_the_part_repeats_the_present_profile():
    part = _ramp_part(20.0)
    scan = BatchScan(part, [isk.centre_pass(part)], S, EnvConfig(noise=False, preview_m=1.0))
    obs = scan.reset()
    np.testing.assert_allclose(obs[0, 7:], obs[0, [5, 4]], atol=1e-7)


def test_preview_leaves_the_paper_state_and_the_motion_alone():
    part = _ramp_part(20.0)
    runs = []
    for L in (0.0, 0.01):
        scan = BatchScan(part, [isk.centre_pass(part)], S, EnvConfig(preview_m=L))
        obs, rows = scan.reset(), []
        for _ in range(40):
            obs, r, *_ = scan.step(np.array([[1.0, 0.3, -0.2]]))
            rows.append(np.append(obs[0, :7], r))
        runs.append(np.array(rows))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_preview_env_passes_the_env_checkers_and_bad_lengths_are_refused():
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = ProfilometerEnv(config=EnvConfig(preview_m=0.005), residual=True)
    check_env(env, skip_render_check=True)
    sb3_check(env, warn=True)
    assert env.observation_space.shape == (9,)
    for bad in (-0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match="preview_m"):
            EnvConfig(preview_m=bad)
    assert EnvConfig.from_dict(EnvConfig(preview_m=0.005).to_dict()) == EnvConfig(preview_m=0.005)


def test_the_controller_with_the_preview_pitches_before_the_edge():
    """The controller under EnvConfig(preview_m=L) sees the surface turn ahead (its lever
    pitch), and so starts pitching before the laser line reaches a ramp; without the preview
    it waits."""
    cfg = EnvConfig(noise=False, preview_m=0.005)
    W, paper = Controller(S, cfg).W, Controller(S, EnvConfig()).W
    assert W.shape == (3, 9) and paper.shape == (3, 7)
    np.testing.assert_array_equal(W[:, :7], paper)
    part = _ramp_part(20.0)
    first_pitch = {}
    for name, c in (("paper", EnvConfig(noise=False)), ("preview", cfg)):
        scan = BatchScan(part, [isk.centre_pass(part)], S, c)
        obs, policy = scan.reset(), Controller(S, c)
        while abs(scan.theta[0]) < math.radians(0.5):
            obs, *_ = scan.step(policy(obs))
        first_pitch[name] = scan.centroid[0] + scan.origin[0] @ scan.d[0]  # x of the line
    assert first_pitch["paper"] > 0.0 > first_pitch["preview"] > -0.006


def test_lever_pitch_matches_its_formula_on_hand_set_states():
    """Δθ = (g·α + ff·κ·Δy) / clip(1 + κ·D, LEVER_BOUNDS), κ = (α_ahead - α) / L."""
    from inspectsdk.control import LEVER_BOUNDS, lever_pitch

    cfg = EnvConfig(preview_m=0.005)
    obs = np.zeros((3, 9))
    obs[:, 4] = [0.1, 0.0, 0.0]  # D - W_d = 3 mm, 0, 0
    obs[:, 5] = [0.01, 0.01, 0.01]  # α = 0.45°
    obs[:, 7] = [0.05, 0.5, -0.5]  # a gentle convex curve, an edge ahead, a concave edge
    alpha = math.radians(0.45)
    kappa = (obs[:, 7] * cfg.alpha_norm_rad - alpha) / 0.005
    D = np.array([0.103, 0.1, 0.1])
    lever = np.array([1 + kappa[0] * D[0], LEVER_BOUNDS[1], LEVER_BOUNDS[0]])
    assert 1.2 < lever[0] < 1.8  # the first row is inside the bounds, the others are held
    dy = np.full(3, 0.5e-3)
    want = (0.5 * alpha + 0.7 * kappa * dy) / lever / cfg.step_limits[2]
    got = lever_pitch(obs, S, cfg, dy, g_alpha=0.5, feedforward=0.7)
    np.testing.assert_allclose(got, np.clip(want, -1, 1), rtol=1e-12)
    assert 0 < got[1] < 1 and got[2] == -1.0  # the concave row is clipped to the step limit
    # the controller uses it under the preview, with its own advance; 1-D states too
    pol = Controller(S, cfg)
    a = pol(obs)
    np.testing.assert_allclose(a[:, 2], lever_pitch(obs, S, cfg, a[:, 0] * 1e-3))
    np.testing.assert_allclose(pol(obs[0]), a[0])
    with pytest.raises(ValueError, match="preview_m"):
        lever_pitch(obs[:, :7], S, EnvConfig(), dy)
    with pytest.raises(ValueError, match="lever"):
        Controller(S, cfg, lever=math.nan)
    # without a lever, the linear law's pitch: g_alpha·α, the surface ahead unseen
    blind_ahead = Controller(S, cfg, lever=None)
    np.testing.assert_array_equal(blind_ahead(obs)[:, 2], blind_ahead.linear(obs)[:, 2])


def test_lever_pitch_does_not_chatter_on_a_convex_arc():
    """On an arc of radius 0.12 m (the pen holder's barrel, along the pass) the lever pitch
    turns the pitch more smoothly than the plain controller, and measures the orientation
    better."""
    from inspectsdk.metrics import pitch_jitter_deg
    from inspectsdk.part import from_arrays
    from inspectsdk.parts import heightfield_solid

    R, xs = 0.12, np.linspace(-0.09, 0.09, 181)
    z = 0.1 + np.sqrt(R**2 - xs**2) - R
    v, f = heightfield_solid(xs, np.array([-0.08, 0.08]), np.repeat(z[:, None], 2, 1))
    part = from_arrays(v, f, name="arc")
    cfg = EnvConfig(preview_m=0.005)
    rows = {
        "plain": (Controller(S), EnvConfig()),
        "lever": (Controller(S, cfg), cfg),
    }
    jitter, ori = {}, {}
    for name, (policy, c) in rows.items():
        plan = isk.plan_passes(  # the laws' own pitch
            part, [isk.centre_pass(part)], S, policy, config=c, pitch_smoothing=0.0
        )
        assert plan[0].status == "complete"
        jitter[name] = pitch_jitter_deg(plan)
        ori[name] = isk.evaluate(part, plan, isk.SensorSpec(n_points=256)).orientation_mae_deg
    assert jitter["lever"] < jitter["plain"]
    assert ori["lever"] < ori["plain"]


def test_depth_statistic_mean_or_median_on_hand_set_profiles():
    """EnvConfig.depth_statistic: D is the mean or the median of the valid points'
    depths; α is the mean normal's angle either way; a profile without points gives NaN."""
    from inspectsdk.scan import profile_d_alpha

    depth = np.array([[0.10, 0.10, 0.10, 0.07, 9.0], [0.2, 0.2, 0.2, 0.2, 0.2]])
    valid = np.array([[True, True, True, True, False], [False] * 5])
    tilt = math.radians(10.0)  # every normal tilted 10° towards +y in the pitch plane
    normals = np.tile([0.0, math.sin(tilt), -math.cos(tilt)], (2, 5, 1))
    R = np.tile(np.eye(3), (2, 1, 1))
    D_mean, a_mean = profile_d_alpha(depth, normals, valid, R, "mean")
    D_med, a_med = profile_d_alpha(depth, normals, valid, R, "median")
    assert D_mean[0] == pytest.approx(0.0925) and D_med[0] == pytest.approx(0.10)
    np.testing.assert_array_equal(a_mean, a_med)
    assert a_mean[0] == pytest.approx(tilt)
    assert np.isnan(D_mean[1]) and np.isnan(D_med[1]) and np.isnan(a_mean[1])
    # random profiles, any number of valid points: each row's numpy median
    rng = np.random.default_rng(0)
    depth = rng.normal(0.1, 0.01, (40, 17))
    valid = rng.random((40, 17)) < rng.random((40, 1))
    R40, n40 = np.tile(np.eye(3), (40, 1, 1)), np.tile(normals[:1, :1], (40, 17, 1))
    D, _ = profile_d_alpha(depth, n40, valid, R40, "median")
    want = [np.median(d[v]) if v.any() else np.nan for d, v in zip(depth, valid, strict=True)]
    np.testing.assert_array_equal(D, want)
    with pytest.raises(ValueError, match="depth_statistic"):
        EnvConfig(depth_statistic="mode")
    d = EnvConfig(depth_statistic="median").to_dict()
    assert EnvConfig.from_dict(d).depth_statistic == "median"


def test_the_median_depth_holds_the_pen_holder_nearer_its_distance_floor():
    """On the pen holder (a profile across its barrel is curved, so its depths are
    skewed) the feedback controller that holds the median depth at W_d scans with a signed
    distance median near 0 and a smaller distance MAE than the one holding the mean, which
    leaves the skew in every point (-1.5 mm)."""
    part = isk.parts.pen_holder()
    passes = isk.default_passes(part, S)
    scores = {}
    for stat in ("mean", "median"):
        cfg = EnvConfig(depth_statistic=stat)
        plan = isk.plan_passes(part, passes, S, policy=Controller(S, cfg), config=cfg)
        assert plan[0].status == "complete"
        scores[stat] = isk.evaluate(part, plan, S, seed=0)
    assert scores["mean"].distance_median_mm < -1.0
    assert abs(scores["median"].distance_median_mm) < 0.3
    assert scores["median"].distance_mae_mm < 0.97 * scores["mean"].distance_mae_mm


def test_hold_advance_on_hand_set_states():
    """Controller(hold=k): Δy = s + k·D·Δθ, s the linear law's Δy, Δθ the step's pitch as
    the dynamic clipping lets it act; held to [0.2·s, the limit]."""
    from inspectsdk.control import ADVANCE_FLOOR

    cfg = EnvConfig()  # the plain controller: its pitch does not depend on Δy
    law = Controller(S, cfg, hold=0.3)
    obs = np.zeros((4, 7))
    obs[:, 4] = [0.0, 0.1, 0.0, 0.0]  # D = W_d, W_d + 3 mm
    obs[:, 5] = [0.02, -0.02, 0.0, -1.0]  # α = 0.9°, -0.9°, 0, -45° (a full pitch step)
    obs[:, 6] = [0.5, 0.5, 0.5, 0.0]  # Δs = Δs_opt, Δs_opt, Δs_opt, 0
    linear = law.linear(obs)
    got = law(obs)
    D = S.working_distance_m + obs[:, 4] * S.measuring_range_m / 2
    lim = cfg.step_limits
    s = linear[:, 0]
    want = np.clip(s + 0.3 * D * linear[:, 2] * lim[2] / lim[0], ADVANCE_FLOOR * s, 1.0)
    np.testing.assert_allclose(got[:, 0], want, rtol=1e-12)
    np.testing.assert_array_equal(got[:, 1:], linear[:, 1:])
    assert got[0, 0] > s[0] and got[1, 0] < s[1] and got[2, 0] == s[2]
    assert s[3] > got[3, 0] > ADVANCE_FLOOR * s[3]
    full = Controller(S, cfg, hold=1.0)(obs)  # -1.7 mm of shift
    assert full[3, 0] == pytest.approx(ADVANCE_FLOOR * s[3])  # held at the floor
    # with the lever pitch: where the pitch turns against α the clipping will stop it,
    # so the advance makes up for nothing
    pcfg = EnvConfig(preview_m=0.005)
    lever = Controller(S, pcfg, lever=0.7, hold=0.3)
    o = np.zeros((1, 9))
    o[0, 5], o[0, 6], o[0, 7] = 0.001, 0.5, -0.05  # α > 0, the surface turning away
    a = lever(o)
    base = Controller(S, pcfg, lever=0.7)(o)
    assert base[0, 2] < 0 and a[0, 0] == base[0, 0]
    np.testing.assert_array_equal(Controller(S, pcfg, lever=0.7, hold=0)(o), base)
    for bad in (-0.1, 1.1, math.nan):
        with pytest.raises(ValueError, match="hold"):
            Controller(S, cfg, hold=bad)


def test_the_held_advance_scans_the_pen_holder_more_evenly():
    """At the pen holder's concave ends the controller turns the sensor about the
    surface and its line sweeps ahead about 2 mm a profile (Δs_opt 0.5 mm); the "preview"
    planner's held advance (hold 0.3) spaces its profiles more evenly and
    covers more of the part than the same controller without it."""
    from inspectsdk.control import PREVIEW_CONFIG

    part = isk.parts.pen_holder()
    passes = isk.default_passes(part, S)
    scores = {}
    for name, pol in (("off", Controller(S, PREVIEW_CONFIG)), ("held", "preview")):
        plan = isk.plan_passes(part, passes, S, policy=pol, config=PREVIEW_CONFIG)
        assert plan[0].status == "complete"
        scores[name] = isk.evaluate(part, plan, S, seed=0)
    off, held = scores["off"], scores["held"]
    assert off.spacing_std_mm > 0.35 and held.spacing_std_mm < 0.85 * off.spacing_std_mm
    assert held.coverage > off.coverage + 0.01
    assert held.distance_mae_mm < off.distance_mae_mm


def _monitored(i, folder, length_m=0.15):
    """A thunk of a residual env on short random surfaces (episodes of a few hundred
    steps), under SB3's Monitor as the training wraps it."""
    from stable_baselines3.common.monitor import Monitor

    from inspectsdk.rl.config import TrainConfig, base_controller

    cfg = TrainConfig()

    def thunk():
        env = ProfilometerEnv(
            S, cfg.env, 0.3, length_m, residual=True, base=base_controller(cfg, S)
        )
        return Monitor(env, str(folder / f"env{i}"), info_keywords=("success",))

    return thunk


def test_envs_stepped_in_one_batched_scan_step_as_each_alone(tmp_path):
    """ScanVecEnv (the envs' rows in one BatchScan, their next episodes set up in a
    worker) returns what the envs stepped one by one return, to the bit, across resets;
    their Monitors log the same episodes."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from inspectsdk.rl.vec import ScanVecEnv

    (tmp_path / "one").mkdir()
    (tmp_path / "batch").mkdir()
    one = DummyVecEnv([_monitored(i, tmp_path / "one") for i in range(3)])
    batch = ScanVecEnv([_monitored(i, tmp_path / "batch") for i in range(3)])
    try:
        for v in (one, batch):
            v.seed(11)
        assert np.array_equal(one.reset(), batch.reset())
        rng = np.random.default_rng(5)
        ended = 0
        for k in range(700):
            a = (0.3 * rng.uniform(-1, 1, (3, 3))).astype(np.float32)
            o1, r1, d1, i1 = one.step(a)
            o2, r2, d2, i2 = batch.step(a)
            assert np.array_equal(o1, o2), k
            # DummyVecEnv keeps rewards in float32; ScanVecEnv in float64, as SubprocVecEnv
            assert r2.dtype == np.float64 and np.array_equal(r1, r2.astype(np.float32)), k
            assert np.array_equal(d1, d2), k
            for x, y in zip(i1, i2, strict=True):
                assert x.keys() == y.keys(), k
                for key in x.keys() - {"episode"}:
                    assert np.array_equal(x[key], y[key]), (k, key)
            ended += int(d1.sum())
        assert ended >= 2  # the check crossed resets
    finally:
        one.close()
        batch.close()

    def episodes(folder):
        return [
            [line.split(",")[:2] + line.split(",")[3:] for line in f.read_text().splitlines()[2:]]
            for f in sorted(folder.glob("*.monitor.csv"))
        ]

    assert episodes(tmp_path / "one") == episodes(tmp_path / "batch")  # r, l, success


def test_a_dead_prefetch_worker_is_reported(tmp_path):
    from inspectsdk.rl.vec import ScanVecEnv

    venv = ScanVecEnv([_monitored(i, tmp_path) for i in range(2)])
    try:
        venv._prefetch._proc.kill()
        venv._prefetch._proc.join()
        with pytest.raises(RuntimeError, match="prefetch worker died"):
            venv.reset()
    finally:
        venv.close()


def test_a_stack_holds_each_scans_state_and_refuses_what_it_cannot_step():
    part = random_surface(np.random.default_rng(2), 0.15)
    scan = BatchScan(part, [isk.centre_pass(part)] * 3, S, CFG)
    # every array of one row per pass is in the state a stack joins and put replaces
    rows = {k for k, v in vars(scan).items() if isinstance(v, np.ndarray) and len(v) == 3}
    from inspectsdk.scan.batch import PER_SCAN

    assert rows == set(PER_SCAN)
    with pytest.raises(ValueError, match="scan 0 has 3 passes"):
        BatchScan.stack([scan])
    one = BatchScan(part, [isk.centre_pass(part)], S, CFG)
    other = BatchScan(part, [isk.centre_pass(part)], S, EnvConfig(noise=False))
    with pytest.raises(ValueError, match="scan 1's sensor or config"):
        BatchScan.stack([one, other])
    with pytest.raises(ValueError, match="put a one-pass scan into a stack"):
        one.put(0, one)
