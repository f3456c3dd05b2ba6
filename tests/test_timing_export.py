"""toppra timing and the exports, on the toy arm of inspectsdk.testing (the UR3e's real path:
robots/inspectsdk-ur3e/tests)."""

import json

import numpy as np
import pytest
import yaml

import inspectsdk as isk
from inspectsdk.export import TOLERANCE, ExportError, Trigger, export, load_trajectory, waypoints
from inspectsdk.testing import toy_robot
from inspectsdk.timing import TimingError, time_parameterize


def timed_fixture():
    part = isk.parts.pen_holder()
    sensor = isk.SensorSpec()
    there = isk.centre_pass(part)
    plan = isk.plan_passes(part, [there, there.reversed()], sensor, policy="feedback")
    robot = toy_robot()
    joints = robot.solve(plan, robot.description.T_base_part)
    assert joints.ok, joints.report()
    return robot, joints, time_parameterize(joints, robot, sensor, rate_hz=2000), sensor


@pytest.fixture(scope="module")
def timed():
    return timed_fixture()


def test_limits_hold_on_a_fine_sampling(timed):
    robot, _, tr, _ = timed
    d = robot.description
    assert np.all(np.abs(tr.qd) <= d.velocity * 1.001)
    assert np.all(np.abs(tr.qdd) <= d.acceleration * 1.001)
    # velocities are the derivative of the positions
    dq = np.gradient(tr.q, tr.t, axis=0)
    scan = tr.pass_index == 0
    np.testing.assert_allclose(dq[scan][5:-5], tr.qd[scan][5:-5], atol=5e-3)  # FD at 2 kHz


def test_profile_rate_and_exact_profile_poses(timed):
    _robot, joints, tr, sensor = timed
    for k in (0, 1):
        t = tr.profile_t[tr.profile_pass == k]
        assert np.all(np.diff(t) >= 1 / sensor.max_profile_rate_hz - 1e-9)
        np.testing.assert_array_equal(tr.profile_q[tr.profile_pass == k], joints[k].q)
        # the timed motion passes through every profile pose at its instant
        m = tr.pass_index == k
        q_at = np.stack([np.interp(t, tr.t[m], tr.q[m][:, j]) for j in range(6)], axis=1)
        np.testing.assert_allclose(q_at, joints[k].q, atol=1e-4)
    assert (tr.pass_index == -1).any()  # the move between the passes
    assert np.all(np.diff(tr.t) > 0)


def test_profile_rate_binds_on_a_slow_sensor(timed):
    robot, joints, _, _ = timed
    slow = isk.SensorSpec(max_profile_rate_hz=20.0)
    tr = time_parameterize(joints, robot, slow)
    t = tr.profile_t[tr.profile_pass == 0]
    assert np.diff(t).min() >= 1 / 20 - 1e-9
    assert np.median(np.diff(t)) == pytest.approx(1 / 20, rel=0.02)


def test_unreachable_plan_is_refused_with_the_report():
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="straight")
    robot = toy_robot()
    T_far = np.eye(4)
    T_far[0, 3] = 5.0  # 5 m away: beyond the gantry's travel
    joints = robot.solve(plan, T_far)
    with pytest.raises(
        TimingError, match=r"(?s)unreachable poses.*pass 0: \d+ of \d+ poses failed"
    ):
        time_parameterize(joints, robot)


@pytest.mark.parametrize("fmt", ["csv", "json", "yaml", "urscript"])
def test_exports_read_back(timed, tmp_path, fmt):
    _, _, tr, _ = timed
    path = export(tr, tmp_path / f"scan.{ {'urscript': 'script'}.get(fmt, fmt) }")
    assert path.is_file()
    assert not list(tmp_path.glob(".*"))  # no temporary file left
    if fmt == "csv":
        data = np.loadtxt(path, delimiter=",", skiprows=1)
        np.testing.assert_array_equal(data[:, 0], tr.t)
        np.testing.assert_array_equal(data[:, 1:7], tr.q)
        header = path.read_text().splitlines()[0].split(",")
        assert header[0] == "t_s" and header[-1] == "pass"
        # units in the names: the gantry's in m, the wrist's in rad
        assert header[1:7] == ["x_m", "y_m", "z_m", "yaw_rad", "pitch_rad", "roll_rad"]
    elif fmt == "json":
        back = load_trajectory(path)
        for k in ("t", "q", "qd", "qdd", "profile_t", "profile_q", "pass_index"):
            np.testing.assert_array_equal(getattr(back, k), getattr(tr, k))
        assert back.joint_names == tr.joint_names
        units = json.loads(path.read_text())["units"]
        assert units["t"] == "s" and units["joints"] == ["m"] * 3 + ["rad"] * 3
    elif fmt == "yaml":
        keep = waypoints(tr)
        doc = yaml.safe_load(path.read_text())
        assert doc["joint_names"] == list(tr.joint_names)
        pts = doc["points"]
        assert len(pts) == len(keep) < len(tr.t)  # waypoints, not every sample
        np.testing.assert_array_equal([p["positions"] for p in pts], tr.q[keep])
        t = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts]
        np.testing.assert_allclose(t, tr.t[keep], atol=1e-9)
    else:
        check_urscript(path.read_text(), tr)


