"""Robots: descriptions, the kinematics plugin protocol, and IK along a plan.

    robot = load_robot("ur3e", kinematics="pinocchio")
    joints = robot.solve(plan, T_base_part)

Robot descriptions register in the ``inspectsdk.robots`` entry-point group (a callable that
returns a :class:`RobotDescription`), kinematics plugins in ``inspectsdk.kinematics`` (a class
built as ``Plugin(description)``). Both load lazily, by name.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from . import _plugins
from .errors import SubjectError
from .part import Part
from .passes import Pass
from .plan import Plan
from .sensor import SensorSpec
from .simulate import check_poses

log = logging.getLogger(__name__)


class ReachError(SubjectError, ValueError):
    """A plan's passes lie beyond a robot's reach."""

    label, subject_attr = "Robot", "robot"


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
    ) -> RobotDescription:
        """Read the chain base → flange and its joint limits from a URDF; a part goes at
        ``part_position_m`` (x, y, z) in the base frame by default."""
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
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
        chain = []
        link = flange_frame
        while link != base_frame:
            joint = by_child.get(link)
            if joint is None:
                raise RobotDescriptionError(
                    name, f"{flange_frame!r} is not below {base_frame!r} in {path.name}"
                )
            chain.append(joint)
            link = str(joint.find("parent").get("link"))  # type: ignore[union-attr]
        chain.reverse()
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
        )


@dataclass(frozen=True)
class JointPath:
    """Joint positions along one pass, and what could not be reached.

    Attributes:
        q: (n, dof) joint positions; NaN rows where IK failed.
        reachable: (n,) bool.
        failures: (index, reason) for every failed pose: "out of reach" (beyond the arm's
            reach), "no IK solution within the joint limits", "jump" (a joint step above the
            bound from the previous pose).
        pass_index: The pass.
        profile_index: (n,) the profile of each pose.
    """

    q: np.ndarray
    reachable: np.ndarray
    failures: tuple[tuple[int, str], ...]
    pass_index: int
    profile_index: np.ndarray

    @property
    def ok(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class JointPaths:
    """One :class:`JointPath` per pass, and the report over all of them."""

    paths: tuple[JointPath, ...]
    robot: str
    T_base_part: np.ndarray
    T_flange_sensor: np.ndarray

    def __iter__(self):
        return iter(self.paths)

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, i: int) -> JointPath:
        return self.paths[i]

    @property
    def ok(self) -> bool:
        return all(p.ok for p in self.paths)

    def report(self) -> str:
        """Human-readable reachability: per pass, how many poses failed and why."""
        lines = []
        for p in self.paths:
            if p.ok:
                lines.append(f"pass {p.pass_index}: all {len(p.q)} poses reached")
                continue
            reasons: dict[str, list[int]] = {}
            for i, r in p.failures:
                reasons.setdefault(r, []).append(i)
            for r, idx in reasons.items():
                lines.append(
                    f"pass {p.pass_index}: {len(idx)} of {len(p.q)} poses failed "
                    f"({r}): poses {_ranges(idx)}"
                )
        return "\n".join(lines)


class Robot:
    """A :class:`RobotDescription` with a kinematics plugin."""

    def __init__(self, description: RobotDescription, kinematics: Kinematics):
        self.description = description
        self.kinematics = kinematics
        self.reach_m = _reach(kinematics, description)

    def solve(
        self,
        plan: Plan,
        T_base_part: np.ndarray,
        T_flange_sensor: np.ndarray | None = None,
        q_seed: np.ndarray | None = None,
        max_joint_step_rad: float = 0.2,
        workers: int | None = 1,
    ) -> JointPaths:
        """IK for every pose of every pass, seeded from the previous solution.

        Each pass starts from a multi-start search for the solution closest to ``q_seed``'s
        branch (the home pose by default), then follows its poses in order, each seeded by
        extrapolating the last two solutions. The passes are independent, so ``workers``
        processes can share them (``None``: every core); the result does not depend on it.

        Args:
            plan: The sensor trajectories (part frame).
            T_base_part: (4, 4) the part's pose in the robot base frame.
            T_flange_sensor: The sensor mount; the description's default if None.
            q_seed: Seed of each pass's first pose; the description's home by default.
            max_joint_step_rad: A step above this on any joint between consecutive poses is
                reported as a configuration jump.
            workers: Processes to solve passes in (forked; 1: this process only).
        """
        from ._parallel import parallel_map, workers_for

        d = self.description
        T_bp = check_poses(T_base_part, "T_base_part")[0]
        T_fs = d.T_flange_sensor if T_flange_sensor is None else np.asarray(T_flange_sensor)
        T_sf = np.linalg.inv(check_poses(T_fs, "T_flange_sensor")[0])
        seed = _seed(d) if q_seed is None else np.asarray(q_seed, dtype=float)
        jobs = [
            (T_bp @ check_poses(traj.T_part_sensor, f"plan pass {k}") @ T_sf, seed, k)
            for k, traj in enumerate(plan)
        ]
        results = parallel_map(
            lambda T, s, k: self._solve_pass(T, s, k, max_joint_step_rad),
            jobs,
            workers_for(workers, len(jobs)),
        )
        paths = []
        for (q, failures), traj, (_, _, k) in zip(results, plan, jobs, strict=True):
            if failures:
                log.warning("pass %d: %d of %d poses failed IK", k, len(failures), len(q))
            paths.append(
                JointPath(
                    q, np.isfinite(q).all(axis=1), failures, k, np.asarray(traj.profile_index)
                )
            )
        return JointPaths(tuple(paths), d.name, T_bp, T_fs)

    def _solve_pass(
        self, targets: np.ndarray, seed: np.ndarray, k: int, max_joint_step_rad: float
    ) -> tuple[np.ndarray, tuple[tuple[int, str], ...]]:
        """(q (n, dof), failures) of one pass's T_base_flange targets."""
        d = self.description
        kin, lo, hi = self.kinematics, d.lower, d.upper
        far = np.linalg.norm(targets[:, :3, 3], axis=1) > self.reach_m
        q = np.full((len(targets), d.dof), np.nan)
        failures: list[tuple[int, str]] = []
        prev, prev_ok, prev2_ok = seed, False, False
        for i, T in enumerate(targets):
            if far[i]:
                failures.append((i, "out of reach"))
                prev_ok, prev2_ok = False, prev_ok
                continue
            if i == 0:
                sol = self._first(T, prev)
            elif not prev_ok:  # after a failure: two cheap tries
                sol = self._first(T, prev, restarts=0)
            elif prev2_ok:  # along a smooth path: extrapolate the last two solutions
                sol = kin.inverse(T, np.minimum(np.maximum(2 * prev - q[i - 2], lo), hi))
            else:
                sol = kin.inverse(T, prev)
            if sol is None:
                failures.append((i, "no IK solution within the joint limits"))
                prev_ok, prev2_ok = False, prev_ok
                continue
            q[i] = sol
            prev, prev_ok, prev2_ok = sol, True, prev_ok
        # a joint step above the bound between two solved neighbours is a branch change
        steps = np.abs(np.diff(q, axis=0)).max(axis=1, initial=0.0)
        jumps = np.flatnonzero(steps > max_joint_step_rad) + 1  # NaN compares False
        return q, tuple(sorted([*failures, *((int(i), "jump") for i in jumps)]))

    def _first(self, T: np.ndarray, seed: np.ndarray, restarts: int = 12) -> np.ndarray | None:
        """IK without a close seed: from the seed, the home pose and random restarts, the
        solution closest to the home pose."""
        d = self.description
        home = _seed(d)
        rng = np.random.default_rng(0)
        lo, hi = np.maximum(d.lower, -math.pi), np.minimum(d.upper, math.pi)
        first = [seed] if np.array_equal(seed, home) else [seed, home]  # home: the default seed
        seeds = [*first, *(rng.uniform(lo, hi) for _ in range(restarts))]
        best, best_cost = None, np.inf
        for s in seeds:
            sol = self.kinematics.inverse(T, s)
            if sol is not None and (cost := float(np.abs(sol - home).sum())) < best_cost:
                best, best_cost = sol, cost
        return best


