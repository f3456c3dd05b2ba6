"""Many scans advancing together along their passes: the closed loop's simulator side."""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import PassError
from ..part import Part
from ..passes import END_LANES, Pass, strip_heights
from ..sensor import SensorSpec
from ..simulate import get_raycaster
from ..simulate.profiles import RowCasters, _simulate, first_hit_by_row
from .config import PREVIEW_RAYS, EnvConfig, observation_mask
from .rules import (
    clip_action,
    profile_d_alpha,
    profile_tilt,
    reward_roll,
    reward_terms,
    roll_about_line,
    rot_x,
)

#: How far a strip pass's sensor must move, in its pass's vertical plane, to count as
#: headway [m] (:meth:`BatchScan._stalled`): a policy held at a limit moves it a fraction of
#: a millimetre; one working slowly down a pocket's wall, 3 mm in 100 profiles.
STALL_M = 1e-3

#: A scan's state, one row per pass: what :meth:`BatchScan.stack` joins and
#: :meth:`BatchScan.put` replaces.
PER_SCAN = (
    "d", "up", "R0", "origin", "u0", "u_end", "u", "h0", "h", "theta", "phi", "beta",
    "pitch_cap", "own_cap", "length", "prev_c", "blind", "sighted", "_strip", "_gap_steps",
    "_anchor", "_anchor_step", "near", "steps", "max_steps", "D", "alpha", "ds", "seen",
    "centroid", "alpha_ahead", "D_ahead",
)  # fmt: skip


