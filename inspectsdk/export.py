"""Write timed trajectories (CSV, JSON, URScript, ROS JointTrajectory YAML) and scans (PLY).

Every file is written to a temporary file beside the target and then renamed: a failure
never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import SubjectError
from .outputs import atomic_write as _atomic
from .timing import JointTrajectory

FORMATS = ("csv", "json", "urscript", "yaml", "ply")


class ExportError(SubjectError, ValueError):
    """A trajectory or scan cannot be written in a format."""

    label, subject_attr = "Export", "path"


def export(obj: Any, path: str | os.PathLike[str], format: str | None = None) -> Path:
    """Write a :class:`JointTrajectory` (csv, json, urscript, yaml) or a scan's
    :class:`~inspectsdk.metrics.Metrics` (ply). ``format`` defaults to the file suffix."""
    p = Path(path)
    fmt = (format or {".script": "urscript", ".yml": "yaml"}.get(p.suffix, p.suffix[1:])).lower()
    if fmt not in FORMATS:
        raise ExportError(str(p), f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if fmt == "ply":
        if not hasattr(obj, "cloud_points"):
            raise ExportError(str(p), "ply needs the Metrics of a scan (evaluate's result)")
        _atomic(p, lambda f: _ply(f, obj), True)
        return p
    if not isinstance(obj, JointTrajectory):
        raise ExportError(str(p), f"{fmt} needs a JointTrajectory, got {type(obj).__name__}")
    if not (np.isfinite(obj.q).all() and np.isfinite(obj.t).all()):
        raise ExportError(str(p), "the trajectory holds NaN")
    writer = {"csv": _csv, "json": _json, "urscript": _urscript, "yaml": _yaml}[fmt]
    _atomic(p, lambda f: writer(f, obj))
    return p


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


def _urscript(f: IO[str], tr: JointTrajectory) -> None:
    dt = 1.0 / tr.rate_hz

    def vec(q: np.ndarray) -> str:
        return "[" + ", ".join(f"{x:.6f}" for x in q) + "]"

    f.write("# inspectsdk scan program: move to the start, then the timed motion by servoj\n")
    f.write(
        f"# {len(tr.t)} samples at {tr.rate_hz:g} Hz, {tr.duration_s:.3f} s, "
        f"{len(tr.profile_t)} profiles\n"
    )
    f.write("def inspectsdk_scan():\n")
    f.write(f"  movej({vec(tr.q[0])}, a=0.5, v=0.25)\n")
    prev = -2
    for q, k in zip(tr.q, tr.pass_index, strict=True):
        if k != prev:
            f.write(f"  # {'pass ' + str(int(k)) if k >= 0 else 'move between passes'}\n")
            prev = int(k)
        f.write(f"  servoj({vec(q)}, t={dt:.4f}, lookahead_time=0.1, gain=300)\n")
    f.write("  stopj(2.0)\nend\ninspectsdk_scan()\n")


def _yaml(f: IO[str], tr: JointTrajectory) -> None:
    f.write("# trajectory_msgs/JointTrajectory\njoint_names:\n")
    for n in tr.joint_names:
        f.write(f"  - {n}\n")
    f.write("points:\n")
    for t, q, qd, qdd in zip(tr.t, tr.q, tr.qd, tr.qdd, strict=True):
        sec = int(np.floor(t))
        nsec = round((t - sec) * 1e9)
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        f.write("  - positions: [" + ", ".join(repr(float(x)) for x in q) + "]\n")
        f.write("    velocities: [" + ", ".join(repr(float(x)) for x in qd) + "]\n")
        f.write("    accelerations: [" + ", ".join(repr(float(x)) for x in qdd) + "]\n")
        f.write(f"    time_from_start: {{sec: {sec}, nanosec: {nsec}}}\n")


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
