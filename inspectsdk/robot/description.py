"""Robot descriptions (URDF chain, limits, sensor mount, default part pose) and the protocol
that kinematics plugins implement."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import SubjectError
from .chain import Chain, joint_elements


class RobotDescriptionError(SubjectError, ValueError):
    """A robot description (URDF, frames, limits) is unusable."""

    label, subject_attr = "Robot", "robot"


def axial_mount(offset_m: float = 0.05) -> np.ndarray:
    """(4, 4) T_flange_sensor of a sensor whose axes are the flange's, ``offset_m`` out along
    the flange's z (the tool axis): the default mount of the shipped robots."""
    T = np.eye(4)
    T[2, 3] = offset_m
    return T


@runtime_checkable
class Kinematics(Protocol):
    """What a kinematics plugin implements. Built as ``Plugin(description)``."""

    joint_names: tuple[str, ...]

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) T_base_flange at joint positions q (dof,) [rad or m]."""
        ...

    def inverse(self, T_base_flange: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
        """Joint positions reaching T_base_flange within the joint limits, near q_seed;
        None where unreachable."""
        ...


@dataclass(frozen=True)
class RobotDescription:
    """A robot arm: URDF, frames, limits and the default sensor mount. SI units.

    Attributes:
        name: The robot's name.
        urdf_path: The URDF file (None for an arm described in code, such as
            :func:`inspectsdk.testing.toy_robot`).
        base_frame, flange_frame: Frames of the URDF between which the arm acts.
        joint_names: Movable joints from base to flange, in order.
        lower, upper: (dof,) position limits [rad].
        velocity: (dof,) velocity limits [rad/s].
        acceleration: (dof,) acceleration limits [rad/s²].
        T_flange_sensor: (4, 4) the default sensor mount on the flange.
        home: (dof,) a configuration to seed IK from.
        T_base_part: (4, 4) where a part goes by default in the base frame (under the home
            pose's sensor, for the shipped arms); the identity if the description gives none.
        joint_units: Each joint's position unit: "m" for a prismatic joint, else "rad".
        control_rate_hz: The rate of the robot controller's servo loop, at which its programs
            are sampled (UR e-Series 500 Hz, CB-series 125 Hz).
        chain: The links from base to flange with their collision shapes (read from the
            URDF's ``<collision>`` elements); None: the robot cannot be checked for collisions.
        kinematics: The kinematics plugins for this arm, best first: :func:`load_robot`
            takes the first one installed unless told which.
    """

    name: str
    urdf_path: Path | None
    base_frame: str
    flange_frame: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    T_flange_sensor: np.ndarray = field(default_factory=lambda: np.eye(4))
    home: np.ndarray | None = None
    T_base_part: np.ndarray = field(default_factory=lambda: np.eye(4))
    joint_units: tuple[str, ...] = ()
    control_rate_hz: float = 500.0
    chain: Chain | None = field(default=None, compare=False, repr=False)
    kinematics: tuple[str, ...] = ("pinocchio",)

    def __post_init__(self) -> None:
        rate = self.control_rate_hz
        if not (np.isfinite(rate) and rate > 0):
            raise RobotDescriptionError(self.name, f"control_rate_hz={rate!r}: use a rate > 0 [Hz]")

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @classmethod
    def from_urdf(
        cls,
        name: str,
        urdf_path: str | Path,
        base_frame: str,
        flange_frame: str,
        acceleration: Sequence[float] | float,
        T_flange_sensor: np.ndarray | None = None,
        home: Sequence[float] | None = None,
        part_position_m: Sequence[float] | None = None,
        control_rate_hz: float = 500.0,
        kinematics: Sequence[str] = ("pinocchio",),
    ) -> RobotDescription:
        """Read the chain base → flange and its joint limits from a URDF; a part goes at
        ``part_position_m`` (x, y, z) in the base frame by default; the controller servos at
        ``control_rate_hz``; ``kinematics`` names the plugins that suit the arm, best
        first."""
        path = Path(urdf_path)
        if not path.is_file():
            raise RobotDescriptionError(name, f"URDF {path} does not exist")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise RobotDescriptionError(name, f"URDF {path} is not valid XML: {exc}") from exc
        links = {lk.get("name") for lk in root.findall("link")}
        for frame in (base_frame, flange_frame):
            if frame not in links:
                raise RobotDescriptionError(
                    name,
                    f"URDF {path.name} has no frame {frame!r}; its links are "
                    f"{', '.join(sorted(str(x) for x in links))}",
                )
        chain = joint_elements(root, base_frame, flange_frame)
        if chain is None:
            raise RobotDescriptionError(
                name, f"{flange_frame!r} is not below {base_frame!r} in {path.name}"
            )
        joints, lo, hi, vel, units = [], [], [], [], []
        for j in chain:
            kind = j.get("type")
            if kind == "fixed":
                continue
            jn = str(j.get("name"))
            lim = j.find("limit")
            if kind == "continuous":
                a, b = -2 * math.pi, 2 * math.pi
            elif lim is None or lim.get("lower") is None or lim.get("upper") is None:
                raise RobotDescriptionError(name, f"joint {jn!r} has no position limits")
            else:
                a, b = float(lim.get("lower")), float(lim.get("upper"))  # type: ignore[arg-type]
            if lim is None or lim.get("velocity") is None:
                raise RobotDescriptionError(name, f"joint {jn!r} has no velocity limit")
            joints.append(jn)
            units.append("m" if kind == "prismatic" else "rad")
            lo.append(a)
            hi.append(b)
            vel.append(float(lim.get("velocity")))  # type: ignore[arg-type]
        acc = np.broadcast_to(np.asarray(acceleration, dtype=float), (len(joints),)).copy()
        if not (np.isfinite(acc).all() and (acc > 0).all()):
            raise RobotDescriptionError(name, f"acceleration limits must be > 0, got {acc}")
        q_home = None if home is None else np.asarray(home, dtype=float)
        T_part = np.eye(4)
        if part_position_m is not None:
            T_part[:3, 3] = np.asarray(part_position_m, dtype=float)
        try:
            geometry = Chain.from_urdf(path, base_frame, flange_frame, root)
        except (OSError, ValueError) as exc:
            raise RobotDescriptionError(name, f"its collision geometry: {exc}") from exc
        return cls(
            name,
            path,
            base_frame,
            flange_frame,
            tuple(joints),
            np.array(lo),
            np.array(hi),
            np.array(vel),
            acc,
            np.eye(4) if T_flange_sensor is None else np.asarray(T_flange_sensor),
            q_home,
            T_part,
            tuple(units),
            float(control_rate_hz),
            geometry,
            tuple(kinematics),
        )
