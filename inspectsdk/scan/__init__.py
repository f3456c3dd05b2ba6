"""The closed-loop scan task: its settings and state (:mod:`.config`), its rules (reward and
dynamic clipping, :mod:`.rules`) and the batched scan (:class:`BatchScan`) that the planner
and the training environment drive."""

from .batch import BatchScan
from .config import (
    DEPTH_STATISTICS,
    OBS_DIM,
    OBS_NAMES,
    PREVIEW_NAMES,
    PREVIEW_RAYS,
    EnvConfig,
    obs_dim,
    obs_distance,
    obs_names,
    observation_mask,
    set_point_observation,
)
from .rules import clip_action, clip_pitch, profile_d_alpha, reward_terms, rot_x

__all__ = [
    "DEPTH_STATISTICS",
    "OBS_DIM",
    "OBS_NAMES",
    "PREVIEW_NAMES",
    "PREVIEW_RAYS",
    "BatchScan",
    "EnvConfig",
    "clip_action",
    "clip_pitch",
    "obs_dim",
    "obs_distance",
    "obs_names",
    "observation_mask",
    "profile_d_alpha",
    "reward_terms",
    "rot_x",
    "set_point_observation",
]
