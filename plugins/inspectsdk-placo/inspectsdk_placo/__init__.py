"""placo kinematics for inspectsdk: ``load_robot("panda", kinematics="placo")``.

placo's KinematicsSolver (a QP per iteration) with a hard frame task on the flange, the joint
limits as constraints, and a soft joints task that pulls towards the seed: with redundant arms
(the Panda's 7 joints) this posture regularisation picks the solution next to the previous
pose. Joints outside the description's chain (grippers) are masked.
"""

from __future__ import annotations

import hashlib
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

__all__ = ["PlacoKinematics"]


def _kinematic_urdf(path) -> Path:
    """The URDF without visual and collision elements (placo would try to load their meshes,
    which may be package:// URIs it cannot resolve); cached by content."""
    text = Path(path).read_bytes()
    out = (
        Path(tempfile.gettempdir())
        / "inspectsdk-placo"
        / (hashlib.sha1(text).hexdigest()[:16] + ".urdf")
    )
    if not out.is_file():
        root = ET.fromstring(text)
        for link in root.iter("link"):
            for tag in ("visual", "collision"):
                for el in link.findall(tag):
                    link.remove(el)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp")
        ET.ElementTree(root).write(tmp)
        tmp.replace(out)
    return out


class PlacoKinematics:
    """:class:`inspectsdk.robot.Kinematics` on placo."""

    def __init__(
        self,
        description,
        tol_m: float = 1e-7,
        tol_rad: float = 1e-7,
        max_iter: int = 50,
        posture_weight: float = 1e-4,
    ):
        import placo

        self.description = description
        self.joint_names = tuple(description.joint_names)
        self._urdf = _kinematic_urdf(description.urdf_path)
        self.robot = placo.RobotWrapper(str(self._urdf), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(False)
        for name in self.robot.joint_names():
            if name not in self.joint_names:
                self.solver.mask_dof(name)
        for name, lo, hi in zip(
            self.joint_names, description.lower, description.upper, strict=True
        ):
            self.robot.set_joint_limits(name, float(lo), float(hi))
        self.task = self.solver.add_frame_task(description.flange_frame, np.eye(4))
        self.task.configure("flange", "hard", 1.0, 1.0)
        self.posture = self.solver.add_joints_task()
        self.posture.configure("posture", "soft", posture_weight)
        self.lower, self.upper = np.asarray(description.lower), np.asarray(description.upper)
        self.tol_m, self.tol_rad, self.max_iter = tol_m, tol_rad, max_iter
        self._set(np.clip(np.zeros(len(self.joint_names)), self.lower, self.upper))
        self._T_world_base = self.robot.get_T_world_frame(description.base_frame)
        self._T_base_world = np.linalg.inv(self._T_world_base)

    def _set(self, q: np.ndarray) -> None:
        for name, v in zip(self.joint_names, q, strict=True):
            self.robot.set_joint(name, float(v))
        self.robot.update_kinematics()

    def _get(self) -> np.ndarray:
        return np.array([self.robot.get_joint(n) for n in self.joint_names])

    def forward(self, q: np.ndarray) -> np.ndarray:
        self._set(np.asarray(q, float))
        return self._T_base_world @ self.robot.get_T_world_frame(self.description.flange_frame)

    def inverse(self, T_base_flange: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
        T = np.asarray(T_base_flange, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"T_base_flange must be a finite (4, 4) transform, got {T!r}")
        seed = np.clip(np.asarray(q_seed, float), self.lower, self.upper)
        self._set(seed)
        target = self._T_world_base @ T
        self.task.T_world_frame = target
        self.posture.set_joints(dict(zip(self.joint_names, seed.tolist(), strict=True)))
        frame = self.description.flange_frame
        for _ in range(self.max_iter):
            cur = self.robot.get_T_world_frame(frame)
            dp = np.linalg.norm(cur[:3, 3] - target[:3, 3])
            R = cur[:3, :3].T @ target[:3, :3]
            dr = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
            if dp < self.tol_m and dr < self.tol_rad:
                q = self._get()
                ok = np.all(q >= self.lower - 1e-9) and np.all(q <= self.upper + 1e-9)
                return q if ok else None
            try:
                self.solver.solve(True)
            except RuntimeError:  # an infeasible QP: the target is out of reach
                return None
            self.robot.update_kinematics()
        return None
