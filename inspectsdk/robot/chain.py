"""A robot's serial chain for collision checking: its joints, the pose of every link at many
joint configurations at once, and the links' collision shapes (URDF ``<collision>``)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Shape kinds: "box" (size: x, y, z), "sphere" (radius), "cylinder" (radius, length along z),
#: "capsule" (radius, length of its segment along z), "mesh" (checked as its convex hull).
SHAPE_KINDS = ("box", "sphere", "cylinder", "capsule", "mesh")


@dataclass(frozen=True)
class Shape:
    """A collision shape fixed to a link.

    Attributes:
        link: The link it moves with.
        kind: One of :data:`SHAPE_KINDS`.
        size: Its dimensions [m] (see :data:`SHAPE_KINDS`); empty for a mesh.
        origin: (4, 4) its pose in the link frame.
        vertices: (k, 3) a mesh's vertices in its own frame [m] (None for a primitive): the
            vertices of its convex hull, the shape the collision checks bound it by.
        name: How reports name it (the link's name, or the link's name and an index).
        surface: A mesh's own triangles, (vertices (v, 3) [m], faces (f, 3)) in its own
            frame, where the description gives them (None: the hull is the shape). The arm's
            check against itself asks them where two hulls meet.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray
    vertices: np.ndarray | None = None
    name: str = ""
    surface: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in SHAPE_KINDS:
            raise ValueError(f"shape kind {self.kind!r}: use one of {', '.join(SHAPE_KINDS)}")
        if not self.name:
            object.__setattr__(self, "name", self.link)

    @property
    def radius_m(self) -> float:
        """The radius of a sphere about the shape's origin that holds it [m]."""
        s = self.size
        if self.kind == "box":
            return 0.5 * math.sqrt(sum(x * x for x in s))
        if self.kind == "sphere":
            return s[0]
        if self.kind in ("cylinder", "capsule"):
            return math.hypot(s[0], s[1] / 2) if self.kind == "cylinder" else s[0] + s[1] / 2
        assert self.vertices is not None
        return float(np.linalg.norm(self.vertices, axis=1).max())


def lowest_z(
    kind: str, size: tuple[float, ...], vertices: np.ndarray | None, Ts: np.ndarray
) -> np.ndarray:
    """(n,) the lowest z of a shape at poses Ts (n, 4, 4)."""
    z, R = Ts[:, 2, 3], Ts[:, 2, :3]  # R: the base z axis in the shape's frame
    if kind == "sphere":
        return z - size[0]
    if kind == "box":
        return z - np.abs(R) @ (0.5 * np.asarray(size, float))
    if kind in ("cylinder", "capsule"):
        r, length = size
        a = np.abs(R[:, 2])
        side = np.sqrt(np.clip(1 - a * a, 0.0, 1.0)) if kind == "cylinder" else 1.0
        return z - a * length / 2 - r * side
    assert vertices is not None
    return z + (R @ vertices.T).min(axis=1)


