"""coal geometry for the collision checks, and conservative advancement along a path.

coal (Pinocchio's collision library) gives the distance between two shapes, negative when
they overlap. :func:`advance` walks a sequence of poses and asks for a distance only where
the motion since the last query could have used up the clearance found there."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def coal():
    try:
        import coal as _coal
    except ImportError as exc:  # pragma: no cover - coal is a dependency of inspectsdk[robot]
        raise ImportError(
            "collision checking needs coal: pip install 'inspectsdk[robot]' -c constraints.txt"
        ) from exc
    return _coal


def mesh(vertices: np.ndarray, faces: np.ndarray):
    """A coal BVH (OBBRSS) of a triangle mesh. Its distance to a shape is the distance to its
    triangles: a shape wholly inside a closed mesh is not an overlap (the collision check
    tests that apart)."""
    c = coal()
    m = c.BVHModelOBBRSS()
    m.beginModel(len(faces), len(vertices))
    m.addVertices(np.ascontiguousarray(vertices, dtype=float))
    m.addTriangles(np.ascontiguousarray(faces, dtype=np.int32))
    m.endModel()
    return m


def hull(vertices: np.ndarray):
    """The convex hull of the vertices, a trimesh (the shape :func:`convex` builds)."""
    import trimesh

    return trimesh.Trimesh(np.asarray(vertices, float)).convex_hull


def convex(vertices: np.ndarray):
    """A coal convex shape: the convex hull of the vertices."""
    h = hull(vertices)
    m = mesh(h.vertices, h.faces)
    m.buildConvexRepresentation(False)
    return m.convex


def smallest_piece(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The smallest, over a mesh's connected pieces, of the longest side of the piece's
    bounding box [m]: a convex shape narrower than this cannot hold a whole piece."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v, f = np.asarray(vertices, float), np.asarray(faces)
    if len(f) == 0:
        return float("inf")
    n = len(v)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(e), np.int8), (e[:, 0], e[:, 1])), shape=(n, n))
    k, label = connected_components(graph, directed=False)
    used = np.unique(f.ravel())
    lo, hi = np.full((k, 3), np.inf), np.full((k, 3), -np.inf)
    np.minimum.at(lo, label[used], v[used])
    np.maximum.at(hi, label[used], v[used])
    pieces = np.isfinite(lo[:, 0])
    return float((hi - lo)[pieces].max(axis=1).min())


def primitive(kind: str, size: tuple[float, ...], vertices: np.ndarray | None = None):
    """A coal shape of :class:`~inspectsdk.robot.chain.Shape`'s kind and size (centred on
    its frame; a cylinder's or capsule's axis along z)."""
    c = coal()
    if kind == "box":
        return c.Box(*size)
    if kind == "sphere":
        return c.Sphere(size[0])
    if kind == "cylinder":
        return c.Cylinder(size[0], size[1])
    if kind == "capsule":
        return c.Capsule(size[0], size[1])
    assert vertices is not None
    return convex(vertices)


def halfspace_below(z: float):
    """The half-space z' <= z (a table top at height z)."""
    return coal().Halfspace(np.array([0.0, 0.0, 1.0]), float(z))


class Distance:
    """Distances from one moving shape to one fixed obstacle: ``d(T)`` for the shape at
    pose T (4, 4) in the obstacle's frame [m]; negative: they overlap by that much.

    ``surface``: a BVH of a convex shape's boundary triangles, asked first. Where no piece
    of the obstacle lies wholly inside the shape (the caller's to know), the distance
    between the two surfaces is the shape's own while they do not touch, and far cheaper
    to find for a long shape beside a large mesh: the shape's own query bounds it by one
    box at every node of the mesh's tree, the surface's by its own tree. Where the
    surfaces touch, the shape's own query gives the depth. ``shape``, ``obstacle``: the two
    coal geometries.

    ``fine``: where the shape is a mesh's convex hull, the mesh's own BVH, asked where the
    hull comes nearer than ``fine_below`` [m] (the same condition as ``surface``: no piece
    of the obstacle fits inside the hull): the mesh's distance, or :data:`CROSSING_M`
    where its triangles meet the obstacle's."""

    def __init__(self, shape, obstacle, surface=None, fine=None, fine_below: float = 0.0):
        c = coal()
        self.shape, self.obstacle, self._surface = shape, obstacle, surface
        self._fine, self._fine_below = fine, float(fine_below)
        self._req, self._res = c.DistanceRequest(), c.DistanceResult()
        self._eye = c.Transform3s()
        self._tf = c.Transform3s
        self._distance = c.distance

    def __call__(self, T: np.ndarray) -> float:
        tf = self._tf(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))
        d = self._coarse(tf)
        if self._fine is None or d >= self._fine_below:
            return d
        self._res.clear()
        args = (self._fine, tf, self.obstacle, self._eye, self._req, self._res)
        s = float(self._distance(*args))
        return s if s > 0 else CROSSING_M

    def _coarse(self, tf) -> float:
        if self._surface is not None:
            self._res.clear()
            args = (self._surface, tf, self.obstacle, self._eye, self._req, self._res)
            d = float(self._distance(*args))
            if d > 0:
                return d
        self._res.clear()
        args = (self.shape, tf, self.obstacle, self._eye, self._req, self._res)
        return float(self._distance(*args))


