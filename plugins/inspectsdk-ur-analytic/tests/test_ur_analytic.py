"""The analytic UR kinematics: FK equal to the URDFs' (through Pinocchio) to 1e-9 m, every
IK branch round-trips, the seed picks the branch, and the inspectsdk kinematics contract."""

import math

import numpy as np
import pytest

from inspectsdk import _plugins
from inspectsdk.robot import load_robot
from inspectsdk.testing import check_kinematics

ARMS = ["ur3e", "ur5", "ur10"]


def test_registered_by_name():
    assert "ur-analytic" in _plugins.available("inspectsdk.kinematics")


@pytest.mark.parametrize("arm", ARMS)
def test_forward_kinematics_is_the_urdfs(arm):
    pytest.importorskip("inspectsdk_pinocchio", reason="Pinocchio reads the URDF")
    ours, urdf = load_robot(arm, "ur-analytic"), load_robot(arm, "pinocchio")
    d = ours.description
    rng = np.random.default_rng(0)
    for q in rng.uniform(d.lower, d.upper, (1000, 6)):
        T, U = ours.kinematics.forward(q), urdf.kinematics.forward(q)
        assert np.abs(T[:3, 3] - U[:3, 3]).max() < 1e-9
        assert np.abs(T[:3, :3] - U[:3, :3]).max() < 1e-9


@pytest.mark.parametrize("arm", ARMS)
def test_every_branch_round_trips(arm):
    robot = load_robot(arm, "ur-analytic")
    kin = robot.kinematics
    rng = np.random.default_rng(1)
    branches = []
    for q in rng.uniform(-math.pi, math.pi, (1000, 6)):
        T = kin.forward(q)
        sols = kin.solutions(T)
        branches.append(len(sols))
        assert len(sols) >= 1
        for s in sols:  # every branch reaches the pose
            np.testing.assert_allclose(kin.forward(s), T, atol=1e-9)
        # the configuration drawn is one of the branches (up to turns)
        d = (sols - q + math.pi) % (2 * math.pi) - math.pi
        assert np.abs(d).max(axis=1).min() < 1e-6
        # seeded at it, the inverse returns it
        np.testing.assert_allclose(kin.inverse(T, q), q, atol=1e-6)
    assert max(branches) == 8 and np.mean(branches) > 6


def test_the_nearest_turn_within_the_limits():
    robot = load_robot("ur3e", "ur-analytic")
    kin = robot.kinematics
    q = np.array([-3.0, -1.2, 1.5, -1.9, -1.57, 3.1])
    T = kin.forward(q)
    seed = q.copy()
    seed[0] += 2 * math.pi  # a seed a turn away: the solution follows it
    np.testing.assert_allclose(kin.inverse(T, seed)[0], q[0] + 2 * math.pi, atol=1e-6)
    seed[5] += 2 * math.pi  # 3.1 + 2π lies past the limit 2π: the turn within it
    np.testing.assert_allclose(kin.inverse(T, seed)[5], q[5], atol=1e-6)
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.0]  # beyond the UR3e's reach
    assert kin.inverse(far, q) is None


def test_the_contract_and_unknown_arms():
    for arm in ARMS:
        r = load_robot(arm, "ur-analytic")
        check_kinematics(r.kinematics, r.description)
    with pytest.raises(ValueError, match="knows ur3e, ur5, ur10"):
        load_robot("panda", "ur-analytic")


def test_the_compiled_branch_choice_is_the_plain_one():
    """The numba kernel and the Python function it compiles choose the same branch; NaN
    branches and branches past the limits are never chosen."""
    from inspectsdk_ur_analytic import _closest, _closest_branch

    rng = np.random.default_rng(3)
    lo, hi = np.full(6, -2 * math.pi), np.full(6, 2 * math.pi)
    lo[2], hi[2] = -0.5, 0.5  # a narrow elbow: many branches fall outside
    found_any = missed_any = False
    for _ in range(300):
        sols = rng.uniform(-math.pi, math.pi, (8, 6))
        sols[rng.random(8) < 0.2] = np.nan
        seed = rng.uniform(-7, 7, 6)
        a, b = np.zeros(6), np.zeros(6)
        found = _closest_branch(sols, seed, lo, hi, a)
        assert _closest()(sols, seed, lo, hi, b) == found
        found_any |= found
        missed_any |= not found
        if found:
            np.testing.assert_allclose(a, b, atol=1e-12)
            assert np.all(a >= lo - 1e-12) and np.all(a <= hi + 1e-12)
            turns = (a - sols) / (2 * math.pi)  # a branch, up to whole turns per joint
            hit = np.all(np.abs(turns - np.round(turns)) < 1e-9, axis=1)
            assert hit.any()
    assert found_any and missed_any