def check_urscript(text: str, tr, tolerance: float = TOLERANCE, output: int = 0) -> None:
    """What a UR controller requires of the program, and what it must do: the program's
    def ... end, called, with its two helpers ``tick(q)`` and ``step(q, t)`` (servoj, with
    lookahead 0.03-0.2 s and gain 100-2000, t at least one control period); the replayed
    waypoints (as written, rounded) within ``tolerance`` of every sample; the trigger on at
    each pass's first sample and off after its last."""
    lines = text.splitlines()
    body = [ln.strip() for ln in lines if ln and not ln.lstrip().startswith("#")]
    period = 1 / tr.rate_hz
    assert body[0] == "def inspectsdk_scan():" and body[-2:] == ["end", "inspectsdk_scan()"]
    assert body[1:7] == [
        "def tick(q):",
        f"servoj(q, t={period:.4f}, lookahead_time=0.1, gain=300)",
        "end",
        "def step(q, t):",
        "servoj(q, t=t, lookahead_time=0.1, gain=300)",
        "end",
    ]
    assert sum(ln.startswith("def ") for ln in body) == 3 and body.count("end") == 3
    for helper in (body[2], body[5]):
        args = dict(a.split("=") for a in helper[len("servoj(q, ") : -1].split(", "))
        assert 0.03 <= float(args["lookahead_time"]) <= 0.2 and 100 <= float(args["gain"]) <= 2000
    servo = [ln for ln in body if ln.startswith(("tick(", "step("))]
    assert len(lines) < len(servo) + 20 + 4 * len(set(tr.pass_index))
    q = np.array([json.loads(ln[5:].split("]")[0] + "]") for ln in servo])
    dt = np.array([float(ln.split("], ")[1][:-1]) if ln[0] == "s" else period for ln in servo])
    assert dt.min() >= period - 1e-4
    # the program's motion: linear between its waypoints, within the tolerance of every sample
    keep = waypoints(tr, max(tolerance - 5e-6, 0.0))
    assert len(keep) == len(servo) + 1
    np.testing.assert_allclose(q, tr.q[keep[1:]], atol=5e-6 + 1e-12)
    q_prog = np.vstack([tr.q[keep[0]], q])
    t_kept = tr.t[keep]
    replay = np.stack([np.interp(tr.t, t_kept, q_prog[:, j]) for j in range(tr.q.shape[1])], 1)
    assert np.abs(replay - tr.q).max() <= tolerance + 1e-12
    # the trigger: on before the first servoj of each pass, off after its last
    on, off = (
        f"set_standard_digital_out({output}, True)",
        f"set_standard_digital_out({output}, False)",
    )
    passes = sorted(set(int(k) for k in tr.pass_index if k >= 0))
    assert body.count(on) == body.count(off) == len(passes)
    k_of_servo = tr.pass_index[keep[1:]]
    servo_at = [i for i, ln in enumerate(body) if ln.startswith(("tick(", "step("))]
    for k in passes:
        mine = [servo_at[i] for i in np.flatnonzero(k_of_servo == k)]
        assert body[mine[0] - 1] == on and body[mine[-1] + 1] == off


def test_waypoints_keep_the_bound_and_the_segments():
    _, _, tr, _ = timed_fixture()
    for tol in (0.0, 1e-5, 1e-3):
        keep = waypoints(tr, tol)
        replay = np.stack(
            [np.interp(tr.t, tr.t[keep], tr.q[keep][:, j]) for j in range(tr.q.shape[1])], 1
        )
        assert np.abs(replay - tr.q).max() <= tol + 1e-12
        change = np.flatnonzero(np.diff(tr.pass_index) != 0)
        assert set(change) | set(change + 1) | {0, len(tr.t) - 1} <= set(keep)
    assert len(waypoints(tr, 1e-3)) < len(waypoints(tr, 1e-5)) < len(tr.t)
    assert len(waypoints(tr, 0.0)) <= len(tr.t)