@dataclass(frozen=True)
class Joint:
    """One joint of the chain: its fixed origin in the parent link, then its motion."""

    name: str
    kind: str  # "revolute", "continuous", "prismatic" or "fixed"
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class Chain:
    """The serial chain from a robot's base link to its flange, with the links' collision
    shapes. Link poses come for many configurations at once (:meth:`link_poses`).

    Attributes:
        joints: Base to flange, fixed joints included.
        shapes: Collision shapes of the chain's links.
        base: The base link.
    """

    joints: tuple[Joint, ...]
    shapes: tuple[Shape, ...] = ()
    base: str = "base"
    _q_index: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        idx, k = [], 0
        for j in self.joints:
            idx.append(-1 if j.kind == "fixed" else k)
            k += j.kind != "fixed"
        object.__setattr__(self, "_q_index", tuple(idx))

    @property
    def links(self) -> tuple[str, ...]:
        """The chain's links, base first."""
        return (self.base, *(j.child for j in self.joints))

    @property
    def dof(self) -> int:
        return sum(j.kind != "fixed" for j in self.joints)

    def lowest_z(self, q: np.ndarray) -> np.ndarray:
        """(n,) the lowest point [m, base z] of the shapes of every link but the base at
        joint positions q (n, dof); +inf where the chain has no such shape."""
        poses = self.link_poses(q)
        links = self.links
        out = np.full(len(poses), np.inf)
        for s in self.shapes:
            if s.link != self.base:
                Ts = poses[:, links.index(s.link)] @ s.origin
                out = np.minimum(out, lowest_z(s.kind, s.size, s.vertices, Ts))
        return out

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """(n, len(links), 4, 4) T_base_link of every link at joint positions q (n, dof)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = len(q)
        out = np.empty((n, len(self.joints) + 1, 4, 4))
        out[:, 0] = np.eye(4)
        T = np.broadcast_to(np.eye(4), (n, 4, 4))
        for i, (j, k) in enumerate(zip(self.joints, self._q_index, strict=True)):
            T = T @ j.origin
            if k >= 0:
                T = T @ _motion(j, q[:, k])
            out[:, i + 1] = T
        return out

    def flange(self, q: np.ndarray) -> np.ndarray:
        """(n, 4, 4) T_base_flange at joint positions q (n, dof)."""
        return self.link_poses(q)[:, -1]

    def jacobian(self, q: np.ndarray, point: np.ndarray | None = None) -> np.ndarray:
        """(n, 6, dof) the geometric Jacobian (linear velocity; angular velocity) in the base
        frame of a point fixed to the flange, ``point`` (3,) in the flange frame (its origin
        by default), at joint positions q (n, dof)."""
        poses = self.link_poses(q)
        n = len(poses)
        p_e = poses[:, -1, :3, 3]
        if point is not None:
            p_e = p_e + poses[:, -1, :3, :3] @ np.asarray(point, float)
        J = np.zeros((n, 6, self.dof))
        for i, (j, k) in enumerate(zip(self.joints, self._q_index, strict=True)):
            if k < 0:
                continue
            a = poses[:, i + 1, :3, :3] @ j.axis
            if j.kind == "prismatic":
                J[:, :3, k] = a
            else:
                J[:, :3, k] = np.cross(a, p_e - poses[:, i + 1, :3, 3])
                J[:, 3:, k] = a
        return J

    def lever_arms(self, extra: dict[str, float] | None = None) -> dict[str, np.ndarray]:
        """Per link with shapes, (dof,) bounds on how far a point of its shapes moves per
        unit of each joint: for a revolute joint the distance from that joint to the farthest
        point (the chain's lengths in between plus the shape's radius), for a prismatic one 1.
        ``extra`` adds a radius per link (a shape attached later). Joints after the link give
        0. A path whose joint steps are dq moves the link's points by at most
        ``lever_arms · |dq|``."""
        radius: dict[str, float] = {}
        for s in self.shapes:
            r = float(np.linalg.norm(s.origin[:3, 3])) + s.radius_m
            radius[s.link] = max(radius.get(s.link, 0.0), r)
        for link, r in (extra or {}).items():
            radius[link] = max(radius.get(link, 0.0), r)
        lengths = [float(np.linalg.norm(j.origin[:3, 3])) for j in self.joints]
        out = {}
        for link, r in radius.items():
            i_link = self.links.index(link)  # poses index: joint i_link-1 moves this link
            arms = np.zeros(self.dof)
            for i, (j, k) in enumerate(zip(self.joints, self._q_index, strict=True)):
                if k < 0 or i >= i_link:
                    continue
                if j.kind == "prismatic":
                    arms[k] = 1.0
                else:  # from joint i's origin to the link's origin, then the shape's radius
                    arms[k] = sum(lengths[i + 1 : i_link]) + r
            out[link] = arms
        return out

    @classmethod
    def from_urdf(
        cls, path: str | Path, base: str, flange: str, root: ET.Element | None = None
    ) -> Chain:
        """The chain base → flange of a URDF with its links' ``<collision>`` shapes (box,
        sphere, cylinder, and meshes that trimesh reads, as their convex hulls; a
        ``package://NAME/`` path is found under the nearest folder called NAME above the
        URDF). ``root``: the URDF's XML root, where the caller has parsed it already."""
        path = Path(path)
        root = ET.parse(path).getroot() if root is None else root
        elems = joint_elements(root, base, flange)
        if elems is None:
            raise ValueError(f"{flange!r} is not below {base!r} in {path.name}")
        joints = []
        for j in elems:
            axis = j.find("axis")
            a = np.array([1.0, 0.0, 0.0]) if axis is None else _floats(axis.get("xyz"), 3)
            joints.append(
                Joint(
                    str(j.get("name")),
                    str(j.get("type")),
                    str(j.find("parent").get("link")),  # type: ignore[union-attr]
                    str(j.find("child").get("link")),  # type: ignore[union-attr]
                    _origin(j.find("origin")),
                    a / np.linalg.norm(a),
                )
            )
        chain_links = {base, *(j.child for j in joints)}
        shapes = []
        for lk in root.findall("link"):
            name = str(lk.get("name"))
            if name not in chain_links:
                continue
            cols = lk.findall("collision")
            for i, c in enumerate(cols):
                label = name if len(cols) == 1 else f"{name}[{i}]"
                shapes.append(_shape(name, label, c, path))
        return cls(tuple(joints), tuple(shapes), base)


