"""Write timed trajectories (CSV, JSON, URScript, ROS JointTrajectory YAML) and scans (PLY,
PCD, E57).

CSV and JSON hold every sample; the robot programs (URScript, ROS) hold the waypoints of
:func:`waypoints`: the fewest samples whose linear interpolation stays within a stated joint
tolerance of the sampled motion, each pass's first and last sample among them. Every file is
written to a temporary file beside the target and then renamed: a failure never leaves a
half-written file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import SubjectError
from .outputs import atomic_write as _atomic
from .timing import JointTrajectory

FORMATS = ("csv", "json", "urscript", "yaml", "ros-goal", "ply", "pcd", "e57")
#: The formats of a scan's cloud.
CLOUD_FORMATS = ("ply", "pcd", "e57")
#: The robot programs' default joint tolerance [rad, or m for a prismatic joint]: 25 µm at a
#: 0.5 m lever, 50 µm at 1 m, within a UR arm's repeatability (±0.03–0.1 mm).
TOLERANCE = 5e-5
#: URScript's joint positions are written to 5 decimals; its waypoints are chosen within
#: the tolerance less that rounding, so that the program itself keeps the tolerance.
URSCRIPT_DECIMALS = 5
_ROUNDING = 0.5 * 10.0**-URSCRIPT_DECIMALS


class ExportError(SubjectError, ValueError):
    """A trajectory or scan cannot be written in a format."""

    label, subject_attr = "Export", "path"


@dataclass(frozen=True)
class Trigger:
    """How a URScript program switches the sensor on at each pass's first profile and off
    after its last: a standard digital output (``output``; None: none), and lines of your
    own (``on``, ``off``; ``{k}`` is the pass index)."""

    output: int | None = 0
    on: str = ""
    off: str = ""

    def lines(self, k: int, state: bool) -> list[str]:
        out = [] if self.output is None else [f"set_standard_digital_out({self.output}, {state})"]
        user = self.on if state else self.off
        return out + ([user.format(k=k)] if user else [])


def export(
    obj: Any,
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    tolerance: float = TOLERANCE,
    trigger: Trigger = Trigger(),
    T_flange_sensor: np.ndarray | None = None,
    plan: Any = None,
) -> Path:
    """Write a :class:`JointTrajectory` (csv, json, urscript, yaml, ros-goal) or a scan's
    :class:`~inspectsdk.metrics.Metrics` (ply, pcd, e57). ``format`` defaults to the file
    suffix.

    The cloud formats hold the scan's cloud (``Metrics.cloud_*``) in the part frame [m]:
    PLY and PCD with the normals, pass and profile indices and the errors (their headers
    say the units); E57 (``pye57``, the ``formats`` extra) as one scan per pass whose pose
    is the sensor at the pass's first profile (``plan``'s; without a plan the part frame),
    its points in that frame and their profile as ``rowIndex``.

    The robot programs (urscript; yaml, a ``trajectory_msgs/JointTrajectory``; ros-goal, a
    ``control_msgs/FollowJointTrajectory`` goal) hold the :func:`waypoints` within
    ``tolerance`` of the sampled motion. URScript also switches the sensor at each pass
    (``trigger``; by default digital output 0) and sets the TCP to the
    sensor's mount ``T_flange_sensor`` where one is given."""
    p = Path(path)
    fmt = (format or {".script": "urscript", ".yml": "yaml"}.get(p.suffix, p.suffix[1:])).lower()
    if fmt not in FORMATS:
        raise ExportError(str(p), f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if fmt in CLOUD_FORMATS:
        if not hasattr(obj, "cloud_points"):
            raise ExportError(str(p), f"{fmt} needs the Metrics of a scan (evaluate's result)")
        if fmt == "e57":
            _e57(p, obj, plan)
        else:
            _atomic(p, lambda f: (_ply if fmt == "ply" else _pcd)(f, obj), True)
        return p
    if not isinstance(obj, JointTrajectory):
        raise ExportError(str(p), f"{fmt} needs a JointTrajectory, got {type(obj).__name__}")
    if not (np.isfinite(obj.q).all() and np.isfinite(obj.t).all()):
        raise ExportError(str(p), "the trajectory holds NaN")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ExportError(str(p), f"tolerance={tolerance!r}: use a joint tolerance >= 0")
    if fmt in ("csv", "json"):
        writer = {"csv": _csv, "json": _json}[fmt]
        _atomic(p, lambda f: writer(f, obj))
        return p
    if fmt == "urscript":
        keep = waypoints(obj, max(tolerance - _ROUNDING, 0.0))
        _atomic(p, lambda f: _urscript(f, obj, keep, trigger, tolerance, T_flange_sensor))
    else:
        keep = waypoints(obj, tolerance)
        _atomic(p, lambda f: _yaml(f, obj, keep, goal=fmt == "ros-goal"))
    return p


def waypoints(tr: JointTrajectory, tolerance: float = TOLERANCE) -> np.ndarray:
    """Indices of the samples a robot program replays: the fewest, found greedily, such that
    linear interpolation in time between consecutive ones stays within ``tolerance`` of
    every sample on every joint; the first and last sample of the trajectory and of each
    segment (pass or move between passes) always among them."""
    t, q, k = np.asarray(tr.t), np.asarray(tr.q), np.asarray(tr.pass_index)
    n = len(t)
    if n <= 2:
        return np.arange(n)
    change = np.flatnonzero(np.diff(k) != 0)
    forced = np.unique(np.concatenate([[0, n - 1], change, change + 1]))

    def fits(i: int, j: int) -> bool:
        if j <= i + 1:
            return True
        s = (t[i + 1 : j] - t[i]) / (t[j] - t[i])
        chord = q[i] + s[:, None] * (q[j] - q[i])
        return bool(np.abs(chord - q[i + 1 : j]).max() <= tolerance)

    keep = [0]
    i = 0
    for limit in forced[1:]:
        while i < limit:
            # the farthest j <= limit whose chord from i fits: doubling, then bisection
            good, step = i + 1, 1
            while good + step <= limit and fits(i, good + step):
                good += step
                step *= 2
            bad = min(good + step, limit + 1)
            while bad - good > 1:
                mid = (good + bad) // 2
                if fits(i, mid):
                    good = mid
                else:
                    bad = mid
            keep.append(good)
            i = good
    return np.asarray(keep)


def _csv(f: IO[str], tr: JointTrajectory) -> None:
    names = (f"{n}_{u}" for n, u in zip(tr.joint_names, tr.units(), strict=True))
    f.write(",".join(["t_s", *names, "pass"]) + "\n")
    for t, q, k in zip(tr.t, tr.q, tr.pass_index, strict=True):
        f.write(f"{float(t)!r}," + ",".join(repr(float(x)) for x in q) + f",{int(k)}\n")


def _json(f: IO[str], tr: JointTrajectory) -> None:
    data = {
        "format": "inspectsdk.JointTrajectory/1",
        "joint_names": list(tr.joint_names),
        "rate_hz": tr.rate_hz,
        "units": {
            "t": "s",
            "joints": list(tr.units()),
            "q": "joint units",
            "qd": "joint units/s",
            "qdd": "joint units/s^2",
            "profile_t": "s",
            "profile_q": "joint units",
            "pass_index": "index, -1 between passes",
            "profile_pass": "index",
        },
        **{
            k: getattr(tr, k).tolist()
            for k in ("t", "q", "qd", "qdd", "pass_index", "profile_t", "profile_q", "profile_pass")
        },
    }
    json.dump(data, f)


def load_trajectory(path: str | os.PathLike[str]) -> JointTrajectory:
    """Read back a trajectory written as JSON."""
    data = json.loads(Path(path).read_text())
    if data.get("format") != "inspectsdk.JointTrajectory/1":
        raise ExportError(str(path), "not an inspectsdk trajectory JSON")
    arr = {
        k: np.asarray(data[k])
        for k in ("t", "q", "qd", "qdd", "pass_index", "profile_t", "profile_q", "profile_pass")
    }
    units = tuple(data.get("units", {}).get("joints", ()))
    return JointTrajectory(
        **arr,
        joint_names=tuple(data["joint_names"]),
        rate_hz=float(data["rate_hz"]),
        joint_units=units,
    )


def _urscript(
    f: IO[str],
    tr: JointTrajectory,
    keep: np.ndarray,
    trigger: Trigger,
    tolerance: float,
    T_flange_sensor: np.ndarray | None,
) -> None:
    """The waypoints replayed by servoj, each over the time to reach it (``tick(q)``: one
    control period; ``step(q, t)``: t seconds), positions to :data:`URSCRIPT_DECIMALS`; the
    trigger's lines at each pass's first and after its last sample."""

    def vec(q: np.ndarray) -> str:
        return "[" + ", ".join(f"{x:.{URSCRIPT_DECIMALS}f}" for x in q) + "]"

    period = 1.0 / tr.rate_hz
    t, q, k = tr.t[keep], tr.q[keep], tr.pass_index[keep]
    f.write("# inspectsdk scan program: move to the start, then the timed motion by servoj\n")
    f.write(
        f"# {len(keep)} waypoints of {len(tr.t)} samples at {tr.rate_hz:g} Hz (joint "
        f"tolerance {tolerance:g}), {tr.duration_s:.3f} s, {len(tr.profile_t)} profiles\n"
    )
    f.write("def inspectsdk_scan():\n")
    f.write("  def tick(q):\n")  # one waypoint, one control period away
    f.write(f"    servoj(q, t={period:.4f}, lookahead_time=0.1, gain=300)\n")
    f.write("  end\n")
    f.write("  def step(q, t):\n")  # one waypoint, t seconds away
    f.write("    servoj(q, t=t, lookahead_time=0.1, gain=300)\n")
    f.write("  end\n")
    if T_flange_sensor is not None:
        f.write(f"  set_tcp({_pose(np.asarray(T_flange_sensor, float))})\n")
    f.write(f"  movej({vec(q[0])}, a=0.5, v=0.25)\n")
    current = -1
    for i in range(len(keep)):
        if k[i] != current:
            if current >= 0:
                for line in trigger.lines(int(current), False):
                    f.write(f"  {line}\n")
            current = int(k[i])
            f.write(f"  # {'pass ' + str(current) if current >= 0 else 'move between passes'}\n")
            if current >= 0:
                for line in trigger.lines(current, True):
                    f.write(f"  {line}\n")
        if i > 0:
            dt = max(float(t[i] - t[i - 1]), period)
            if abs(dt - period) < 1e-9:
                f.write(f"  tick({vec(q[i])})\n")
            else:
                f.write(f"  step({vec(q[i])}, {dt:.4f})\n")
    if current >= 0:
        for line in trigger.lines(current, False):
            f.write(f"  {line}\n")
    f.write("  stopj(2.0)\nend\ninspectsdk_scan()\n")


def _pose(T: np.ndarray) -> str:
    """URScript's p[x, y, z, rx, ry, rz] (rotation vector) of a (4, 4) transform."""
    from scipy.spatial.transform import Rotation

    r = Rotation.from_matrix(T[:3, :3]).as_rotvec()
    return "p[" + ", ".join(f"{x:.6f}" for x in (*T[:3, 3], *r)) + "]"


def _yaml(f: IO[str], tr: JointTrajectory, keep: np.ndarray, goal: bool = False) -> None:
    """``trajectory_msgs/JointTrajectory`` at the waypoints; ``goal``: wrapped as a
    ``control_msgs/FollowJointTrajectory`` goal."""
    pad = "  " if goal else ""
    if goal:
        f.write("# control_msgs/action/FollowJointTrajectory goal\ntrajectory:\n")
    else:
        f.write("# trajectory_msgs/JointTrajectory\n")
    f.write(f"{pad}joint_names:\n")
    for n in tr.joint_names:
        f.write(f"{pad}  - {n}\n")
    f.write(f"{pad}points:\n")
    for t, q, qd, qdd in zip(tr.t[keep], tr.q[keep], tr.qd[keep], tr.qdd[keep], strict=True):
        sec = int(np.floor(t))
        nsec = round((t - sec) * 1e9)
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        f.write(f"{pad}  - positions: [" + ", ".join(repr(float(x)) for x in q) + "]\n")
        f.write(f"{pad}    velocities: [" + ", ".join(repr(float(x)) for x in qd) + "]\n")
        f.write(f"{pad}    accelerations: [" + ", ".join(repr(float(x)) for x in qdd) + "]\n")
        f.write(f"{pad}    time_from_start: {{sec: {sec}, nanosec: {nsec}}}\n")
    if goal:
        f.write("goal_time_tolerance: {sec: 0, nanosec: 100000000}\n")


#: The PLY's vertex properties: (name, PLY type, numpy type, Metrics attribute, column).
PLY_PROPERTIES = (
    ("x", "float", "<f4", "cloud_points", 0),
    ("y", "float", "<f4", "cloud_points", 1),
    ("z", "float", "<f4", "cloud_points", 2),
    ("nx", "float", "<f4", "cloud_normals", 0),
    ("ny", "float", "<f4", "cloud_normals", 1),
    ("nz", "float", "<f4", "cloud_normals", 2),
    ("pass", "ushort", "<u2", "cloud_pass", None),
    ("profile", "uint", "<u4", "cloud_profile", None),
    ("distance_error", "float", "<f4", "cloud_distance_errors_m", None),
    ("orientation_error", "float", "<f4", "cloud_orientation_errors_rad", None),
    ("merged", "uchar", "u1", "cloud_merged", None),
)


def _ply(f: IO[bytes], m: Any) -> None:
    """Binary PLY of a scan's cloud: one vertex per point with :data:`PLY_PROPERTIES`; the
    header's comments give the units, the frame and the cloud's stride."""
    n = len(m.cloud_points)
    stride = int(getattr(m, "cloud_stride", 1))
    which = (
        "every valid point of the scan"
        if stride == 1
        else f"the valid points of every {stride}th ray of each profile (thinned)"
    )
    header = [
        "ply",
        "format binary_little_endian 1.0",
        "comment inspectsdk simulated scan, part frame",
        "comment units: x y z distance_error in m, orientation_error in rad",
        "comment nx ny nz: unit surface normal; pass, profile: indices from 0",
        "comment merged: 1 where the passes' merged cloud keeps the point",
        f"comment stride {stride}: {which}",
        f"element vertex {n}",
        *(f"property {ply} {name}" for name, ply, _, _, _ in PLY_PROPERTIES),
        "end_header",
    ]
    data = np.empty(n, dtype=[(name, typ) for name, _, typ, _, _ in PLY_PROPERTIES])
    for name, _, _, attr, col in PLY_PROPERTIES:
        values = getattr(m, attr)
        data[name] = values if col is None else values[:, col]
    f.write(("\n".join(header) + "\n").encode())
    f.write(data.tobytes())


def _pcd(f: IO[bytes], m: Any) -> None:
    """Binary PCD (v0.7, Point Cloud Library) of a scan's cloud, the fields of
    :data:`PLY_PROPERTIES` (normals as ``normal_x`` ...); a comment gives the units."""
    names = {"nx": "normal_x", "ny": "normal_y", "nz": "normal_z"}
    props = [(names.get(n, n), typ, attr, col) for n, _, typ, attr, col in PLY_PROPERTIES]
    n = len(m.cloud_points)
    kind = {"f": "F", "u": "U", "i": "I"}
    header = [
        "# .PCD v0.7 - inspectsdk simulated scan, part frame; x y z distance_error in m, "
        "orientation_error in rad, normal_*: unit surface normal, pass and profile from 0, "
        "merged: 1 where the passes' merged cloud keeps the point",
        "VERSION 0.7",
        "FIELDS " + " ".join(name for name, *_ in props),
        "SIZE " + " ".join(str(np.dtype(typ).itemsize) for _, typ, _, _ in props),
        "TYPE " + " ".join(kind[np.dtype(typ).kind] for _, typ, _, _ in props),
        "COUNT " + " ".join("1" for _ in props),
        f"WIDTH {n}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {n}",
        "DATA binary",
    ]
    data = np.empty(n, dtype=[(name, typ) for name, typ, _, _ in props])
    for name, _, attr, col in props:
        values = getattr(m, attr)
        data[name] = values if col is None else values[:, col]
    f.write(("\n".join(header) + "\n").encode())
    f.write(data.tobytes())


def _e57(path: Path, m: Any, plan: Any) -> None:
    """E57: one scan per pass, its pose the sensor at the pass's first profile."""
    try:
        import pye57
    except ImportError as exc:
        raise ExportError(str(path), "E57 needs pye57: pip install 'inspectsdk[formats]'") from exc
    from scipy.spatial.transform import Rotation

    from .outputs import atomic_path

    passes = np.unique(m.cloud_pass)
    if plan is not None and len(passes) and int(passes.max()) >= len(plan):
        raise ExportError(str(path), f"the cloud has pass {int(passes.max())}; the plan "
                          f"{len(plan)} passes")  # fmt: skip
    with atomic_path(path) as tmp:
        e57 = pye57.E57(str(tmp), mode="w")
        try:
            for k in passes:
                sel = m.cloud_pass == k
                T = np.eye(4) if plan is None else np.asarray(plan[int(k)].T_part_sensor[0])
                local = (m.cloud_points[sel].astype(np.float64) - T[:3, 3]) @ T[:3, :3]
                rows = m.cloud_profile[sel]
                if rows.size and int(rows.max()) > np.iinfo(np.uint16).max:
                    raise ExportError(str(path), f"pass {k} has more than 65535 profiles")
                x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
                data = {
                    "cartesianX": local[:, 0],
                    "cartesianY": local[:, 1],
                    "cartesianZ": local[:, 2],
                    "rowIndex": rows.astype(np.uint16),
                    "columnIndex": np.zeros(len(rows), np.uint16),
                    "cartesianInvalidState": np.zeros(len(rows), np.int8),  # all valid
                }
                e57.write_scan_raw(
                    data, name=f"pass {k}", rotation=np.array([w, x, y, z]), translation=T[:3, 3]
                )
        finally:
            e57.close()