def test_a_trigger_of_your_own_and_the_ros_goal(timed, tmp_path):
    _, _, tr, _ = timed
    trig = Trigger(output=None, on="laser_on({k})", off="laser_off({k})")
    text = export(tr, tmp_path / "scan.script", trigger=trig).read_text()
    assert "set_standard_digital_out" not in text
    assert text.count("laser_on(0)") == text.count("laser_off(1)") == 1
    goal = yaml.safe_load(export(tr, tmp_path / "goal.yaml", "ros-goal").read_text())
    assert goal["trajectory"]["joint_names"] == list(tr.joint_names)
    assert len(goal["trajectory"]["points"]) == len(waypoints(tr))
    assert goal["goal_time_tolerance"] == {"sec": 0, "nanosec": 100_000_000}
    T = np.eye(4)
    T[2, 3] = 0.05
    assert (
        "set_tcp(p[0.000000, 0.000000, 0.050000, 0.000000, 0.000000, 0.000000])"
        in export(tr, tmp_path / "tcp.script", T_flange_sensor=T).read_text()
    )
    with pytest.raises(ExportError, match="tolerance"):
        export(tr, tmp_path / "bad.script", tolerance=-1.0)


def test_export_errors_leave_nothing(timed, tmp_path):
    _, _, tr, _ = timed
    with pytest.raises(ExportError, match="unknown format 'docx'"):
        export(tr, tmp_path / "scan.docx")
    with pytest.raises(ExportError, match="ply needs the Metrics"):
        export(tr, tmp_path / "scan.ply")
    assert not list(tmp_path.iterdir())


def test_vectorised_parametrization_equals_toppras():
    """Our evaluation of the constant-acceleration parametrization is toppra's own."""
    import toppra as ta
    from toppra.parametrizer import ParametrizeConstAccel

    from inspectsdk.timing import _ConstAccel

    rng = np.random.default_rng(3)
    ss = np.linspace(0, 1, 30)
    path = ta.SplineInterpolator(ss, np.cumsum(rng.normal(0, 0.1, (30, 3)), axis=0))
    sd = np.concatenate([[0.0], rng.uniform(0.2, 2.0, 28), [0.0]])
    ours, theirs = _ConstAccel(path, ss, sd), ParametrizeConstAccel(path, ss, sd)
    assert ours.duration == pytest.approx(theirs.duration, rel=1e-12)
    t = np.sort(rng.uniform(0, ours.duration, 500))
    q, qd, qdd = ours.sample(t)
    np.testing.assert_allclose(q, theirs(t), atol=1e-12)
    np.testing.assert_allclose(qd, theirs(t, 1), atol=1e-10)
    np.testing.assert_allclose(qdd, theirs(t, 2), atol=1e-8)


def test_workers_give_the_same_result(timed):
    """Passes and segments shared over forked workers: identical IK and timing."""
    robot, joints, tr, sensor = timed
    part = isk.parts.pen_holder()
    there = isk.centre_pass(part)
    plan = isk.plan_passes(part, [there, there.reversed()], sensor, policy="feedback")
    par = robot.solve(plan, joints.T_base_part, workers=2)
    for a, b in zip(joints, par, strict=True):
        np.testing.assert_array_equal(a.q, b.q)
        assert a.failures == b.failures
    tr2 = time_parameterize(par, robot, sensor, rate_hz=2000, workers=2)
    for f in ("t", "q", "qd", "qdd", "pass_index", "profile_t", "profile_q"):
        np.testing.assert_array_equal(getattr(tr, f), getattr(tr2, f), err_msg=f)


def test_toppra_grid_is_refined_where_the_path_bends():
    from inspectsdk.timing import _refined

    n = 201
    ss = np.linspace(0.0, 1.0, n)
    wp = np.column_stack([ss, np.abs(ss - 0.5)])  # one kink, at waypoint 100
    grid = _refined(ss, wp, ss, np.array([1.0, 1.0]), share=0.005, split=4)
    added = np.setdiff1d(np.round(grid, 9), np.round(ss, 9))
    # the two intervals beside the kink, split in four: three new points in each
    quarters = np.arange(1, 4) / 4
    expected = np.concatenate([ss[99] + 0.005 * quarters, ss[100] + 0.005 * quarters])
    np.testing.assert_allclose(added, expected, atol=1e-9)
    assert np.all(np.diff(grid) > 0)