#: The distance :class:`Refined` gives two meshes whose triangles cross [m]: an overlap of
#: a depth not known (coal gives a depth between two convex shapes only).
CROSSING_M = -1e-6


def winding(triangles: np.ndarray, point: np.ndarray) -> float:
    """The winding number of triangles (m, 3, 3) about a point (3,): 1 inside a closed mesh
    wound outward, 0 outside, about 0.5 on the far side of a hole's rim (Van Oosterom and
    Strackee's solid angle, summed)."""
    a, b, c = (triangles - point).transpose(1, 0, 2)
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    dot = np.einsum("ij,ij->i", a, b), np.einsum("ij,ij->i", b, c), np.einsum("ij,ij->i", c, a)
    den = la * lb * lc + dot[0] * lc + dot[1] * la + dot[2] * lb
    return float(np.arctan2(det, den).sum() / (2 * np.pi))


class Solid:
    """One of the robot's shapes for :class:`Refined`: its coal shape (a mesh's convex hull,
    or a primitive), and where it stands for a mesh, the mesh's own triangles (a BVH), a
    point of it and whether a point lies inside it (:func:`winding`)."""

    def __init__(self, shape, surface: tuple[np.ndarray, np.ndarray] | None = None):
        self.shape = shape
        self.triangles = None
        if surface is None:
            self.fine, self.point = shape, np.zeros(3)  # a primitive: centred on its frame
        else:
            v, f = np.asarray(surface[0], float), np.asarray(surface[1])
            self.fine, self.point, self.triangles = mesh(v, f), v[f[0, 0]], v[f]

    def inside(self, p: np.ndarray) -> bool:
        """Whether point p (3,), in the shape's frame, lies inside it."""
        if self.triangles is not None:
            return abs(winding(self.triangles, p)) > 0.5
        return Distance(self.shape, coal().Sphere(1e-9))(_translation(p)) < 0


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = -np.asarray(p, float)  # the shape in a frame at p
    return T


class Refined:
    """Distances between two of the robot's shapes, ``d(T)`` for ``a`` at pose T (4, 4) in
    ``b``'s frame [m]: their coal shapes' where those keep apart (a mesh's convex hull
    holds the mesh: a lower bound); where those meet and one of them is a mesh, the
    meshes' own (:class:`Solid`): their triangles' distance, negative by that much where
    one lies wholly inside the other, and :data:`CROSSING_M` where their triangles meet
    (beside a primitive: where a triangle of the mesh touches or enters it)."""

    def __init__(self, a: Solid, b: Solid):
        self.a, self.b = a, b
        self._coarse = Distance(a.shape, b.shape)
        fine = a.triangles is not None or b.triangles is not None
        self._fine = Distance(a.fine, b.fine) if fine else None

    def __call__(self, T: np.ndarray) -> float:
        d = self._coarse(T)
        if d > 0 or self._fine is None:
            return d
        s = self._fine(T)
        if s <= 0:
            return CROSSING_M
        R, t = T[:3, :3], T[:3, 3]
        if self.b.inside(R @ self.a.point + t) or self.a.inside(R.T @ (self.b.point - t)):
            return -s
        return s


class Within:
    """Whether one moving shape comes within a distance of one fixed obstacle:
    ``w(T, d)`` for the shape at pose T (4, 4) in the obstacle's frame, d [m] (coal's
    collision test with a security margin: far cheaper than the distance itself)."""

    def __init__(self, shape, obstacle):
        c = coal()
        self._shape, self._obstacle = shape, obstacle
        self._req, self._res = c.CollisionRequest(), c.CollisionResult()
        self._req.enable_contact = False
        self._eye = c.Transform3s()
        self._tf = c.Transform3s
        self._collide = c.collide

    def __call__(self, T: np.ndarray, d: float) -> bool:
        self._res.clear()
        self._req.security_margin = float(d)
        tf = self._tf(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))
        args = (self._shape, tf, self._obstacle, self._eye, self._req, self._res)
        return bool(self._collide(*args))