def _ranges(idx: list[int], most: int = 6) -> str:
    """'0-532, 2388-2918' for sorted indices."""
    runs: list[list[int]] = []
    for i in idx:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    text = [f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:most]]
    return ", ".join(text) + (f", … ({len(runs) - most} more runs)" if len(runs) > most else "")


def _seed(d: RobotDescription) -> np.ndarray:
    if d.home is not None:
        return d.home.copy()
    return np.clip(np.zeros(d.dof), d.lower, d.upper)


def _reach(kin: Kinematics, d: RobotDescription, samples: int = 200) -> float:
    """The largest flange distance from the base over random configurations (a bound)."""
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(d.lower, -math.pi), np.minimum(d.upper, math.pi)
    return (
        max(float(np.linalg.norm(kin.forward(rng.uniform(lo, hi))[:3, 3])) for _ in range(samples))
        * 1.02
    )


def check_reach(
    robot: Robot,
    part: Part,
    passes: Sequence[Pass],
    T_base_part: np.ndarray,
    sensor: SensorSpec,
) -> None:
    """Raise :class:`ReachError` if the start or end of a pass is certainly beyond the
    robot's reach: a check before planning, cheap and conservative (it refuses only what no
    plan could reach).

    Where a pass starts or ends, the sensor's laser-line centre lies on the part under the
    pass's end point, so the sensor's origin lies within ``depth_max + line_width/2`` of
    the segment through the part's height there, and the flange within the mount's offset
    more. A pass end whose segment lies farther from the base than that plus the arm's reach
    (:attr:`Robot.reach_m`) cannot be reached by any plan.
    """
    T_bp = check_poses(T_base_part, "T_base_part")[0]
    mount = float(np.linalg.norm(robot.description.T_flange_sensor[:3, 3]))
    slack = sensor.depth_max_m + sensor.line_width_m / 2 + mount
    far = []
    for k, p in enumerate(passes):
        up = -p.approach_unit
        h = part.vertices @ up
        for end, name in ((p.start, "start"), (p.end, "end")):
            e = np.asarray(end)
            a = T_bp[:3, :3] @ (e - up * (e @ up) + h.min() * up) + T_bp[:3, 3]
            b = T_bp[:3, :3] @ (e - up * (e @ up) + h.max() * up) + T_bp[:3, 3]
            dist = _distance_to_segment(np.zeros(3), a, b)
            if dist - slack > robot.reach_m:
                far.append((k, name, dist))
    if far:
        shown = ", ".join(f"pass {k} {name} {d:.2f} m" for k, name, d in far[:4])
        more = f" and {len(far) - 4} more" if len(far) > 4 else ""
        raise ReachError(
            robot.description.name,
            f"{len(far)} pass ends lie beyond its reach ({shown}{more} from the base; the "
            f"flange reaches {robot.reach_m:.2f} m, the sensor {slack:.2f} m more); move "
            "the part closer (--part-pose) or choose a larger robot",
        )


def _distance_to_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((x - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - x))


def load_robot(name: str, kinematics: str = "pinocchio") -> Robot:
    """A robot by name (``inspectsdk.robots``) with a kinematics plugin
    (``inspectsdk.kinematics``); unknown names list what is installed."""
    describe = _plugins.load("inspectsdk.robots", name)
    description = describe()
    plugin = _plugins.load("inspectsdk.kinematics", kinematics)
    return Robot(description, plugin(description))
