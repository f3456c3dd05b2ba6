"""The reach check before planning: pass ends that no plan could reach."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import SubjectError
from ..part import Part
from ..passes import Pass
from ..sensor import SensorSpec
from ..simulate import check_poses
from .ik import Robot


class ReachError(SubjectError, ValueError):
    """A plan's passes lie beyond a robot's reach."""

    label, subject_attr = "Robot", "robot"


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
        h = np.asarray(part.vertices) @ up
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


def check_reach_anywhere(
    robot: Robot, part: Part, passes: Sequence[Pass], sensor: SensorSpec
) -> None:
    """Raise :class:`ReachError` if no placement of the part on the table could bring every
    pass end within the robot's reach: the smallest circle about the ends (seen from above)
    is wider than the sensor can reach around the base. A check before planning and before a
    placement search."""
    mount = float(np.linalg.norm(robot.description.T_flange_sensor[:3, 3]))
    slack = sensor.depth_max_m + sensor.line_width_m / 2 + mount
    ends = np.array([e for p in passes for e in (p.start, p.end)], dtype=float)[:, :2]
    radius = _enclosing_radius(ends)
    if radius > robot.reach_m + slack:
        raise ReachError(
            robot.description.name,
            f"the pass ends lie on a circle of {radius:.2f} m radius at the least: beyond its "
            f"reach wherever the part goes (the flange reaches {robot.reach_m:.2f} m around "
            f"the base, the sensor {slack:.2f} m more); choose a larger robot",
        )


def _enclosing_radius(p: np.ndarray) -> float:
    """The radius of the smallest circle that holds the points (n, 2): the smallest of the
    circles through two or three of them that holds all (exact; n is small)."""
    p = np.unique(np.round(p, 9), axis=0)
    if len(p) == 1:
        return 0.0
    best = np.inf
    n = len(p)
    cands = []
    for i in range(n):
        for j in range(i + 1, n):
            cands.append(((p[i] + p[j]) / 2, np.linalg.norm(p[i] - p[j]) / 2))
            for k in range(j + 1, n):
                a, b, c = p[i], p[j], p[k]
                d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
                if abs(d) < 1e-12:
                    continue
                sa, sb, sc = a @ a, b @ b, c @ c
                ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
                uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
                centre = np.array([ux, uy])
                cands.append((centre, np.linalg.norm(a - centre)))
    for centre, r in cands:
        if r < best and np.linalg.norm(p - centre, axis=1).max() <= r + 1e-9:
            best = float(r)
    return float(best)


def _distance_to_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((x - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - x))
