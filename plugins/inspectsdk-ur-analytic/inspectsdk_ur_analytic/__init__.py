"""Analytic kinematics of Universal Robots arms for inspectsdk:
``load_robot("ur3e", kinematics="ur-analytic")``.

Forward and inverse kinematics in closed form from each model's nominal DH parameters
(the ``ur-analytic-ik`` package): the inverse gives all (up to eight) branches at once, and
:meth:`URAnalyticKinematics.inverse` returns the one within the joint limits closest to the
seed, each joint taken at the turn (±2π) nearest the seed. Seeded by the previous pose along
a pass, that keeps the branch.

The shipped descriptions' base frames: the UR3e's URDF is built from the DH table (the same
frame); example-robot-data's UR5 and UR10 (ROS ``ur_description``) have ``base_link`` turned by
π about z from the DH base. Their tool0 is the DH flange.
"""

from __future__ import annotations

import math
import threading
from functools import lru_cache

import numpy as np

__all__ = ["MODELS", "URAnalyticKinematics"]

_RZ_PI = np.diag([-1.0, -1.0, 1.0, 1.0])
_TWO_PI = 2 * math.pi
#: Description name → (ur-analytic-ik model, T_urdfbase_dhbase).
MODELS = {"ur3e": ("ur3e", np.eye(4)), "ur5": ("ur5", _RZ_PI), "ur10": ("ur10", _RZ_PI)}


class URAnalyticKinematics:
    """:class:`inspectsdk.robot.Kinematics` in closed form for the arms of :data:`MODELS`."""

    def __init__(self, description):
        import ur_analytic_ik

        if description.name not in MODELS:
            raise ValueError(
                f"{description.name}: the ur-analytic kinematics knows {', '.join(MODELS)}; "
                "use the pinocchio or placo plugin for other arms"
            )
        name, T_base = MODELS[description.name]
        self.description = description
        self.joint_names = tuple(description.joint_names)
        if len(self.joint_names) != 6:
            raise ValueError(f"{description.name}: a UR arm has 6 joints, not {self.joint_names}")
        self._model = getattr(ur_analytic_ik, name)
        self._T_base = T_base
        self._T_base_inv = np.linalg.inv(T_base)
        self._turned = not np.array_equal(T_base, np.eye(4))
        self._lo = np.asarray(description.lower, float)
        self._hi = np.asarray(description.upper, float)
        self._lo_tol, self._hi_tol = self._lo - 1e-12, self._hi + 1e-12

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) T_base_flange at joint positions q (6,) [rad]."""
        T = np.array(self._model.forward_kinematics(*np.asarray(q, float)))
        return self._T_base @ T if self._turned else T

    def solutions(self, T_base_flange: np.ndarray) -> np.ndarray:
        """(k, 6) every IK branch of a pose (k <= 8; 0 where it is out of reach), each joint in
        (-π, π]."""
        sols = self._branches(T_base_flange).reshape(-1, 6)
        return sols[np.isfinite(sols).all(axis=1)]

    def _branches(self, T_base_flange: np.ndarray) -> np.ndarray:
        """The model's IK branches of a pose, as it gives them."""
        T = np.asarray(T_base_flange, float)
        return np.array(self._model.inverse_kinematics(self._T_base_inv @ T if self._turned else T))

    def inverse(self, T_base_flange: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
        """The branch within the joint limits closest to ``q_seed`` (each joint at its turn
        nearest the seed, or the next turn where that lies past a limit); None where no
        branch is within them."""
        sols = self._branches(T_base_flange)  # a NaN branch fails the limit test below
        if sols.size == 0:
            return None
        seed = np.asarray(q_seed, float)
        q = np.empty(6)
        found = _closest()(sols.reshape(-1, 6), seed, self._lo, self._hi, q)
        return q if found else None


def _closest_branch(sols, seed, lo, hi, out) -> bool:
    """Into ``out``, the branch of ``sols`` (k, 6) within [lo, hi] (1e-12 of slack) closest
    to ``seed`` in the sum of |Δq|, each joint at its turn nearest the seed, or the next turn
    where that lies past a limit; whether there is one (NaN branches never are)."""
    best_cost = math.inf
    q = np.empty(6)
    for b in range(sols.shape[0]):
        cost = 0.0
        inside = True
        for j in range(6):
            v = (sols[b, j] - seed[j] + math.pi) % _TWO_PI + seed[j] - math.pi
            if v > hi[j]:
                v -= _TWO_PI
            if v < lo[j]:
                v += _TWO_PI
            if not (lo[j] - 1e-12 <= v <= hi[j] + 1e-12):  # NaN fails too
                inside = False
                break
            q[j] = v
            cost += abs(v - seed[j])
        if inside and cost < best_cost:
            best_cost = cost
            out[:] = q
    return best_cost < math.inf


_COMPILE_LOCK = threading.Lock()


@lru_cache(maxsize=1)
def _closest():
    """:func:`_closest_branch`, compiled with numba (cached on disk) at first use; the plain
    function where numba is not installed. Threads that ask at once wait for one import and
    one compilation."""
    with _COMPILE_LOCK:
        try:
            import numba
        except ImportError:
            return _closest_branch
        return numba.njit(cache=True)(_closest_branch)
