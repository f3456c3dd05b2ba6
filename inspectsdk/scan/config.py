"""The scanning task's settings and its state: what a policy observes, and how.

The state S = (P, θ, D, α, Δs) of the paper, each entry normalised to [-1, 1]
(docs/method.md §5); with :attr:`EnvConfig.preview_m` two more: α and D of the CAD surface
ahead; with :attr:`EnvConfig.roll` two more: the roll φ and the profile's across-line tilt β.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..sensor import SensorSpec

OBS_NAMES = ("u", "v", "h", "pitch", "distance", "alpha", "spacing")
OBS_DIM = len(OBS_NAMES)  # the paper's state
PREVIEW_NAMES = ("alpha_ahead", "distance_ahead")  # EnvConfig.preview_m > 0
PREVIEW_RAYS = 16  # rays of the preview profile
ROLL_NAMES = ("roll", "tilt")  # EnvConfig.roll
DEPTH_STATISTICS = ("mean", "median")  # EnvConfig.depth_statistic

#: The default clearance [m] the sensor housing keeps from the part while planning
#: (``plan_passes(housing_margin_m=)``): the collision check's margin
#: (:data:`inspectsdk.collision.MARGIN_M`, 10 mm) and 1 mm more.
HOUSING_MARGIN_M = 0.011
#: The default clearance [m] the sensor housing keeps above the floor while planning
#: (``plan_passes(floor_margin_m=)``): the collision check's margin
#: (:data:`inspectsdk.collision.MARGIN_M`, 10 mm) and 5 mm more.
FLOOR_MARGIN_M = 0.015
#: The closed-loop planners hold the housing this much farther from the part than the
#: housing margin [m]: the slack the pitch smoothing after them takes.
HOLD_SLACK_M = 0.002
#: How far [m] the closed-loop planners back the sensor away from the part, along the
#: pass's approach, where turning its pitch and roll back does not keep the housing clear
#: (``plan_passes(housing_lift_m=)``): within the depth of field, 10 mm short of its far
#: end.
HOUSING_LIFT_M = 0.020


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the scanning task. Angles in radians, lengths in metres.

    Attributes:
        obs_points: Rays per profile while planning (the observation needs only the mean
            depth, normal and centroid; ``evaluate`` always scans at full N).
        noise: Simulate sensor noise in the observations.
        pitch_limit_rad: Mechanical pitch limit θ_max, also the pitch normalisation.
        alpha_norm_rad: Normalisation of the direction angle α.
        alpha_max_rad: α at which R_θ reaches -1.
        step_limits: Largest action (Δy [m], Δz [m], Δθ [rad]) for an action of ±1.
        roll: False: the paper's task (height and pitch; actions (Δy, Δz, Δθ)). True: the
            sensor also rolls about its scan direction y_s, turning about the laser line's
            centre W_d ahead of it; actions (Δy, Δz, Δθ, Δφ), the state ends with
            :data:`ROLL_NAMES` (φ / :attr:`roll_limit_rad`, β / :attr:`alpha_norm_rad`, β the
            angle of the profile's mean normal in the x_s–z_s plane) and the reward gains
            ``roll_weight`` · R_φ.
        roll_limit_rad: Mechanical roll limit φ_max, also the roll normalisation.
        roll_step_rad: Largest roll step Δφ for an action of ±1.
        roll_weight: Weight of R_φ = −abs(β) / α_max (-1 beyond) in the reward.
        workspace_u_m: Normalisation of the advance along the pass.
        workspace_h_m: Largest height change from the start height, and its normalisation.
        reward_weights: (w_d, w_θ, w_Δs) of R = w_d R_d + w_θ R_θ + w_Δs R_Δs.
        failure_penalty: The reward of a failing step (blind, out of the workspace) is
            -failure_penalty: 100 = 1/(1-γ) for γ = 0.99, what continuing at the worst
            per-step reward would cost, so that failing never pays.
        max_blind_steps: Profiles in a row without a valid point that end an episode.
        max_steps_factor: The step cap, as a multiple of the pass's length in Δs_opt (for a
            pass laid over a patch, ends "strip", of the surface's length under it where
            longer: a pass up a steep wall advances little a profile).
        start_inset_m: How far past the part's first edge an episode starts.
        observe_position: The state holds the sensor position P (u, v, h), as the paper's;
            ``False`` sets those three entries to 0, so that a policy cannot depend on where
            along (or above) the pass it is. The state keeps its size either way.
        preview_m: 0 (the paper's state) or a distance L > 0: the state then ends with two
            more entries, α and D − W_d (normalised like α and D) of a profile cast from the
            CAD mesh L ahead along the pass, at the sensor's present height and pitch
            (:data:`PREVIEW_NAMES`, :meth:`BatchScan._preview`). The dynamic clipping still
            acts on the present α and D only.
        depth_statistic: How a profile's valid points give D (and the preview's D):
            ``"mean"`` (the paper's) or ``"median"``: a step along the optical axis shifts
            every point's depth alike, so a controller that holds the median depth at W_d
            holds each profile at its smallest distance MAE. α stays the angle of the mean
            normal.
    """

    obs_points: int = 64
    noise: bool = True
    pitch_limit_rad: float = math.radians(45.0)
    alpha_norm_rad: float = math.radians(45.0)
    alpha_max_rad: float = math.radians(30.0)
    step_limits: tuple[float, float, float] = (1e-3, 1e-3, math.radians(1.0))
    roll: bool = False
    roll_limit_rad: float = math.radians(45.0)
    roll_step_rad: float = math.radians(1.0)
    roll_weight: float = 0.4
    workspace_u_m: float = 1.5
    workspace_h_m: float = 0.2
    reward_weights: tuple[float, float, float] = (0.4, 0.4, 0.2)
    failure_penalty: float = 100.0
    max_blind_steps: int = 10
    max_steps_factor: float = 3.0
    start_inset_m: float = 0.003
    observe_position: bool = True
    preview_m: float = 0.0
    depth_statistic: str = "mean"

    def __post_init__(self) -> None:
        if self.depth_statistic not in DEPTH_STATISTICS:
            raise ValueError(
                f"EnvConfig.depth_statistic={self.depth_statistic!r}: use one of "
                + ", ".join(map(repr, DEPTH_STATISTICS))
            )
        if not (math.isfinite(self.preview_m) and self.preview_m >= 0):
            raise ValueError(f"EnvConfig.preview_m={self.preview_m!r}: use 0 or a length > 0 [m]")
        for name in ("roll_limit_rad", "roll_step_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value < math.pi / 2):
                raise ValueError(f"EnvConfig.{name}={value!r}: use an angle in (0, π/2) [rad]")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EnvConfig:
        """The inverse of :meth:`to_dict` (also on its JSON round trip: lists → tuples);
        missing fields take their defaults."""
        d = dict(data)
        for key in ("step_limits", "reward_weights"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)


def obs_names(cfg: EnvConfig) -> tuple[str, ...]:
    """The names of the state entries under ``cfg``: :data:`OBS_NAMES`, then
    :data:`PREVIEW_NAMES` where :attr:`EnvConfig.preview_m` > 0, then :data:`ROLL_NAMES`
    where :attr:`EnvConfig.roll`."""
    return (
        OBS_NAMES + (PREVIEW_NAMES if cfg.preview_m > 0 else ()) + (ROLL_NAMES if cfg.roll else ())
    )


def obs_dim(cfg: EnvConfig) -> int:
    """Size of the state under ``cfg`` (7, the paper's; 9 with the preview; 2 more with
    roll)."""
    return len(obs_names(cfg))


def action_dim(cfg: EnvConfig) -> int:
    """Size of an action under ``cfg``: 3 (Δy, Δz, Δθ), or 4 with :attr:`EnvConfig.roll`."""
    return 4 if cfg.roll else 3


def observation_mask(cfg: EnvConfig) -> np.ndarray:
    """(obs_dim,) 1 for each state entry the policy sees, 0 where
    :attr:`EnvConfig.observe_position` hides the position."""
    mask = np.ones(obs_dim(cfg))
    if not cfg.observe_position:
        mask[:3] = 0.0
    return mask


def set_point_observation(cfg: EnvConfig) -> np.ndarray:
    """(obs_dim,) the normalised state at the controller's set point: D = W_d, α = 0,
    pitch 0, Δs = Δs_opt, a flat surface ahead (α_ahead 0, D_ahead = W_d) and the position
    entries 0 (hidden by :attr:`EnvConfig.observe_position` = False). Where the feedback
    law's Δz and Δθ are 0 (:func:`~inspectsdk.policy.zero_at_rest`)."""
    obs = np.zeros(obs_dim(cfg))
    obs[OBS_NAMES.index("spacing")] = 0.5  # obs[6] = Δs / (2 Δs_opt)
    return obs


def obs_distance(obs: np.ndarray, sensor: SensorSpec) -> np.ndarray:
    """(n,) the profile's distance D [m] from states (n, k): obs[4] = (D - W_d) / (W_r / 2)."""
    return sensor.working_distance_m + obs[:, 4] * sensor.measuring_range_m / 2
