"""The controller: a proportional law on the normalised state, the honest non-learned planner
and the base that the learned residual policy corrects.

    controller = preview(sensor)        # the "preview" planner; feedback(sensor): the plain one
    actions = controller(observations)  # (n, k) states -> (n, 3) actions in [-1, 1]

Per step, in the task's units: Δz = g_d·(D − W_d), Δθ = g_alpha·α, Δy = Δs_opt + g_s·(Δs_opt −
Δs), and under :attr:`~inspectsdk.scan.EnvConfig.roll` Δφ = -g_roll·β (a fourth action), each
scaled to action units and clipped to [-1, 1]. Two refinements need the surface
preview (:attr:`~inspectsdk.scan.EnvConfig.preview_m`): the **lever pitch** (``lever``),
which models what a pitch step does to the next profile (:func:`lever_pitch`), and the **held
advance** (``hold``), which makes up for the laser line's shift by each pitch step
(:func:`hold_advance`). docs/method.md lists both among the deviations from the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._array import NUMPY, ArrayOps
from .scan import EnvConfig, action_dim, clip_pitch, obs_dim, obs_distance, obs_names
from .sensor import SensorSpec

#: Bounds of the lever factor 1 + κ·D in :func:`lever_pitch`.
LEVER_BOUNDS = (0.25, 2.0)
#: :func:`hold_advance`: the least Δy it leaves a step, as a share of the linear law's Δy
#: (so that a pitch step never stalls the sensor), and how often it alternates between
#: the step's advance and its pitch, which depend on each other through the lever pitch.
ADVANCE_FLOOR = 0.2
HOLD_ITERATIONS = 2
#: The look-ahead of the "preview" planner [m].
PREVIEW_M = 0.005
#: The state of the "preview" planner: the CAD surface PREVIEW_M ahead, and D the profile's
#: median depth.
PREVIEW_CONFIG = EnvConfig(preview_m=PREVIEW_M, depth_statistic="median")
#: The lever pitch's feedforward (:func:`lever_pitch`), and the "preview" planner's share of
#: the held advance (:func:`hold_advance`); both chosen on the held-out surfaces.
LEVER = 0.7
PREVIEW_HOLD = 0.3
#: The gain on the across-line tilt under EnvConfig.roll.
ROLL_GAIN = 0.8


@dataclass(frozen=True, eq=False)
class Controller:
    """The proportional controller under ``config``, under the same action limits and
    dynamic clipping as a learned policy; a policy: call it on (n, k) or (k,) states.

    Attributes:
        sensor, config: The sensor and the task settings it runs under.
        g_d, g_alpha, g_s: Gains on D − W_d, α and the spacing error (tuned on the held-out
            procedural surfaces, ``benchmarks/controller_gains.py``).
        lever: The feedforward of :func:`lever_pitch`, which sets the pitch where the state
            has the preview (:data:`LEVER`); None: the linear law's pitch, g_alpha·α.
        hold: Share k in [0, 1] of each pitch step's line shift that the advance makes up
            for (:func:`hold_advance`; 0: off).
        g_roll: Gain on the across-line tilt β under :attr:`~inspectsdk.scan.EnvConfig.roll`
            (Δφ = -g_roll·β; rolling turns the line about its centre, so it does not move the
            line along the pass; ``benchmarks/roll.py`` measures it).
        W, b: (m, k) and (m,): the linear law, action = clip(W @ obs + b, -1, 1); m = 3, or
            4 with the roll.
    """

    sensor: SensorSpec = field(default_factory=SensorSpec)
    config: EnvConfig = field(default_factory=EnvConfig)
    g_d: float = 1.0
    g_alpha: float = 0.5
    g_s: float = 0.5
    lever: float | None = LEVER
    hold: float = 0.0
    g_roll: float = ROLL_GAIN
    W: np.ndarray = field(init=False, repr=False)
    b: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.lever is not None and not math.isfinite(self.lever):
            raise ValueError(f"Controller.lever={self.lever!r}: use None or a finite number")
        if not 0.0 <= self.hold <= 1.0:  # also refuses NaN
            raise ValueError(f"Controller.hold={self.hold!r}: use a share in [0, 1]")
        cfg, sensor = self.config, self.sensor
        lim = np.asarray(cfg.step_limits, dtype=np.float64)
        opt = sensor.profile_spacing_m
        W, b = np.zeros((action_dim(cfg), obs_dim(cfg))), np.zeros(action_dim(cfg))
        W[0, 6] = -self.g_s * 2 * opt / lim[0]  # obs[6] = Δs / (2 Δs_opt)
        b[0] = (1 + self.g_s) * opt / lim[0]
        W[1, 4] = self.g_d * (sensor.measuring_range_m / 2) / lim[1]  # (D − W_d) / (W_r / 2)
        W[2, 5] = self.g_alpha * cfg.alpha_norm_rad / lim[2]  # obs[5] = α / α_norm
        if cfg.roll:  # obs["tilt"] = β / α_norm
            tilt = obs_names(cfg).index("tilt")
            W[3, tilt] = -self.g_roll * cfg.alpha_norm_rad / cfg.roll_step_rad
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "b", b)

    def __str__(self) -> str:
        return "preview" if self.uses_lever and self.hold > 0 else "feedback"

    @property
    def env_config(self) -> EnvConfig:
        """The task settings it runs under (``config``): :func:`~inspectsdk.plan_passes`
        plans in them when given no config, as it does for a policy file."""
        return self.config

    @property
    def uses_lever(self) -> bool:
        """Whether the pitch is :func:`lever_pitch`'s (a ``lever`` under the preview)."""
        return self.lever is not None and self.config.preview_m > 0

    def linear(self, obs: np.ndarray) -> np.ndarray:
        """clip(W @ obs + b, -1, 1): the linear law's actions (n, 3) or (n, 4); obs (n, k)
        or (k,)."""
        return np.clip(np.asarray(obs, np.float64) @ self.W.T + self.b, -1.0, 1.0)

    def pitch(self, obs: Any, linear: Any, advance: Any, xp: ArrayOps = NUMPY) -> Any:
        """(n,) pitch actions for obs (n, k) and a step's Δy ``advance`` (n,) in action
        units: the lever pitch where the controller has one, else the linear law's
        (``linear`` (n, 3), which does not depend on Δy)."""
        if not self.uses_lever or self.lever is None:
            return linear[:, 2]
        dy = advance * self.config.step_limits[0]
        return _lever_pitch(obs, self.sensor, self.config, dy, self.g_alpha, self.lever, xp)

    def act(self, obs: Any, linear: Any, xp: ArrayOps = NUMPY) -> Any:
        """(n, m) actions for obs (n, k) and the linear law's actions ``linear`` (n, m):
        the controller itself, on arrays of ``xp``'s library (numpy here; torch in the
        learning wing's ONNX export, which runs this same code). The roll, where there is
        one, is the linear law's."""
        if not (self.uses_lever or self.hold > 0):
            return linear
        if self.hold > 0:
            dy, pitch = hold_advance(obs, linear, self, xp)
        else:
            dy, pitch = linear[:, 0], self.pitch(obs, linear, linear[:, 0], xp)
        roll = (linear[:, 3],) if self.config.roll else ()
        return xp.columns(dy, linear[:, 1], pitch, *roll)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(n, m) actions for obs (n, k), or (m,) for (k,); m = 3, or 4 with the roll."""
        a = self.linear(obs)
        if not (self.uses_lever or self.hold > 0):
            return a
        out = self.act(np.atleast_2d(np.asarray(obs, np.float64)), np.atleast_2d(a))
        return out if a.ndim == 2 else out[0]


def feedback(sensor: SensorSpec | None = None, config: EnvConfig | None = None) -> Controller:
    """The "feedback" planner: the proportional controller, on the paper's state unless
    ``config`` says otherwise (with a preview it pitches by :func:`lever_pitch`)."""
    return Controller(sensor or SensorSpec(), config or EnvConfig())


def preview(sensor: SensorSpec | None = None, config: EnvConfig | None = None) -> Controller:
    """The "preview" planner: the controller with the lever pitch and the held advance,
    looking :data:`PREVIEW_M` ahead and holding the median depth (:data:`PREVIEW_CONFIG`)
    unless ``config`` says otherwise (it must have a preview)."""
    cfg = config or PREVIEW_CONFIG
    if cfg.preview_m <= 0:
        raise ValueError(
            "the preview controller looks ahead: it needs a config with preview_m > 0 "
            f"(leave config out for {PREVIEW_M * 1e3:g} mm)"
        )
    return Controller(sensor or SensorSpec(), cfg, hold=PREVIEW_HOLD)


#: The controllers by planner name.
PRESETS = {"feedback": feedback, "preview": preview}


def lever_pitch(
    obs: np.ndarray,
    sensor: SensorSpec,
    cfg: EnvConfig,
    advance_m: np.ndarray,
    g_alpha: float = 0.5,
    feedforward: float = LEVER,
) -> np.ndarray:
    """(n,) pitch actions, in action units, that model what a pitch step does to the next
    profile; obs (n, 9) under :attr:`EnvConfig.preview_m` = L > 0, ``advance_m`` (n,) the
    step's Δy [m].

    The sensor pitches about its own origin, so a step Δθ also moves the laser line on the
    part by -D·Δθ along the pass. On a surface whose normal turns by κ per metre along the
    pass the next profile's α is then α' = α + κ·Δy - Δθ·(1 + κ·D). κ comes from the
    preview, κ = (α_ahead - α) / L, and Δθ = (g_alpha·α + feedforward·κ·Δy) / (1 + κ·D)
    makes α' = (1 - g_alpha)·α + (1 - feedforward)·κ·Δy. The lag that ``feedforward`` < 1
    leaves keeps α on the side the surface turns to, so the dynamic clipping, which stops
    the turn whenever α has the other sign, does not stop it every other step. 1 + κ·D is
    held to :data:`LEVER_BOUNDS`: with an edge inside the preview (α_ahead - α) / L is no
    curvature, and near a concave surface's centre of curvature the factor nears 0.
    """
    if cfg.preview_m <= 0:
        raise ValueError("lever_pitch needs the preview: EnvConfig.preview_m > 0")
    obs, advance_m = np.asarray(obs, np.float64), np.asarray(advance_m, np.float64)
    return _lever_pitch(obs, sensor, cfg, advance_m, g_alpha, feedforward, NUMPY)


def _lever_pitch(
    obs: Any,
    sensor: SensorSpec,
    cfg: EnvConfig,
    advance_m: Any,
    g_alpha: float,
    feedforward: float,
    xp: ArrayOps,
) -> Any:
    """:func:`lever_pitch` on arrays of ``xp``'s library."""
    alpha = obs[:, 5] * cfg.alpha_norm_rad
    kappa = (obs[:, 7] * cfg.alpha_norm_rad - alpha) / cfg.preview_m
    D = obs_distance(obs, sensor)
    lever = xp.clip(1.0 + kappa * D, *LEVER_BOUNDS)
    dth = (g_alpha * alpha + feedforward * kappa * advance_m) / lever
    return xp.clip(dth / cfg.step_limits[2], -1.0, 1.0)


