"""The result types of planning: one :class:`SensorTrajectory` per pass, in a :class:`Plan`."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .passes import Pass
from .sensor import SensorSpec


@dataclass(frozen=True)
class SensorTrajectory:
    """The planned sensor poses of one pass, one per profile.

    Attributes:
        T_part_sensor: (n, 4, 4) sensor poses in the part frame [m].
        pitch_rad: (n,) pitch about x_s relative to the pass's nominal orientation [rad].
        profile_index: (n,) int index of each profile along the pass.
        scan_pass: The pass this trajectory scans.
        status: "complete", or why the planner stopped early: "blind" (no points for
            several profiles), "out_of_workspace", "step_cap", "stalled" (a pass laid over a
            patch whose sensor stopped moving), "housing", "floor"; "unreachable":
            poses the robot cannot take were kept out of it (``fit`` says which).
        fallback_steps: Steps at which the planner acted with its blind recovery
            because the profile before them had no points (``plan_passes(blind_fallback=)``).
        roll_rad: (n,) roll about y_s, about the laser line's centre, relative to the pitched
            pose [rad] (``plan_passes(roll=True)``); zeros by default.
        fit: How :func:`~inspectsdk.robot_fit.fit_to_robot` fitted this pass to a robot (a
            :class:`~inspectsdk.robot_fit.PassFit`); None for a plan not fitted.
    """

    T_part_sensor: np.ndarray
    pitch_rad: np.ndarray
    profile_index: np.ndarray
    scan_pass: Pass
    status: str = "complete"
    fallback_steps: int = 0
    roll_rad: np.ndarray = None  # type: ignore[assignment]  # zeros, set in __post_init__
    fit: Any = None

    def __post_init__(self) -> None:
        if self.roll_rad is None:
            object.__setattr__(self, "roll_rad", np.zeros(len(self.T_part_sensor)))

    def __len__(self) -> int:
        return len(self.T_part_sensor)

    def take(self, index, **changes) -> SensorTrajectory:
        """The poses at ``index`` (a slice or indices) of this trajectory, its other fields
        as they are or as ``changes`` set them."""
        return replace(
            self,
            T_part_sensor=self.T_part_sensor[index],
            pitch_rad=self.pitch_rad[index],
            profile_index=np.asarray(self.profile_index)[index],
            roll_rad=self.roll_rad[index],
            **changes,
        )


@dataclass(frozen=True)
class Plan:
    """One :class:`SensorTrajectory` per pass, and how they were made."""

    trajectories: tuple[SensorTrajectory, ...]
    sensor: SensorSpec
    planner: str

    def __iter__(self) -> Iterator[SensorTrajectory]:
        return iter(self.trajectories)

    def __len__(self) -> int:
        return len(self.trajectories)

    def __getitem__(self, i: int) -> SensorTrajectory:
        return self.trajectories[i]

    @property
    def n_profiles(self) -> int:
        """Profiles over all passes."""
        return sum(len(t) for t in self.trajectories)