def surface_points(
    vertices: np.ndarray, faces: np.ndarray, max_edge_m: float
) -> tuple[np.ndarray, float]:
    """(points (p, 3), slack [m]): a mesh's vertices and a barycentric grid on each face
    longer than ``max_edge_m``, and how far a point of a face can lie from the nearest of
    them (the longest edge left, or the grid's, over √3)."""
    v, f = np.asarray(vertices, float), np.asarray(faces)
    tri = v[f]
    edges = tri[:, [1, 2, 0]] - tri
    longest = np.sqrt(np.einsum("fkd,fkd->fk", edges, edges).max(axis=1, initial=0.0))
    steps = np.ceil(longest / max_edge_m).astype(int)
    points = [v]
    for n in np.unique(steps[longest > max_edge_m]):
        t = tri[steps == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = i[keep] / n, j[keep] / n
        w = np.column_stack([1 - a - b, a, b])  # barycentric grid, edges <= max_edge
        points.append(np.einsum("pk,fkd->fpd", w, t).reshape(-1, 3))
    short = longest[longest <= max_edge_m]
    slack = max(float(short.max(initial=0.0)), max_edge_m if len(points) > 1 else 0.0)
    return np.concatenate(points), slack / np.sqrt(3.0)


class SurfaceBound:
    """Cheap lower bounds on the distance from spheres to a mesh's surface: the distance from
    a sphere's centre to the nearest of the surface's points (its vertices, and a grid on each
    face longer than ``max_edge_m``; a KD-tree), less how far a point of a face can lie from
    the nearest of them (at most max_edge/√3), less the radius. Beyond ``reach_m`` from the
    surface the bound is ``reach_m`` less the radius."""

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        max_edge_m: float = 0.01,
        reach_m: float = 0.2,
        pool=None,
    ):
        """``pool``: an executor to build the KD-tree on (it lets the interpreter go, so
        other work goes on beside it); :meth:`wait` for it, or the first bound asked does."""
        from scipy.spatial import cKDTree

        points, self.slack_m = surface_points(vertices, faces, max_edge_m)
        self.reach_m = float(reach_m)
        self._building = None if pool is None else pool.submit(cKDTree, points)
        self._tree = cKDTree(points) if pool is None else None

    def wait(self) -> SurfaceBound:
        """The bound, its KD-tree built."""
        if self._building is not None:
            self._tree, self._building = self._building.result(), None
        return self

    def tree(self):
        """The KD-tree of the surface's points."""
        return self.wait()._tree

    def __call__(self, centres: np.ndarray, radius: float) -> np.ndarray:
        """(n,) lower bounds on the distance from spheres (n, 3) of this radius [m]."""
        far = self.reach_m + self.slack_m
        d = self.tree().query(centres, distance_upper_bound=far)[0]
        return np.minimum(d, far) - self.slack_m - radius


def advance(
    distance: Callable[[int], float],
    travel: np.ndarray,
    margin_m: float,
    every: bool = False,
    hit_stride: int = 1,
) -> tuple[float, list[tuple[int, float]]]:
    """Conservative advancement along n poses.

    Args:
        distance: i → the clearance at pose i [m].
        travel: (n,) a bound on how far any point of the moving shape has moved from pose 0
            to pose i along the path [m] (non-decreasing).
        margin_m: Clearance below this is a hit.
        hit_stride: Inside a hit, query at most every this many poses; the poses between
            are counted hits (on the safe side: the run's end is known to this many poses).

    From a pose of clearance d the shape cannot cross the margin before it has moved
    the difference of d and the margin, so the poses up to there need no query: they are
    clear when d is above the margin, hits (at most d plus the motion, the value recorded)
    when it is below. ``every``: query every pose (the smallest clearance is then the exact
    minimum over the poses; otherwise it is the smallest at the poses queried, and every
    other pose is certified at least ``margin_m`` clear). Returns (the smallest clearance
    found, (pose, clearance) of every pose closer than the margin).
    """
    n = len(travel)
    i, best = 0, np.inf
    hits: list[tuple[int, float]] = []
    while i < n:
        d = distance(i)
        best = min(best, d)
        if every:
            if d < margin_m:
                hits.append((i, d))
            i += 1
            continue
        # the poses reached before the shape has moved |d - margin| stay on this side of
        # the margin: clear (d > margin) or hits (d < margin) like pose i
        j = int(np.searchsorted(travel, travel[i] + abs(d - margin_m), side="right")) - 1
        j = min(j, n - 1)
        if d < margin_m:
            j = min(max(j, i + hit_stride - 1), n - 1)
            hits.extend((k, d + float(travel[k] - travel[i])) for k in range(i, j + 1))
            i = j + 1
            continue
        if j >= n - 1:
            break
        i = max(i + 1, j)
    return float(best), hits