def hold_advance(
    obs: Any, linear: Any, controller: Controller, xp: ArrayOps = NUMPY
) -> tuple[Any, Any]:
    """(Δy, Δθ), (n,) each in action units, of ``controller`` with its ``hold`` share k:
    Δy = s + k·D·Δθ, where s is the linear law's Δy (``linear`` (n, 3)), read as the laser
    line's wanted advance, D the profile's distance and Δθ the step's pitch (the lever pitch
    of that Δy where the controller has one), signed as the dynamic clipping will let it
    act; Δy is held to [:data:`ADVANCE_FLOOR`·s, the step limit]. Near the centre of
    curvature of a concave stretch the lever pitch turns the sensor about the surface and its
    line sweeps ahead several times as fast as the sensor moves; the held advance keeps the
    profiles Δs_opt apart there. Arrays of ``xp``'s library."""
    lim = controller.config.step_limits
    want = linear[:, 0]
    gain = controller.hold * obs_distance(obs, controller.sensor) * lim[2] / lim[0]
    alpha = obs[:, 5]
    pitch = controller.pitch(obs, linear, want, xp)
    dy = want
    for _ in range(HOLD_ITERATIONS):
        acts = clip_pitch(pitch, alpha, xp)
        dy = xp.minimum(xp.maximum(want + gain * acts, ADVANCE_FLOOR * want), 1.0)
        pitch = controller.pitch(obs, linear, dy, xp)
    return dy, pitch


