"""The task's rules: a profile's D, α and across-line tilt β, the reward, the dynamic
clipping, the pitch and roll rotations (docs/method.md §5)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._array import NUMPY, ArrayOps
from .._jit import compiled
from ..sensor import SensorSpec
from ..simulate._kernels import row_medians
from .config import EnvConfig


def profile_d_alpha(
    depth: np.ndarray, normals: np.ndarray, valid: np.ndarray, R: np.ndarray, statistic: str
) -> tuple[np.ndarray, np.ndarray]:
    """(D, α) of m profiles of k rays: D the mean or the median (``statistic``,
    :attr:`EnvConfig.depth_statistic`) of the valid points' depths, α the angle of their
    mean normal in the pitch plane. depth (m, k), normals (m, k, 3) in the part frame, valid
    (m, k), R (m, 3, 3) the sensor's orientation in the part frame. NaN where a profile has
    no valid point."""
    cnt = valid.sum(axis=1)
    seen = cnt > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        n_s = _mean_normal_sensor(normals, valid, R)
        alpha = np.where(seen, np.arctan2(n_s[:, 1], -n_s[:, 2]), np.nan)
        if statistic == "mean":
            return np.where(seen, np.where(valid, depth, 0.0).sum(axis=1) / cnt, np.nan), alpha
    return compiled(row_medians)(depth, valid), alpha


def _mean_normal_sensor(normals: np.ndarray, valid: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(m, 3) the sum of each profile's valid normals, in the sensor frame."""
    nrm = np.where(valid[..., None], normals, 0.0).sum(axis=1)
    return np.einsum("bji,bj->bi", R, nrm)


def profile_tilt(normals: np.ndarray, valid: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(m,) β: the angle of each profile's mean normal in the sensor's x_s–z_s plane, the
    surface's tilt across the laser line (rolling by +Δφ about y_s changes β by +Δφ); NaN
    where a profile has no valid point. Arguments as :func:`profile_d_alpha`'s."""
    n_s = _mean_normal_sensor(normals, valid, R)
    return np.where(valid.any(axis=1), np.arctan2(n_s[:, 0], -n_s[:, 2]), np.nan)


def reward_roll(beta: np.ndarray, seen: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """R_φ = −abs(β) / α_max, -1 beyond α_max or where no point was seen: the roll's term of
    the reward under :attr:`EnvConfig.roll`, in [-1, 0]."""
    b = np.abs(beta)
    return np.where(seen & (b <= cfg.alpha_max_rad), -b / cfg.alpha_max_rad, -1.0)


def reward_terms(
    D: np.ndarray,
    alpha: np.ndarray,
    ds: np.ndarray,
    seen: np.ndarray,
    sensor: SensorSpec,
    cfg: EnvConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R_d, R_θ, R_Δs of docs/method.md §5, each in [-1, 0]; -1 where no point was seen."""
    half = sensor.measuring_range_m / 2
    ed = (D - sensor.working_distance_m) / half
    r_d = np.where(seen & (np.abs(ed) <= 1), -(ed**2), -1.0)
    a = np.abs(alpha)
    r_t = np.where(seen & (a <= cfg.alpha_max_rad), -a / cfg.alpha_max_rad, -1.0)
    opt = sensor.profile_spacing_m
    in_band = (ds >= 0) & (ds <= 2 * opt)
    r_s = np.where(seen & in_band, -(((ds - opt) / opt) ** 2), -1.0)
    return r_d, r_t, r_s


def clip_action(
    action: np.ndarray,
    D: np.ndarray,
    alpha: np.ndarray,
    seen: np.ndarray,
    W_d: float,
    beta: np.ndarray | None = None,
) -> np.ndarray:
    """Dynamic clipping (docs/method.md §5) of (n, 3) actions in [-1, 1], or of (n, 4) with
    the roll (then ``beta``, the profiles' across-line tilt, is needed).

    Too far (D > W_d): Δz (along +z_s, towards the part) may only approach, Δz >= 0; too
    close: Δz <= 0. Pitching by +Δθ changes α by -Δθ, so α > 0 allows only Δθ >= 0 and
    α < 0 only Δθ <= 0. Rolling by +Δφ changes β by +Δφ, so β > 0 allows only Δφ <= 0 and
    β < 0 only Δφ >= 0 (:func:`clip_roll`). Nothing is clipped on a profile without points.
    """
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0).copy()
    far, near = seen & (D > W_d), seen & (D < W_d)
    a[far, 1] = np.maximum(a[far, 1], 0.0)
    a[near, 1] = np.minimum(a[near, 1], 0.0)
    a[seen, 2] = clip_pitch(a[seen, 2], alpha[seen])
    if a.shape[1] == 4:
        if beta is None:
            raise ValueError("clip_action: a roll action needs the profiles' tilt beta")
        a[seen, 3] = clip_roll(a[seen, 3], beta[seen])
    return a


def clip_pitch(pitch: Any, alpha: Any, xp: ArrayOps = NUMPY) -> Any:
    """The pitch part of :func:`clip_action`: α > 0 allows only Δθ >= 0, α < 0 only
    Δθ <= 0 (α in any units: only its sign counts); arrays of ``xp``'s library."""
    pitch = xp.where(alpha > 0, xp.maximum(pitch, 0.0), pitch)
    return xp.where(alpha < 0, xp.minimum(pitch, 0.0), pitch)


def clip_roll(roll: Any, beta: Any, xp: ArrayOps = NUMPY) -> Any:
    """The roll part of :func:`clip_action`: β > 0 allows only Δφ <= 0, β < 0 only
    Δφ >= 0; arrays of ``xp``'s library."""
    roll = xp.where(beta > 0, xp.minimum(roll, 0.0), roll)
    return xp.where(beta < 0, xp.maximum(roll, 0.0), roll)


def roll_about_line(phi: np.ndarray, W_d: float) -> np.ndarray:
    """(n, 4, 4) T_sensor_rolled: the roll by ``phi`` (n,) [rad] about the axis along y_s
    through the laser line's centre (0, 0, W_d), so that the line's centre stays on the
    part while the line turns across it."""
    c, s = np.cos(phi), np.sin(phi)
    T = np.zeros((len(c), 4, 4))
    T[:, 0, 0], T[:, 0, 2], T[:, 2, 0], T[:, 2, 2] = c, s, -s, c
    T[:, 1, 1] = T[:, 3, 3] = 1.0
    # p' = Ry (p - c) + c with c = (0, 0, W_d)
    T[:, 0, 3] = -s * W_d
    T[:, 2, 3] = W_d * (1.0 - c)
    return T


def rot_x(theta: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about x by angles ``theta`` (n,) [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((len(c), 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = c, -s, s, c
    return R