def turns(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """(n,) the angle of each rotation from R_a (n, 3, 3) to R_b (n, 3, 3) [rad]."""
    R = np.einsum("nji,njk->nik", R_a, R_b)
    return np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0))


def covered_bound(
    surface: SurfaceBound,
    T: np.ndarray,
    sphere: tuple[np.ndarray, float],
    cover: tuple[np.ndarray, float],
    near_m: float,
) -> float:
    """A lower bound on the clearance of a shape at pose T (4, 4) to a surface: from its
    bounding ``sphere`` (centre, radius), and where that comes within ``near_m``, from the
    spheres that ``cover`` it (centres, radius), all in the shape's frame."""
    (c0, r0), (centres, r) = sphere, cover
    b = float(surface((T[:3, :3] @ c0 + T[:3, 3])[None], r0)[0])
    if b < near_m:
        b = max(b, float(surface(centres @ T[:3, :3].T + T[:3, 3], r).min()))
    return b


def sphere(centres: np.ndarray, radius: float) -> tuple[np.ndarray, float]:
    """A sphere that holds the spheres of a cover: (centre (3,), radius)."""
    c = 0.5 * (centres.min(axis=0) + centres.max(axis=0))
    return c, float(np.linalg.norm(centres - c, axis=1).max()) + radius


def cover(kind: str, size: tuple[float, ...], vertices: np.ndarray | None):
    """(centres (m, 3) in the shape's frame, radius): spheres that hold the shape, about as
    fine as its smallest dimension."""
    if kind == "sphere":
        return np.zeros((1, 3)), size[0]
    if kind in ("cylinder", "capsule"):
        r, length = size
        n = max(1, int(np.ceil(length / (2 * r))))
        z = (
            np.linspace(-length / 2, length / 2, n + 1)
            if kind == "capsule"
            else ((np.arange(n) + 0.5) / n - 0.5) * length
        )
        rad = float(np.hypot(r, length / (2 * n)))
        return np.column_stack([np.zeros_like(z), np.zeros_like(z), z]), rad
    if kind == "box":
        ext, T = np.asarray(size, float), np.eye(4)
    else:  # a mesh: a box along its principal axes
        assert vertices is not None
        v = np.asarray(vertices, float)
        principal = np.linalg.eigh(np.cov((v - v.mean(axis=0)).T))[1]
        local = v @ principal
        lo, hi = local.min(axis=0), local.max(axis=0)
        ext, T = hi - lo, np.eye(4)
        T[:3, :3], T[:3, 3] = principal, principal @ (0.5 * (lo + hi))
    n = np.maximum(1, np.ceil(ext / max(ext.min(), 1e-3)).astype(int))
    cell = ext / n
    axes = [(np.arange(k) + 0.5) * c - e / 2 for k, c, e in zip(n, cell, ext, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid @ T[:3, :3].T + T[:3, 3], 0.5 * float(np.linalg.norm(cell))


class HousingCheck:
    """Whether the sensor housing (:attr:`SensorSpec.housing_box`) keeps a margin from a part
    at sensor poses: coal's collision test with that margin (:class:`Within`), far cheaper
    than the distance; :attr:`exact` gives the distance."""

    def __init__(self, part, sensor):
        size, self.T_sensor_box = sensor.housing_box
        self.exact = Distance(primitive("box", size), mesh(part.vertices, part.faces))
        self.within = Within(self.exact.shape, self.exact.obstacle)

    def clear(self, T_part_sensor: np.ndarray, margin_m: float) -> np.ndarray:
        """(k,) at each of the poses (k, 4, 4): the housing keeps ``margin_m`` from the part."""
        Ts = np.asarray(T_part_sensor, float) @ self.T_sensor_box
        return np.array([not self.within(T, margin_m) for T in Ts], bool)


def housing_hit(
    part,
    T_part_sensor: np.ndarray,
    sensor,
    margin_m: float,
    check: HousingCheck | None = None,
) -> int | None:
    """The first of sensor poses (n, 4, 4) in the part frame at which the sensor housing
    comes closer than ``margin_m`` to the part; None where it keeps the margin at every
    pose. ``check``: the part's :class:`HousingCheck` (built here by default)."""
    T = np.asarray(T_part_sensor, dtype=float)
    if len(T) == 0:
        return None
    check = HousingCheck(part, sensor) if check is None else check
    hit = np.flatnonzero(~check.clear(T, margin_m))
    return int(hit[0]) if hit.size else None
