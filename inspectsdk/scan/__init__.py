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
    ROLL_NAMES,
    EnvConfig,
    action_dim,
    obs_dim,
    obs_distance,
    obs_names,
    observation_mask,
    set_point_observation,
)
from .rules import (
    clip_action,
    clip_pitch,
    clip_roll,
    profile_d_alpha,
    profile_tilt,
    reward_roll,
    reward_terms,
    roll_about_line,
    rot_x,
)

__all__ = [
    "DEPTH_STATISTICS",
    "OBS_DIM",
    "OBS_NAMES",
    "PREVIEW_NAMES",
    "PREVIEW_RAYS",
    "ROLL_NAMES",
    "BatchScan",
    "EnvConfig",
    "action_dim",
    "clip_action",
    "clip_pitch",
    "clip_roll",
    "obs_dim",
    "obs_distance",
    "obs_names",
    "observation_mask",
    "profile_d_alpha",
    "profile_tilt",
    "reward_roll",
    "reward_terms",
    "roll_about_line",
    "rot_x",
    "set_point_observation",
]