def joint_elements(root: ET.Element, base: str, flange: str) -> list[ET.Element] | None:
    """A URDF's ``<joint>`` elements from ``base`` to ``flange``, in order; None where the
    flange is not below the base."""
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    elems = []
    link = flange
    while link != base:
        j = by_child.get(link)
        if j is None:
            return None
        elems.append(j)
        link = str(j.find("parent").get("link"))  # type: ignore[union-attr]
    return elems[::-1]


def _motion(j: Joint, q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) the joint's motion at positions q (n,)."""
    M = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
    if j.kind == "prismatic":
        M[:, :3, 3] = q[:, None] * j.axis
        return M
    x, y, z = j.axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    M[:, :3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    return M


def _floats(text: str | None, n: int) -> np.ndarray:
    v = np.array([float(x) for x in (text or "").split()] or [0.0] * n)
    if v.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return v


def _origin(el: ET.Element | None) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    if el is None:
        return T
    T[:3, :3] = Rotation.from_euler("xyz", _floats(el.get("rpy"), 3)).as_matrix()
    T[:3, 3] = _floats(el.get("xyz"), 3)
    return T


def _shape(link: str, label: str, el: ET.Element, urdf: Path) -> Shape:
    origin = _origin(el.find("origin"))
    geom = el.find("geometry")
    g = None if geom is None else next(iter(geom), None)
    if g is None:
        raise ValueError(f"{urdf.name}: link {link!r} has a <collision> without a geometry")
    if g.tag == "box":
        return Shape(link, "box", tuple(_floats(g.get("size"), 3)), origin, name=label)
    if g.tag == "sphere":
        return Shape(link, "sphere", (float(g.get("radius", "nan")),), origin, name=label)
    if g.tag in ("cylinder", "capsule"):
        size = (float(g.get("radius", "nan")), float(g.get("length", "nan")))
        return Shape(link, g.tag, size, origin, name=label)
    if g.tag == "mesh":
        import trimesh

        mesh = trimesh.load(_resolve(str(g.get("filename")), urdf), force="mesh")
        scale = _floats(g.get("scale"), 3) if g.get("scale") else np.ones(3)
        v = np.asarray(mesh.vertices, dtype=np.float64) * scale  # type: ignore[attr-defined]
        faces = np.asarray(mesh.faces, np.int64)  # type: ignore[attr-defined]
        hull = trimesh.Trimesh(v).convex_hull
        surface = (v, faces) if len(faces) else None
        return Shape(link, "mesh", (), origin, np.asarray(hull.vertices, float), label, surface)
    raise ValueError(f"{urdf.name}: link {link!r}: collision geometry <{g.tag}> is not supported")


def _resolve(filename: str, urdf: Path) -> Path:
    """A URDF mesh path: ``package://NAME/rest`` under the nearest folder NAME above the
    URDF, ``file://`` or a path relative to the URDF."""
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        for parent in urdf.resolve().parents:
            if parent.name == pkg:
                return parent / rest
        raise FileNotFoundError(f"{urdf.name}: no folder {pkg!r} above it for {filename}")
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    return urdf.parent / filename
