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
