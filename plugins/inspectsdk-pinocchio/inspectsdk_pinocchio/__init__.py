"""Pinocchio kinematics for inspectsdk: ``load_robot("ur3e", kinematics="pinocchio")``.

Forward kinematics on a Pinocchio model reduced to the description's chain; inverse kinematics
by damped least squares on SE(3) (the log-map error and its Jacobian), with the joint limits
enforced at every iteration and a converged solution checked against them.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

__all__ = ["PinocchioKinematics"]


class PinocchioKinematics:
    """:class:`inspectsdk.robot.Kinematics` on Pinocchio."""

    def __init__(
        self,
        description,
        tol_m: float = 5e-7,
        tol_rad: float = 5e-7,
        max_iter: int = 50,
        damping: float = 1e-8,
        max_step_rad: float = 0.3,
    ):
        import pinocchio as pin

        self._pin = pin
        self.description = description
        self.joint_names = tuple(description.joint_names)
        full = pin.buildModelFromUrdf(str(description.urdf_path))
        keep = set(self.joint_names)
        lock = [full.getJointId(n) for n in full.names[1:] if n not in keep]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        if model.nq != len(self.joint_names) or model.nv != model.nq:
            raise ValueError(
                f"{description.name}: Pinocchio model has nq={model.nq}, "
                f"nv={model.nv} for joints {self.joint_names}"
            )
        self.model, self.data = model, model.createData()
        self._idx = np.array([model.joints[model.getJointId(n)].idx_q for n in self.joint_names])
        self._same_order = bool(np.array_equal(self._idx, np.arange(model.nq)))
        self._fid = model.getFrameId(description.flange_frame)
        self._bid = model.getFrameId(description.base_frame)
        self.lower, self.upper = np.asarray(description.lower), np.asarray(description.upper)
        self.tol_m, self.tol_rad, self.max_iter, self.damping = tol_m, tol_rad, max_iter, damping
        self.max_step_rad = max_step_rad
        self._damp = damping * np.eye(6)
        self._lo, self._hi = self._to_model(self.lower), self._to_model(self.upper)
        q0 = pin.neutral(model)
        pin.framesForwardKinematics(model, self.data, q0)
        self._oMb_inv = self.data.oMf[self._bid].inverse()
        self._oMb = self.data.oMf[self._bid].copy()

    def _to_model(self, q: np.ndarray) -> np.ndarray:
        if self._same_order:
            return np.array(q, dtype=float)
        out = np.empty(self.model.nq)
        out[self._idx] = q
        return out

    def forward(self, q: np.ndarray) -> np.ndarray:
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, self._to_model(np.asarray(q, float)))
        return (self._oMb_inv * self.data.oMf[self._fid]).homogeneous

    def inverse(self, T_base_flange: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
        pin, model, data = self._pin, self.model, self.data
        T = np.asarray(T_base_flange, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"T_base_flange must be a finite (4, 4) transform, got {T!r}")
        target = self._oMb * pin.SE3(T[:3, :3], T[:3, 3])
        lo, hi, fid = self._lo, self._hi, self._fid
        q = np.minimum(np.maximum(self._to_model(q_seed), lo), hi)
        tol_m2, tol_r2 = self.tol_m**2, self.tol_rad**2
        # the per-call cost of numpy's linalg dominates at this size: LAPACK's Cholesky
        # solve on the damped normal matrix directly, and squared norms by dot products
        for _ in range(self.max_iter):
            pin.framesForwardKinematics(model, data, q)
            iMd = data.oMf[fid].actInv(target)
            err = pin.log6(iMd).vector
            ep, er = err[:3], err[3:]
            if ep @ ep < tol_m2 and er @ er < tol_r2:
                # within the limits: every iterate is clipped to them
                return q if self._same_order else q[self._idx]
            J = pin.Jlog6(iMd.inverse()) @ pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            _, x, info = _dposv(J @ J.T + self._damp, err)
            if info != 0:  # not positive definite: fall back to a least-squares step
                x = np.linalg.lstsq(J @ J.T, err, rcond=None)[0]
            v = J.T @ x
            step = np.abs(v).max()
            if step > self.max_step_rad:  # long moves: small steps stay on one IK branch
                v *= self.max_step_rad / step
            q = np.minimum(np.maximum(pin.integrate(model, q, v), lo), hi)
        return None
