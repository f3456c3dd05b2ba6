"""Test helpers and the contract checks that every backend and plugin runs in its own tests.

from inspectsdk.testing import check_raycaster
check_raycaster(MyCaster)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from .part import Part, from_arrays
from .simulate.raycaster import RayCaster


def box_part(
    size: Sequence[float] = (0.4, 0.3, 0.05),
    centre: Sequence[float] = (0.0, 0.0, -0.025),
    name: str = "box",
) -> Part:
    """A box part [m]; by default its top face is the plane z = 0."""
    m = trimesh.creation.box(extents=size)
    m.apply_translation(centre)
    return from_arrays(m.vertices, m.faces, name=name)


def sensor_pose(
    position: Sequence[float], pitch_rad: float = 0.0, yaw_rad: float = 0.0
) -> np.ndarray:
    """(4, 4) T_part_sensor looking down (-Z), scanning along +X rotated by ``yaw_rad`` about
    Z, pitched by ``pitch_rad`` about x_s."""
    R0 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    c, s = np.cos(pitch_rad), np.sin(pitch_rad)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ R0 @ Rx
    T[:3, 3] = position
    return T


def check_raycaster(factory: Callable[[trimesh.Trimesh], RayCaster], atol: float = 1e-6) -> None:
    """Raise AssertionError unless ``factory(mesh)`` behaves as a :class:`RayCaster`.

    Checks: the protocol's attributes; shapes and dtypes; exact distances and outward unit
    normals on a box; misses (inf, NaN normals); occlusion before and beyond max_distance;
    empty batches.
    """
    box = box_part()
    caster = factory(box)
    assert isinstance(caster, RayCaster), "missing name, thread_safe, first_hit or occluded"
    assert isinstance(caster.name, str) and isinstance(caster.thread_safe, bool)
    rng = np.random.default_rng(0)
    m = 500
    targets = np.column_stack(
        [rng.uniform(-0.19, 0.19, m), rng.uniform(-0.14, 0.14, m), np.zeros(m)]
    )
    origins = targets + rng.uniform(0.05, 0.5, (m, 1)) * np.array([0.1, -0.2, 1.0])
    dirs = targets - origins
    true_t = np.linalg.norm(dirs, axis=1)
    dirs /= true_t[:, None]
    # and some rays pointing away from the box
    origins = np.concatenate([origins, origins[:50]])
    dirs = np.concatenate([dirs, -dirs[:50]])
    t, face, normal = caster.first_hit(origins, dirs)
    assert t.shape == (m + 50,) and face.shape == (m + 50,) and normal.shape == (m + 50, 3)
    assert np.issubdtype(face.dtype, np.integer)
    np.testing.assert_allclose(t[:m], true_t, atol=atol, rtol=0, err_msg="hit distance")
    np.testing.assert_allclose(normal[:m], np.tile([0, 0, 1.0], (m, 1)), atol=1e-6)
    assert np.all(np.isinf(t[m:])), "rays pointing away must miss (t = inf)"
    assert np.all(np.isnan(normal[m:])), "misses must have NaN normals"
    assert np.all(face[m:] == -1), "misses must have face -1"
    assert np.all((face[:m] == -1) | ((face[:m] >= 0) & (face[:m] < len(box.faces))))
    short = caster.occluded(origins[:m], dirs[:m], true_t - 1e-4)
    long = caster.occluded(origins[:m], dirs[:m], true_t + 1e-4)
    assert not short.any() and long.all(), "occluded() must honour max_distance"
    t0, f0, n0 = caster.first_hit(np.zeros((0, 3)), np.zeros((0, 3)))
    assert t0.shape == (0,) and f0.shape == (0,) and n0.shape == (0, 3)
    assert caster.occluded(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)).shape == (0,)


def check_kinematics(kinematics, description=None, samples: int = 30, seed: int = 0) -> None:
    """Raise AssertionError unless a kinematics plugin keeps the :class:`Kinematics` contract.

    Checks: joint names match the description; forward() returns a rigid (4, 4) transform;
    FK∘IK round trip from a nearby seed to 1e-6 m / 1e-6 rad; solutions inside the joint
    limits; a pose far beyond reach returns None.
    """
    from .robot import Kinematics

    assert isinstance(kinematics, Kinematics), "missing joint_names, forward or inverse"
    d = description if description is not None else kinematics.description  # type: ignore[attr-defined]
    assert tuple(kinematics.joint_names) == tuple(d.joint_names)
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(d.lower, -np.pi), np.minimum(d.upper, np.pi)
    solved = 0
    for _ in range(samples):
        q = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
        T = kinematics.forward(q)
        assert T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1])
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
        sol = kinematics.inverse(T, q + rng.normal(0, 0.02, len(q)))
        if sol is None:
            continue
        solved += 1
        assert sol.shape == q.shape
        assert np.all(sol >= d.lower - 1e-9) and np.all(sol <= d.upper + 1e-9), "limits"
        T2 = kinematics.forward(sol)
        assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 1e-6, "IK position error"
        cos = (np.trace(T2[:3, :3].T @ T[:3, :3]) - 1) / 2
        assert np.arccos(np.clip(cos, -1, 1)) < 1e-6, "IK orientation error"
    assert solved >= 0.9 * samples, f"IK solved only {solved} of {samples} nearby targets"
    far = np.eye(4)
    far[:3, 3] = [10.0, 0.0, 0.0]
    assert (
        kinematics.inverse(far, np.clip(np.zeros(len(d.joint_names)), d.lower, d.upper)) is None
    ), "an unreachable pose must return None"