def recovery_action(
    obs: np.ndarray,
    sensor: SensorSpec,
    cfg: EnvConfig,
    near: np.ndarray | None = None,
    hold: np.ndarray | None = None,
) -> np.ndarray:
    """(n, m) actions for scans whose last profile saw nothing (the planner's blind
    fallback): the controller's advance and approach, and the pitch (and roll) turned back
    towards the pass's nominal orientation at up to the full rate — with no points, the
    nominal orientation is the best guess of the surface normal.

    ``near`` (n,) marks the scans whose rays met the part only nearer than the measuring
    range (the planner knows the part; the state, as the paper's, reads a blind profile as
    far): those back away along the optical axis at the full rate instead. ``hold`` (n,)
    marks the scans that have seen nothing yet and started at the standoff from the surface
    their pass is for (:attr:`~inspectsdk.passes.Pass.surface_m`): those hold their height."""
    obs = np.asarray(obs, np.float64)
    a = Controller(sensor, cfg).linear(obs)
    if near is not None:
        a[np.asarray(near, dtype=bool), 1] = -1.0
    if hold is not None:
        a[np.asarray(hold, dtype=bool), 1] = 0.0
    theta = obs[:, 3] * cfg.pitch_limit_rad
    a[:, 2] = np.clip(-theta / cfg.step_limits[2], -1.0, 1.0)
    if cfg.roll:
        phi = obs[:, obs_names(cfg).index("roll")] * cfg.roll_limit_rad
        a[:, 3] = np.clip(-phi / cfg.roll_step_rad, -1.0, 1.0)
    return a


def residual_action(obs: np.ndarray, correction: np.ndarray, base: Controller) -> np.ndarray:
    """The action executed for a residual agent: clip(base(obs) + clip(correction));
    obs (n, k) or (k,)."""
    return np.clip(base(obs) + np.clip(np.asarray(correction, np.float64), -1.0, 1.0), -1.0, 1.0)