@dataclass
class BatchScan:
    """n scans advancing together along their passes, one profile per step each.

    The sensor of scan i sits at ``start_i + u_i d_i + h_i up_i`` with orientation
    ``R_pass_i Rx(θ_i)``: (u, h) in the pass's vertical plane, θ the pitch about x_s. Under
    :attr:`EnvConfig.roll` that pose is then rolled by φ_i about the axis along y_s through
    the laser line's centre (:func:`~inspectsdk.scan.roll_about_line`), and the first profile
    of each pass is taken at the roll that levels the line on the surface the nominal pose
    sees (the robot turns the sensor before the pass starts).
    """

    part: Part
    passes: Sequence[Pass]
    sensor: SensorSpec
    config: EnvConfig = field(default_factory=EnvConfig)
    backend: str = "embree"
    seed: int = 0
    #: Profiles in a row without a point a scan may take before its first point (a pass
    #: that starts where the camera cannot see the line yet), and a pass laid over a patch
    #: (ends "strip") over a gap along it too; None: ``max_blind_steps``.
    first_sight_steps: int | None = None
    #: The floor (the table the part stands on) as a part-frame height [m]: the pitch and
    #: roll are held back so that the housing (:attr:`SensorSpec.housing_box`) stays
    #: ``floor_margin_m`` above it (:meth:`hold_back`); None: no floor.
    floor_z_m: float | None = None
    floor_margin_m: float = 0.0
    #: The part's housing check (an :class:`inspectsdk._coal.HousingCheck`): the pitch and
    #: roll are held back so that the housing keeps ``housing_margin_m`` from the part
    #: (:meth:`hold_back`); None: the part is not watched.
    housing_check: Any = None
    housing_margin_m: float = 0.0
    #: Where turning the pitch and roll back does not clear the housing, the sensor backs
    #: away along the pass's approach by the least lift up to this [m] that does
    #: (:meth:`hold_back`); 0: it does not.
    lift_m: float = 0.0

    def __post_init__(self) -> None:
        self.obs_sensor = replace(self.sensor, n_points=self.config.obs_points)
        self._caster = get_raycaster(self.part, self.backend)
        n = len(self.passes)
        self.n = n
        self.d = np.stack([p.direction for p in self.passes])
        self.up = np.stack([-p.approach_unit for p in self.passes])
        self.R0 = np.stack([p.R_part_sensor for p in self.passes])
        self.origin = np.stack([np.asarray(p.start) for p in self.passes])
        self.u0 = np.zeros(n)
        self.u_end = np.zeros(n)
        h_start = np.zeros(n)
        surface = np.zeros(n)  # the surface's length under a strip pass
        for i, p in enumerate(self.passes):
            lanes = 1 if p.ends == "centre" else END_LANES
            s, h = strip_heights(self.part, p, self.sensor, lanes=lanes)
            ok = np.isfinite(h).any(axis=1)
            if not ok.any():
                raise PassError(i, f"from {p.start} to {p.end} does not cross the part")
            k = min(np.searchsorted(s, s[ok][0] + self.config.start_inset_m), len(s) - 1)
            k = k if ok[k] else int(np.flatnonzero(ok)[0])
            self.u0[i], self.u_end[i] = s[k], s[ok][-1]
            if p.ends == "strip":  # its step cap from the length of the surface under it
                on = (s >= s[k]) & (s <= s[ok][-1])
                hm = np.nanmedian(np.where(ok[:, None], h, 0.0)[on], axis=1)
                rise = np.where(ok[on][1:] & ok[on][:-1], np.abs(np.diff(hm)), 0.0)
                surface[i] = float(np.hypot(np.diff(s[on]), rise).sum())
            # the centre's height; where the centre misses the part, the lanes' median
            mid = h[k, lanes // 2]
            h_start[i] = mid if np.isfinite(mid) else float(np.nanmedian(h[k]))
            if p.surface_m is not None:  # the surface the pass is for, not the one it meets
                f = (self.u0[i] - s[0]) / max(float(s[-1] - s[0]), 1e-12)
                h_start[i] = (1.0 - f) * p.surface_m[0] + f * p.surface_m[1]
            # measure heights from the start's ground level along up
            self.origin[i] = self.origin[i] - self.up[i] * (self.origin[i] @ self.up[i])
        self.u = self.u0.copy()
        self.h0 = h_start + self.sensor.working_distance_m
        self.h = self.h0.copy()
        self.theta = np.zeros(n)
        #: each scan's pitch limit at its pass's start and end: the config's, or its pass's
        #: where less (:attr:`~inspectsdk.passes.Pass.pitch_limit_deg`), and its length
        lim = self.config.pitch_limit_rad
        self.pitch_cap = np.array(
            [
                np.minimum(lim, np.radians(p.pitch_limit_deg))
                if p.pitch_limit_deg is not None
                else (lim, lim)
                for p in self.passes
            ],
            dtype=np.float64,
        ).reshape(n, 2)
        #: scans whose pass has a pitch limit of its own, below the config's
        self.own_cap: np.ndarray = np.asarray((self.pitch_cap < lim).any(axis=1))
        self.length = np.array([p.length_m for p in self.passes])
        self.phi = np.zeros(n)
        self.beta = np.zeros(n)
        self.prev_c = np.full(n, np.nan)
        self.blind = np.zeros(n, dtype=np.int64)
        #: the scan has seen a point
        self.sighted = np.zeros(n, dtype=bool)
        self._first_sight = (
            self.config.max_blind_steps
            if self.first_sight_steps is None
            else self.first_sight_steps
        )
        #: the passes laid over a patch (ends "strip", ``plan_coverage``'s)
        self._strip = strip = np.array([p.ends == "strip" for p in self.passes], dtype=bool)
        #: blind profiles in a row a scan may take once it has seen the part
        self._gap_steps = np.where(strip, self._first_sight, self.config.max_blind_steps)
        #: a strip pass whose sensor has not moved STALL_M in this many profiles (half a
        #: line width's) stops: complete where the sensor is past the pass's end (as at its
        #: step cap), else stalled
        half_line = math.ceil(0.5 * self.sensor.line_width_m / self.sensor.profile_spacing_m)
        self._stall_steps = max(half_line, self.config.max_blind_steps)
        self._anchor = np.stack([self.u0, self.h0], axis=1)
        self._anchor_step = np.zeros(n, dtype=np.int64)
        #: the last profile saw no point, and some of its rays met the part nearer than
        #: the measuring range
        self.near = np.zeros(n, dtype=bool)
        self.steps = np.zeros(n, dtype=np.int64)
        self.max_steps = (
            np.ceil(
                self.config.max_steps_factor
                * np.maximum(self.u_end - self.u0, surface)
                / self.sensor.profile_spacing_m
            ).astype(np.int64)
            + 10
        )
        self._calls = 0
        #: a stack's rows (:meth:`stack`): each one's caster, noise seed and calls so far
        self._rows: list | None = None
        self._row_seed = np.zeros(0, dtype=np.int64)
        self._row_calls = np.zeros(0, dtype=np.int64)
        self.D = np.full(n, np.nan)
        self.alpha = np.zeros(n)
        self.ds = np.zeros(n)
        self.seen = np.zeros(n, dtype=bool)
        self.centroid = np.full(n, np.nan)
        self.alpha_ahead = np.zeros(n)
        self.D_ahead = np.full(n, np.nan)
        self._preview_rays = replace(self.sensor, n_points=PREVIEW_RAYS).ray_directions_sensor

    # -- many parts -------------------------------------------------------------------------
    @classmethod
    def stack(cls, scans: Sequence[BatchScan]) -> BatchScan:
        """One batch of one-pass scans of their own parts (the training envs, one scan
        each): row i steps as ``scans[i]`` would alone, to the bit — its rays cast on its
        own part, its noise drawn from its own seed and count of profiles. The scans share
        their sensor and config, and watch no floor nor housing."""
        if not scans:
            raise ValueError("BatchScan.stack: no scans")
        first = scans[0]
        for k, sc in enumerate(scans):
            if sc.n != 1:
                raise ValueError(
                    f"BatchScan.stack: scan {k} has {sc.n} passes; stack one-pass scans"
                )
            if (sc.sensor, sc.config) != (first.sensor, first.config):
                raise ValueError(f"BatchScan.stack: scan {k}'s sensor or config is not scan 0's")
            if sc.floor_z_m is not None or sc.housing_check is not None:
                raise ValueError(f"BatchScan.stack: scan {k} watches a floor or housing")
        out = copy.copy(first)
        out.passes = [sc.passes[0] for sc in scans]
        out.n = len(scans)
        for name in PER_SCAN:
            setattr(out, name, np.concatenate([getattr(sc, name) for sc in scans]))
        out._rows = [sc._caster for sc in scans]
        out._row_seed = np.array([sc.seed for sc in scans], dtype=np.int64)
        out._row_calls = np.array([sc._calls for sc in scans], dtype=np.int64)
        return out

    def put(self, i: int, scan: BatchScan) -> None:
        """Row ``i`` of a stack (:meth:`stack`) becomes the one-pass ``scan``, as it is."""
        if self._rows is None or scan.n != 1:
            raise ValueError("BatchScan.put: put a one-pass scan into a stack")
        for name in PER_SCAN:
            getattr(self, name)[i] = getattr(scan, name)[0]
        self.passes = [*self.passes[:i], scan.passes[0], *self.passes[i + 1 :]]
        self._rows[i] = scan._caster
        self._row_seed[i], self._row_calls[i] = scan.seed, scan._calls

    def _cast(self, idx: np.ndarray):
        """The caster, noise seed and stream of the next profile of scans ``idx``."""
        if self._rows is None:
            self._calls += 1
            return self._caster, self.seed, self._calls - 1
        calls = self._row_calls[idx].copy()
        self._row_calls[idx] += 1
        return RowCasters([self._rows[i] for i in idx]), self._row_seed[idx], calls

    # -- geometry ---------------------------------------------------------------------------
    def poses(self, idx: np.ndarray | None = None) -> np.ndarray:
        """(k, 4, 4) T_part_sensor of scans ``idx`` (all by default)."""
        idx = np.arange(self.n) if idx is None else idx
        T = np.zeros((len(idx), 4, 4))
        T[:, :3, :3] = self.R0[idx] @ rot_x(self.theta[idx])
        T[:, :3, 3] = (
            self.origin[idx] + self.u[idx, None] * self.d[idx] + self.h[idx, None] * self.up[idx]
        )
        T[:, 3, 3] = 1
        if self.config.roll:
            T = T @ roll_about_line(self.phi[idx], self.sensor.working_distance_m)
        return T

    def housing_low(self, idx: np.ndarray | None = None) -> np.ndarray:
        """(k,) the part-frame height of the housing's lowest corner for scans ``idx``."""
        return housing_low_z(self.sensor, self.poses(idx))

    def housing_clear(self, idx: np.ndarray) -> np.ndarray:
        """(k,) for scans ``idx``: the housing keeps ``floor_margin_m`` above the floor and
        ``housing_margin_m`` from the part (where they are watched)."""
        T = self.poses(idx)
        ok = np.ones(len(idx), dtype=bool)
        if self.floor_z_m is not None:
            ok &= housing_low_z(self.sensor, T) >= self.floor_z_m + self.floor_margin_m
        if self.housing_check is not None:
            todo = np.flatnonzero(ok)
            ok[todo] = self.housing_check.clear(T[todo], self.housing_margin_m)
        return ok

    def hold_back(self, idx: np.ndarray) -> None:
        """Where the housing of a scan in ``idx`` would come closer to the floor than
        ``floor_margin_m`` or to the part than ``housing_margin_m``
        (:meth:`housing_clear`), scale its pitch and roll towards the pass's nominal
        orientation (by bisection, to 1/256) until it clears: turned about the sensor's
        origin, or where the nominal orientation does not clear there, moved back along
        the pass's nominal axis as it turns so that the point at the working distance on
        its optical axis keeps its depth (a housing turned down towards the table rises).
        Where neither clears, the sensor with its own orientation backs away along the
        pass's approach (up) by the least lift, to :attr:`lift_m`/64, that clears, up to
        :attr:`lift_m`: over a cup's floor, the housing that has no room at the working
        distance stands off farther, within the depth of field. A scan whose housing clears
        at none of these keeps its own orientation, or where the floor is watched, the one
        of the three whose housing lies highest."""
        if (self.floor_z_m is None and self.housing_check is None) or len(idx) == 0:
            return
        bad = idx[~self.housing_clear(idx)]
        if bad.size == 0:
            return
        own = self.theta[bad].copy(), self.phi[bad].copy(), self.h[bad].copy()
        for pivot in ("origin", "depth"):
            self._turn(bad, own, 0.0, pivot)
            can = self.housing_clear(bad)
            if can.any():
                self._bisect(bad[can], tuple(v[can] for v in own), pivot)
            self._turn(bad[~can], tuple(v[~can] for v in own), 1.0, "origin")
            bad, own = bad[~can], tuple(v[~can] for v in own)
            if bad.size == 0:
                return
        if self.lift_m > 0.0:
            bad, own = self._lift(bad, own)
            if bad.size == 0:
                return
        if self.floor_z_m is None:
            return
        # none clears: the highest housing of the own orientation and the two nominal ones
        low = [self.housing_low(bad)]
        for pivot in ("origin", "depth"):
            self._turn(bad, own, 0.0, pivot)
            low.append(self.housing_low(bad))
        best = np.argmax(np.stack(low), axis=0)
        for k, pivot in enumerate(("origin", "origin", "depth")):
            pick = best == k
            self._turn(bad[pick], tuple(v[pick] for v in own), 1.0 if k == 0 else 0.0, pivot)

    def _lift(self, idx: np.ndarray, own: tuple) -> tuple[np.ndarray, tuple]:
        """Back scans ``idx`` (at their own orientation ``own``) away along up by the least
        lift, to :attr:`lift_m`/64, that clears the housing; those it does not clear at
        :attr:`lift_m` keep their height. Returns those, and their ``own``."""
        h = own[2]
        self.h[idx] = h + self.lift_m
        can = self.housing_clear(idx)
        self.h[idx[~can]] = h[~can]
        ids, h_can = idx[can], h[can]
        lo, hi = np.zeros(ids.size), np.full(ids.size, self.lift_m)
        for _ in range(6):
            mid = 0.5 * (lo + hi)
            self.h[ids] = h_can + mid
            ok = self.housing_clear(ids)
            lo, hi = np.where(ok, lo, mid), np.where(ok, mid, hi)
        self.h[ids] = h_can + hi
        return idx[~can], tuple(v[~can] for v in own)

    def _turn(self, idx: np.ndarray, own: tuple, scale, pivot: str) -> None:
        """Set scans ``idx``' pitch and roll to ``scale`` × those of ``own`` (θ, φ, h),
        turned about the sensor's origin, or with h moved to keep the depth along the
        pass's axis of the point at the working distance (``pivot="depth"``); u stays."""
        theta, phi, h = own
        self.theta[idx], self.phi[idx] = scale * theta, scale * phi
        self.h[idx] = h
        if pivot == "depth":
            # the point at W_d: o + W_d z_s, z_s = -sin θ d - cos θ up (the roll turns about it)
            W_d = self.sensor.working_distance_m
            self.h[idx] = h + W_d * (np.cos(self.theta[idx]) - np.cos(theta))

    def _bisect(self, idx: np.ndarray, own: tuple, pivot: str) -> None:
        """The largest scale of ``own``'s orientation, to 1/256, at which each scan in ``idx``
        clears (it does at 0)."""
        lo, hi = np.zeros(idx.size), np.ones(idx.size)
        for _ in range(8):
            mid = 0.5 * (lo + hi)
            self._turn(idx, own, mid, pivot)
            ok = self.housing_clear(idx)
            lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
        self._turn(idx, own, lo, pivot)

    def sense(self, idx: np.ndarray) -> None:
        """Simulate the current profile of scans ``idx`` and update D, α, Δs, centroid."""
        T = self.poses(idx)
        self.last_poses = T  # the poses of the profiles just simulated, for idx
        # rigid by construction: skip the pose checks and the per-call caster lookup
        caster, seed, stream = self._cast(idx)
        prof = _simulate(caster, T, self.obs_sensor, self.config.noise, seed, 1, stream)
        v = prof.valid
        cnt = v.sum(axis=1)
        seen = cnt > 0
        D, alpha = profile_d_alpha(
            prof.depth, prof.normals, v, T[:, :3, :3], self.config.depth_statistic
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            pts = np.where(v[..., None], prof.points, 0.0).sum(axis=1) / cnt[:, None]
        c = np.einsum("bi,bi->b", pts - self.origin[idx], self.d[idx])
        self.seen[idx] = seen
        if self.config.roll:
            beta = profile_tilt(prof.normals, v, T[:, :3, :3])
            self.beta[idx] = np.where(seen, beta, 0.0)
        self.D[idx] = np.where(seen, D, np.nan)
        self.alpha[idx] = np.where(seen, alpha, 0.0)
        prev = self.prev_c[idx]
        self.ds[idx] = np.where(seen & np.isfinite(prev), c - prev, np.where(seen, 0.0, 0.0))
        first = seen & ~np.isfinite(prev)
        self.ds[idx[first]] = self.sensor.profile_spacing_m  # the first profile: no spacing yet
        self.centroid[idx] = np.where(seen, c, self.centroid[idx])
        self.prev_c[idx] = np.where(seen, c, prev)
        self.blind[idx] = np.where(seen, 0, self.blind[idx] + 1)
        self.sighted[idx] |= seen
        with np.errstate(invalid="ignore"):
            close = (prof.depth < self.sensor.depth_min_m).any(axis=1)
        self.near[idx] = ~seen & close
        if self.config.preview_m > 0:
            self._preview(idx, T, caster)

    def _preview(self, idx: np.ndarray, T: np.ndarray, caster) -> None:
        """α and D ``preview_m`` ahead along each pass (EnvConfig.preview_m): D and α
        (D by EnvConfig.depth_statistic) of the first hits, inside the measuring range, of
        :data:`PREVIEW_RAYS` rays of the laser fan cast from the mesh at the present height
        and pitch (geometry only: no noise, no camera test); the present α and D where
        none hits."""
        s = self.sensor
        R, o = T[:, :3, :3], T[:, :3, 3] + self.config.preview_m * self.d[idx]
        ds = self._preview_rays
        m, k = len(idx), len(ds)
        o, d = np.repeat(o, k, axis=0), (ds @ R.transpose(0, 2, 1)).reshape(-1, 3)
        t, _, normal = first_hit_by_row(caster, o, d, k)
        depth = (t.reshape(m, k) * ds[:, 2]).reshape(-1)
        with np.errstate(invalid="ignore"):
            v = (np.isfinite(t) & (depth >= s.depth_min_m) & (depth <= s.depth_max_m)).reshape(m, k)
        seen = v.any(axis=1)
        D, alpha = profile_d_alpha(
            depth.reshape(m, k), normal.reshape(m, k, 3), v, R, self.config.depth_statistic
        )
        self.alpha_ahead[idx] = np.where(seen, alpha, self.alpha[idx])
        self.D_ahead[idx] = np.where(seen, D, self.D[idx])

    def observation(self, idx: np.ndarray | None = None) -> np.ndarray:
        """(k, obs_dim) float32 normalised state (docs/method.md §5; the preview after it) of
        scans ``idx``."""
        idx = np.arange(self.n) if idx is None else idx
        s, cfg = self.sensor, self.config
        D = np.where(self.seen[idx], self.D[idx], s.depth_max_m)
        half = s.measuring_range_m / 2
        extra = []
        if cfg.preview_m > 0:
            D2 = np.where(np.isfinite(self.D_ahead[idx]), self.D_ahead[idx], s.depth_max_m)
            extra = [self.alpha_ahead[idx] / cfg.alpha_norm_rad, (D2 - s.working_distance_m) / half]
        if cfg.roll:
            extra += [self.phi[idx] / cfg.roll_limit_rad, self.beta[idx] / cfg.alpha_norm_rad]
        obs = np.stack(
            [
                (self.u[idx] - self.u0[idx]) / cfg.workspace_u_m * 2 - 1,
                np.zeros(len(idx)),
                (self.h[idx] - self.h0[idx]) / cfg.workspace_h_m,
                self.theta[idx] / cfg.pitch_limit_rad,
                (D - s.working_distance_m) / (s.measuring_range_m / 2),
                self.alpha[idx] / cfg.alpha_norm_rad,
                self.ds[idx] / (2 * s.profile_spacing_m),
                *extra,
            ],
            axis=1,
        )
        if not cfg.observe_position:
            obs *= observation_mask(cfg)
        return np.clip(obs, -1.0, 1.0).astype(np.float32)

    def reset(self) -> np.ndarray:
        idx = np.arange(self.n)
        self.sense(idx)
        if self.config.roll:  # level the line on the first profile's surface
            lim = self.config.roll_limit_rad
            self.phi = np.clip(-self.beta, -lim, lim)
            self.hold_back(idx)
            self.prev_c[:] = np.nan
            self.blind[:] = 0
            self.sense(idx)
        else:  # the nominal first pose, backed away where the housing has no room there
            h = self.h.copy()
            self.hold_back(idx)
            moved = np.flatnonzero(self.h != h)
            if moved.size:
                self.prev_c[moved] = np.nan
                self.blind[moved] = 0
                self.sense(moved)
        return self.observation()

    def _stalled(self, idx: np.ndarray) -> np.ndarray:
        """Scans ``idx`` whose sensor has stayed within :data:`STALL_M` of where it was
        :attr:`_stall_steps` profiles ago (a policy pushing against a limit: the pitch's,
        the housing's); the rest take their pose as the new mark where they have left it."""
        here = np.stack([self.u[idx], self.h[idx]], axis=1)
        moved = np.hypot(*(here - self._anchor[idx]).T) > STALL_M
        self._anchor[idx[moved]] = here[moved]
        self._anchor_step[idx[moved]] = self.steps[idx[moved]]
        waited = self.steps[idx] - self._anchor_step[idx]
        return self._strip[idx] & (waited >= self._stall_steps)

    def pitch_cap_at(self, idx: np.ndarray) -> np.ndarray:
        """(k,) the pitch limit [rad] of scans ``idx`` at the sensor's place along its pass:
        its pass's (start, end) limits, linear between (the task's limit by default)."""
        f = np.clip(self.u[idx] / self.length[idx], 0.0, 1.0)
        return self.pitch_cap[idx, 0] + f * (self.pitch_cap[idx, 1] - self.pitch_cap[idx, 0])

    def _held_advance(self, idx: np.ndarray, dy: np.ndarray, pitch: np.ndarray) -> np.ndarray:
        """The step's Δy [m] (``dy``, (k,)) of scans ``idx``, at least the spacing law's
        ``2 Δs_opt - Δs`` (within the step limit) where a pass's own pitch limit, below the
        task's, holds back the ``pitch`` a step would take: a learned policy, trained
        without such limits, slows down there."""
        if not self.own_cap[idx].any():  # training's scans, and every pass without limits
            return dy
        cap = self.pitch_cap_at(idx)
        held = (cap < self.config.pitch_limit_rad) & (np.abs(pitch) > cap) & self.seen[idx]
        if not held.any():
            return dy
        opt = self.sensor.profile_spacing_m
        want = np.clip(2 * opt - self.ds[idx], 0.0, self.config.step_limits[0])
        return np.where(held, np.maximum(dy, want), dy)

    def step(self, action: np.ndarray, idx: np.ndarray | None = None):
        """Apply (k, 3) actions in [-1, 1] to scans ``idx``, (k, 4) under
        :attr:`EnvConfig.roll`; returns obs, reward, terminated, truncated and info arrays
        (reward terms, clipped action, success)."""
        idx = np.arange(self.n) if idx is None else idx
        cfg = self.config
        if not np.isfinite(action).all():
            raise ValueError("action holds NaN or inf")
        want = (len(idx), 4 if cfg.roll else 3)
        if np.shape(action) != want:
            raise ValueError(f"actions of shape {np.shape(action)}; expected {want}")
        a = clip_action(
            action,
            self.D[idx],
            self.alpha[idx],
            self.seen[idx],
            self.sensor.working_distance_m,
            self.beta[idx] if cfg.roll else None,
        )
        lim = np.asarray(cfg.step_limits)
        dy, dz, dth = (a[:, :3] * lim).T
        th = self.theta[idx]
        dy = self._held_advance(idx, dy, th + dth)
        if cfg.roll:
            self.phi[idx] = np.clip(
                self.phi[idx] + a[:, 3] * cfg.roll_step_rad, -cfg.roll_limit_rad, cfg.roll_limit_rad
            )
        # y_s = cos θ d - sin θ up ; z_s = -sin θ d - cos θ up   (in the pass's (d, up) plane)
        self.u[idx] += dy * np.cos(th) - dz * np.sin(th)
        self.h[idx] += -dy * np.sin(th) - dz * np.cos(th)
        lim_t = self.pitch_cap_at(idx)
        self.theta[idx] = np.clip(th + dth, -lim_t, lim_t)
        self.hold_back(idx)
        self.steps[idx] += 1
        self.sense(idx)
        r_d, r_t, r_s = reward_terms(
            self.D[idx], self.alpha[idx], self.ds[idx], self.seen[idx], self.sensor, self.config
        )
        w = self.config.reward_weights
        reward = w[0] * r_d + w[1] * r_t + w[2] * r_s
        r_phi = np.zeros(len(idx))
        if cfg.roll:
            r_phi = reward_roll(self.beta[idx], self.seen[idx], cfg)
            reward = reward + cfg.roll_weight * r_phi
        out_of_ws = np.abs(self.h[idx] - self.h0[idx]) > self.config.workspace_h_m
        limit = np.where(self.sighted[idx], self._gap_steps[idx], self._first_sight)
        blind = self.blind[idx] >= limit
        success = np.where(self.seen[idx], self.centroid[idx], self.u[idx]) >= self.u_end[idx]
        stalled = self._stalled(idx)
        at_cap = self.steps[idx] >= self.max_steps[idx]
        # a strip pass whose sensor is past the end (its line, pitched, looking back) is
        # done once it stalls or meets its step cap
        ends = stalled | (self._strip[idx] & at_cap)
        success |= ends & (self.u[idx] >= self.u_end[idx])
        stalled &= ~success
        failed = (out_of_ws | blind | stalled) & ~success
        reward = np.where(failed, -self.config.failure_penalty, reward)
        terminated = success | failed
        truncated = ~terminated & at_cap
        info = {
            "r_d": r_d,
            "r_theta": r_t,
            "r_ds": r_s,
            "r_phi": r_phi,
            "action": a,
            "success": success,
            "out_of_workspace": out_of_ws,
            "blind": blind,
            "stalled": stalled,
        }
        return self.observation(idx), reward, terminated, truncated, info


def housing_low_z(sensor: SensorSpec, T: np.ndarray) -> np.ndarray:
    """(k,) the part-frame height of the housing's lowest corner at poses T (k, 4, 4)."""
    return (sensor.housing_corners @ T[:, 2, :3].T).min(axis=0) + T[:, 2, 3]
