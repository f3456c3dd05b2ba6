"""Collision checking: the robot's links and the sensor housing against the part, the table and
a fixture, along joint paths or timed trajectories, with a clearance margin (coal).

    report = check_collisions(robot, traj, part, T_base_part)
    report.ok, report.hits, report.clearance_m

Between the poses it queries, the check is conservative: a link whose clearance is d cannot
come within the margin before some point of it has moved d − margin, and a bound on that
motion (joint steps times lever arms) says which poses need no query. Near an obstacle every
pose is queried, and the motion between two poses of a sampled trajectory (a step of a few
mm) is taken as safe when both are.
"""

from __future__ import annotations

import itertools
import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from . import _coal
from ._parallel import parallel_map, workers_for
from .errors import SubjectError
from .robot.chain import lowest_z as _lowest
from .sensor import SensorSpec
from .simulate import check_poses

# Robots, joint paths and timed trajectories are taken by their attributes: the robot and
# timing layers call this module (``Robot.solve(part=)``, ``time_parameterize(part=)``).
Robot = Any  # inspectsdk.robot.Robot: .description (with .chain)
JointPaths = Any  # inspectsdk.robot.JointPaths: .paths, .T_base_part, .T_flange_sensor
JointTrajectory = Any  # inspectsdk.timing.JointTrajectory: .t, .q, .pass_index


def _is_joint_paths(x: Any) -> bool:
    return hasattr(x, "paths") and hasattr(x, "T_base_part")


def _is_trajectory(x: Any) -> bool:
    return all(hasattr(x, a) for a in ("t", "q", "pass_index"))


#: The default clearance margin [m]: closer than this is a hit.
MARGIN_M = 0.01
#: Poses whose bounding-sphere bound is within this of the margin get the finer bound [m].
NEAR_M = 0.05
#: Beyond the margin plus NEAR_M from a mesh of more triangles than this, a pass's clearance
#: is reported as the bound the check found, not refined to the exact distance.
LARGE_FACES = 50_000
#: Inside a hit, the check queries every this many poses and counts the poses between as
#: hits: a hit's end is known to this many poses, on the safe side.
HIT_STRIDE = 25
HOUSING = "sensor housing"
#: The margin of the arm against itself [m]: none, as for self-collision in MoveIt; its
#: links' shapes are a few mm larger than the arm, and its kinematics exact (no placement
#: to allow for, as a part's): shapes that overlap are a hit.
SELF_MARGIN_M = 0.0


class CollisionError(SubjectError, ValueError):
    """A collision check cannot be run (no collision geometry, a bad argument)."""

    label, subject_attr = "Collision check", "subject"


@dataclass(frozen=True)
class Hit:
    """A run of consecutive poses at which a shape comes closer than the margin to an obstacle.

    Attributes:
        pass_index: The pass (-1: a move between passes).
        first, last: The run's first and last pose: profile indices along the pass for joint
            paths, sample indices of the trajectory for a timed one. The end may reach up to
            :data:`HIT_STRIDE` poses past the last pose that truly hits (on the safe side;
            ``every_pose=True``: exact).
        time_s: The trajectory's time at ``first`` (None for joint paths).
        shape: The robot's shape (its link's name) or "sensor housing".
        obstacle: "part", "table", "fixture", or another of the robot's shapes (the arm
            against itself: a link's name, as ``shape``).
        distance_m: The smallest clearance found in the run [m], an upper bound on the
            true smallest (poses inside a run are certified hits without a query each);
            negative: they overlap by at least that much (two of the arm's meshes whose
            triangles meet: :data:`~inspectsdk._coal.CROSSING_M`, a depth not known).
    """

    pass_index: int
    first: int
    last: int
    time_s: float | None
    shape: str
    obstacle: str
    distance_m: float

    def __str__(self) -> str:
        where = "move between passes" if self.pass_index < 0 else f"pass {self.pass_index}"
        at = f"poses {self.first}-{self.last}" if self.last > self.first else f"pose {self.first}"
        t = "" if self.time_s is None else f" (t = {self.time_s:.2f} s)"
        d = self.distance_m
        if d >= 0:
            gap = f"{_mm(d)} apart"
        else:
            gap = "overlap" if _crossing(d) else f"overlap >= {_mm(-d)}"
        return f"{where}, {at}{t}: {self.shape} and the {self.obstacle}: {gap}"


def _crossing(d: float) -> bool:
    """Whether a distance is :data:`~inspectsdk._coal.CROSSING_M`'s: meshes whose
    triangles meet, a depth not known."""
    return -5e-5 < d < 0


def _mm(d: float) -> str:
    """A distance [m] as text in mm."""
    return f"{1e3 * d:.1f} mm"


@dataclass(frozen=True)
class CollisionReport:
    """What a collision check found.

    Attributes:
        hits: Every run of poses closer than the margin.
        clearance_m: Per pass (-1: the moves between passes), the smallest clearance found
            at the poses the check visited [m] (exact where it queried coal, a lower bound
            where a bound sufficed); every pose it skipped is certified at least ``margin_m``
            clear. ``check_collisions(every_pose=True)``: the exact smallest over all poses.
        closest: Per pass, the (shape, obstacle) of that clearance.
        margin_m: The clearance margin [m].
        queries: Exact distance queries made.
        obstacles: The obstacles checked.
        self_clearance_m: The smallest distance found between two of the robot's own shapes
            that the check pairs (:class:`CollisionScene`), and ``self_closest`` the pair;
            inf and None where it pairs none. ``self_margin_m``: their margin (closer is a hit).
        exact: Per pass, whether its clearance is the exact distance at the pose found (not
            where the check kept a lower bound: beyond the margin plus :data:`NEAR_M` from a
            mesh of over :data:`LARGE_FACES` triangles).
    """

    hits: tuple[Hit, ...]
    clearance_m: dict[int, float]
    closest: dict[int, tuple[str, str]]
    margin_m: float
    queries: int
    obstacles: tuple[str, ...] = field(default=())
    exact: dict[int, bool] = field(default_factory=dict)
    self_clearance_m: float = float("inf")
    self_closest: tuple[str, str] | None = None
    self_margin_m: float | None = None

    @property
    def ok(self) -> bool:
        return not self.hits

    def _closest_pass(self) -> int | None:
        """The pass of the smallest clearance; None where nothing was checked."""
        if not self.clearance_m:
            return None
        return min(self.clearance_m, key=self.clearance_m.__getitem__)

    def smallest(self) -> tuple[float, bool]:
        """The smallest clearance over the passes [m], and whether it is exact (not a
        bound); (inf, True) where nothing was checked."""
        k = self._closest_pass()
        return (float("inf"), True) if k is None else (self.clearance_m[k], self.exact.get(k, True))

    def clearance_text(self, k: int) -> str:
        """Pass k's clearance as text: "42.0 mm", ">= 60.3 mm" for a bound, "overlap" where
        two meshes' triangles meet."""
        if _crossing(self.clearance_m[k]):
            return "overlap"
        return f"{'' if self.exact.get(k, True) else '>= '}{_mm(self.clearance_m[k])}"

    def smallest_text(self) -> str:
        """:meth:`smallest` as text (:meth:`clearance_text`); "none checked" for no pass."""
        k = self._closest_pass()
        return "none checked" if k is None else self.clearance_text(k)

    def report(self, most: int = 12) -> str:
        """Human-readable: the hits, then the clearance per pass."""
        itself = ""
        if self.self_margin_m is not None:
            itself = f"; the arm against itself, margin {1e3 * self.self_margin_m:.0f} mm"
        lines = [
            f"collision check ({', '.join(self.obstacles) or 'no obstacles'}; margin "
            f"{1e3 * self.margin_m:.0f} mm"
            f"{itself}): " + ("clear" if self.ok else f"{len(self.hits)} hits")
        ]
        lines += [f"  {h}" for h in self.hits[:most]]
        if len(self.hits) > most:
            lines.append(f"  … and {len(self.hits) - most} more")
        for k in sorted(self.clearance_m):
            where = "moves between passes" if k < 0 else f"pass {k}"
            shape, obstacle = self.closest[k]
            lines.append(f"  {where}: closest {self.clearance_text(k)} ({shape} to the {obstacle})")
        if self.self_closest is not None and np.isfinite(self.self_clearance_m):
            a, b = self.self_closest
            d = self.self_clearance_m
            lines.append(
                f"  the arm against itself: closest {'overlap' if _crossing(d) else _mm(d)} "
                f"({a} to the {b})"
            )
        return "\n".join(lines)

    def summary(self) -> dict:
        """A JSON-ready summary."""
        return {
            "ok": self.ok,
            "margin_m": self.margin_m,
            "hits": [h.__dict__ for h in self.hits],
            "clearance_m": {str(k): v for k, v in sorted(self.clearance_m.items())},
            "closest": {str(k): list(v) for k, v in sorted(self.closest.items())},
            "exact": {str(k): self.exact.get(k, True) for k in sorted(self.clearance_m)},
            "self": {
                "margin_m": self.self_margin_m,
                "clearance_m": None
                if not np.isfinite(self.self_clearance_m)
                else self.self_clearance_m,
                "closest": None if self.self_closest is None else list(self.self_closest),
            },
        }


class CollisionScene:
    """The robot's collision shapes (the sensor housing on its flange) and the obstacles, in
    coal, built once and checked at any placement of the part. The arm is checked against
    itself too, with :data:`SELF_MARGIN_M` (or the check's margin where smaller): every pair
    of its shapes on links two or more joints apart along the chain (the housing on the
    flange's), but those nearer than that at the description's home pose (built so close),
    :attr:`self_pairs`. Where two of them are checked against each other and their convex
    hulls meet, a mesh link's own triangles settle it (:class:`~inspectsdk._coal.Refined`):
    a link's hull can reach far beyond it (example-robot-data's UR5 upper arm's meets the
    sensor housing where the arm's mesh keeps 26 mm from it).
    ``CollisionScene(robot, part, sensor, T_flange_sensor, table_z_m, fixture)``, then
    :meth:`check` (what :func:`check_collisions` and the placement search call). A mesh's
    coal BVH and surface bound are built once and kept while it lives unchanged (a car
    door's: 0.6–0.9 s to build, 250 MB kept)."""

    def __init__(
        self,
        robot: Robot,
        part: trimesh.Trimesh | None,
        sensor: SensorSpec,
        T_flange_sensor: np.ndarray,
        table_z_m: float | None,
        fixture: trimesh.Trimesh | None,
    ):
        """Part and fixture in the part frame (built once, for any placement; None: none);
        the table in the base frame."""
        d = robot.description
        if d.chain is None:
            raise CollisionError(d.name, "has no collision geometry (its description has no chain)")
        meshes = [(name, m) for name, m in (("part", part), ("fixture", fixture)) if m is not None]
        #: The part and the fixture in one mesh (part frame): what moves between passes clear.
        self.mesh = part if fixture is None else trimesh.util.concatenate([part, fixture])
        self.table_z_m = table_z_m
        self._build_shapes(d.chain, sensor, T_flange_sensor)
        self.self_pairs = self._self_pairs(d.home, SELF_MARGIN_M)
        # (name, coal shape, mesh, bound, its smallest piece [m])
        self.obstacles: list[tuple] = [(name, *_mesh_model(m)) for name, m in meshes]
        if table_z_m is not None:
            z = float(table_z_m)
            self.obstacles.append(("table", _coal.halfspace_below(z), None, z, np.inf))

    def _build_shapes(self, chain, sensor: SensorSpec, T_flange_sensor: np.ndarray) -> None:
        """The robot's coal shapes, the housing's, and the spheres that bound them."""
        self.chain = chain
        links = chain.links
        size, T_sensor_box = sensor.housing_box
        T_flange_box = T_flange_sensor @ T_sensor_box
        housing_r = float(np.linalg.norm(T_flange_box[:3, 3])) + 0.5 * float(np.linalg.norm(size))
        arms = chain.lever_arms({links[-1]: housing_r})
        self.shapes = [  # (name, link index, T_link_shape, coal shape, lever arms)
            (
                s.name,
                links.index(s.link),
                s.origin,
                _coal.primitive(s.kind, s.size, s.vertices),
                arms[s.link],
            )
            for s in chain.shapes
        ]
        box = _coal.primitive("box", size)
        self.shapes.append((HOUSING, len(links) - 1, T_flange_box, box, arms[links[-1]]))
        # for the arm against itself: a mesh's own triangles where the hulls meet
        surfaces = [s.surface for s in chain.shapes] + [None]
        self.solids = [_coal.Solid(t[3], f) for t, f in zip(self.shapes, surfaces, strict=True)]
        self._index = {t[0]: k for k, t in enumerate(self.shapes)}
        # a mesh link's hull as triangles, and its diameter: see _coal.Distance's surface
        self.surface = {}
        for s in chain.shapes:
            if s.kind == "mesh":
                h = _coal.hull(s.vertices)
                diameter = float(np.linalg.norm(h.vertices[:, None] - h.vertices, axis=2).max())
                self.surface[s.name] = (_coal.mesh(h.vertices, h.faces), diameter)
        self.cover = {s.name: _coal.cover(s.kind, s.size, s.vertices) for s in chain.shapes}
        self.cover[HOUSING] = _coal.cover("box", size, None)
        self.sphere = {name: _coal.sphere(*c) for name, c in self.cover.items()}
        self.kinds = {s.name: (s.kind, s.size, s.vertices) for s in chain.shapes}
        self.kinds[HOUSING] = ("box", size, None)

    def _self_pairs(self, home: np.ndarray | None, margin_m: float) -> list[tuple[int, int]]:
        """The pairs of :attr:`shapes` (indices) checked against each other: on links at
        least two joints apart, and at the home pose (where the description has one) no
        nearer than ``margin_m``."""
        pairs = [
            (a, b)
            for a, b in itertools.combinations(range(len(self.shapes)), 2)
            if abs(self.shapes[a][1] - self.shapes[b][1]) >= 2
        ]
        if home is None:
            return pairs
        poses = self.chain.link_poses(np.asarray(home, dtype=float)[None])[0]
        return [(a, b) for a, b in pairs if self._pair_distance(a, b, poses) >= margin_m]

    def _pair_distance(self, a: int, b: int, poses: np.ndarray) -> float:
        """Coal's distance between :attr:`shapes` a and b with the links at ``poses``
        (links, 4, 4): shape a in shape b's frame."""
        (_, la, Ta, _, _), (_, lb, Tb, _, _) = self.shapes[a], self.shapes[b]
        return self._refined(a, b)(_in_frame_of(poses[lb] @ Tb, poses[la] @ Ta))

    def _refined(self, a: int, b: int) -> _coal.Refined:
        """The distance between :attr:`shapes` a and b, refined by their meshes (kept)."""
        kept = self.__dict__.setdefault("_pair_refined", {})
        if (a, b) not in kept:
            kept[a, b] = _coal.Refined(self.solids[a], self.solids[b])
        return kept[a, b]

    def home_room(self, home: np.ndarray, most_m: float) -> float:
        """:meth:`self_distance` at the home pose, up to ``most_m`` (kept)."""
        key = (np.asarray(home, dtype=float).tobytes(), float(most_m))
        room = self.__dict__.setdefault("_home_room", {})
        if key not in room:
            room[key] = self.self_distance(home, most_m)
        return float(room[key])

    def self_distance(self, q: np.ndarray, within_m: float) -> float:
        """The smallest distance between two of :attr:`self_pairs`' shapes at joint
        positions q (dof,) [m], where it is under ``within_m``; else ``within_m`` (pairs
        whose bounding spheres are that far apart are not queried)."""
        poses = self.chain.link_poses(np.asarray(q, dtype=float)[None])[0]
        best = float(within_m)
        placed: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per shape: pose, centre
        for a, b in self.self_pairs:
            for k in (a, b):
                if k not in placed:
                    name, li, T_ls = self.shapes[k][:3]
                    T = poses[li] @ T_ls
                    placed[k] = (T, T[:3, :3] @ self.sphere[name][0] + T[:3, 3])
            (A, ca), (B, cb) = placed[a], placed[b]
            ra, rb = self.sphere[self.shapes[a][0]][1], self.sphere[self.shapes[b][0]][1]
            if np.linalg.norm(ca - cb) - ra - rb < best:
                best = min(best, self._refined(a, b)(_in_frame_of(B, A)))
        return best

    def bound(self, name: str, T: np.ndarray, obstacle, margin_m: float) -> float:
        """A lower bound on the clearance of shape ``name`` at pose T (4, 4) to a mesh
        obstacle: from the shape's bounding sphere, and where that is near, from the spheres
        that cover it."""
        return _coal.covered_bound(
            obstacle, T, self.sphere[name], self.cover[name], margin_m + NEAR_M
        )

    def check_path(
        self,
        traj_or_joints: JointTrajectory | JointPaths,
        T_base_part: np.ndarray,
        margin_m: float = MARGIN_M,
        every_pose: bool = False,
        workers: int | None = 1,
    ) -> CollisionReport:
        """The :class:`CollisionReport` of a trajectory or joint paths, the part at
        T_base_part."""
        if _is_joint_paths(traj_or_joints):
            segments: list[tuple] = list(_joint_segments(traj_or_joints))
        else:
            segments = list(_trajectory_segments(traj_or_joints))
        return _report(self, segments, T_base_part, margin_m, every_pose, workers)

    def steps(self, name: str, Ts: np.ndarray, lever: np.ndarray) -> np.ndarray:
        """(n-1,) how far any point of shape ``name`` moves between consecutive poses Ts:
        the joint steps times the lever arms, or where smaller, the rigid motion of its
        bounding sphere (the centre's step plus the radius times the turn; 5 % more for the
        arc the joints sweep between two samples, which the chord leaves out)."""
        c0, r0 = self.sphere[name]
        c = Ts[:, :3, :3] @ c0 + Ts[:, :3, 3]
        turn = _coal.turns(Ts[:-1, :3, :3], Ts[1:, :3, :3])
        rigid = 1.05 * (np.linalg.norm(np.diff(c, axis=0), axis=1) + r0 * turn)
        return np.minimum(lever, rigid)

    def _check_pair(self, placed, dq, a: int, b: int, margin_m: float, every: bool, out: list):
        """One pair of the robot's own shapes along a path (``placed``: per shape, its
        poses and its bounding sphere's centres; ``dq``: the joint steps): the distance at
        each pose (``used``, where ``is_exact`` coal's; elsewhere a bound or inf), its hits
        added to ``out``. How fast their distance can change: the later shape's motion
        relative to the earlier one's link, by the joints between the two links (their
        steps times its lever arms). A pair whose bounding spheres stay beyond the margin
        needs no query."""
        (na, la, _, _, arms_a), (nb, lb, _, _, arms_b) = self.shapes[a], self.shapes[b]
        (A, ca), (B, cb) = placed[a], placed[b]
        gap = np.linalg.norm(ca - cb, axis=1) - self.sphere[na][1] - self.sphere[nb][1]
        used, is_exact = np.full(len(A), np.inf), np.zeros(len(A), bool)
        if not every and gap.min() >= margin_m:
            return used, is_exact
        arms = arms_b if lb > la else arms_a
        between = [k for k in self.chain._q_index[min(la, lb) : max(la, lb)] if k >= 0]
        travel = np.concatenate([[0.0], np.cumsum(dq[:, between] @ arms[between])])
        dist = _PairClearance(self._refined(a, b), A, B, gap, used, is_exact, margin_m, every)
        _, hits = _coal.advance(dist, travel, margin_m, every, 1 if every else HIT_STRIDE)
        for i, dh in hits:  # certified hits between queries
            if not is_exact[i]:
                used[i] = min(used[i], dh)
        if hits:
            out.append((na, nb, hits))
        return used, is_exact

    def pairs(self):
        for s in self.shapes:
            for o in self.obstacles:
                if o[0] == "table" and s[1] == 0:
                    continue  # the base stands on the table
                yield s, o

    def check(
        self, q: np.ndarray, T_base_part: np.ndarray, margin_m: float, every: bool, refine=16
    ):
        """(pair hits [(shape, obstacle, [(i, d)])], clearance, its pair, queries, whether the
        clearance is exact, (the arm's smallest distance to itself found, its pair)) along q
        with the part at T_base_part (the clearance: to the obstacles). The clearance is refined by
        up to ``refine`` exact queries at the poses of the smallest bounds (exact once the
        smallest value is; not where there are hits, whose clearance is found already), and
        for a mesh of over :data:`LARGE_FACES` triangles only while the smallest bound is
        within the margin plus :data:`NEAR_M` (beyond it a query costs the most and the
        bound says enough)."""
        poses = self.chain.link_poses(q)
        T_part_base = np.linalg.inv(T_base_part)
        dq = np.abs(np.diff(q, axis=0))
        out, queries = [], 0
        seen = []  # per pair: (name, obstacle name, used, exact mask, Ts, coal distance)
        for (name, li, T_ls, shape, arms), (oname, obstacle, mesh, bound, piece) in self.pairs():
            Ts = poses[:, li] @ T_ls  # base frame: the table's
            travel = np.concatenate([[0.0], np.cumsum(self.steps(name, Ts, dq @ arms))])
            if oname == "table":  # exact, at every pose: the shape's lowest point
                used = _lowest(*self.kinds[name], Ts) - bound
                is_exact = np.ones(len(Ts), bool)
            else:
                Ts = T_part_base @ Ts  # the part's frame: the part's and the fixture's
                used = np.full(len(Ts), np.inf)
                is_exact = np.zeros(len(Ts), bool)
            surface, diameter = self.surface.get(name, (None, np.inf))
            # the hull's triangles stand for it where no piece of the mesh fits inside it
            fits = diameter < piece  # no piece of the obstacle fits inside the hull
            solid = self.solids[self._index[name]]
            fine = solid.fine if fits and solid.triangles is not None else None
            exact = _coal.Distance(shape, obstacle, surface if fits else None, fine, margin_m)
            dist = _Clearance(self, name, Ts, exact, bound, used, is_exact, margin_m, every)
            _, hits = _coal.advance(dist, travel, margin_m, every, 1 if every else HIT_STRIDE)
            if mesh is not None and _inside(mesh, Ts[0][:3, 3]):
                used[0] = min(used[0], -abs(exact(Ts[0])))  # wholly inside a closed mesh
                hits = [(0, float(used[0])), *(h for h in hits if h[0] != 0)]
                is_exact[0] = True
            queries += 0 if oname == "table" else int(is_exact.sum())
            for i, dh in hits:  # certified hits between queries
                if not is_exact[i]:
                    used[i] = min(used[i], dh)
            large = mesh is not None and len(mesh.faces) > LARGE_FACES
            seen.append((name, oname, used, is_exact, Ts, dist, large))
            if hits:
                out.append((name, oname, hits))
        own = (np.inf, ("", ""))  # the arm against itself: both shapes move
        placed: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per shape: poses, centres
        for a, b in self.self_pairs:
            for k in (a, b):
                if k not in placed:
                    name, li, T_ls = self.shapes[k][:3]
                    Ts = poses[:, li] @ T_ls
                    placed[k] = (Ts, Ts[:, :3, :3] @ self.sphere[name][0] + Ts[:, :3, 3])
            used, is_exact = self._check_pair(
                placed, dq, a, b, min(margin_m, SELF_MARGIN_M), every, out
            )
            queries += int(is_exact.sum())
            if is_exact.any() and used[is_exact].min() < own[0]:
                own = (float(used[is_exact].min()), (self.shapes[a][0], self.shapes[b][0]))
        if not seen:  # no obstacles: the arm against itself alone
            return out, np.inf, ("", ""), queries, True, own
        for _ in range(0 if out else refine):  # the smallest bound, until it is exact
            k, i = min(
                ((k, int(np.argmin(t[2]))) for k, t in enumerate(seen)),
                key=lambda ki: seen[ki[0]][2][ki[1]],
            )
            name, oname, used, is_exact, Ts, dist, large = seen[k]
            if is_exact[i] or (large and dist.far(i)):
                break
            used[i], is_exact[i] = dist.exact(Ts[i]), True
            queries += 1
        k = int(np.argmin([t[2].min() for t in seen]))
        i = int(np.argmin(seen[k][2]))
        best = (float(seen[k][2][i]), (seen[k][0], seen[k][1]), queries, bool(seen[k][3][i]))
        return out, *best, own


def _in_frame_of(B: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Rigid pose A (4, 4) in the frame of rigid pose B: B⁻¹ A."""
    R, t = B[:3, :3], B[:3, 3]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R.T @ A[:3, :3], R.T @ (A[:3, 3] - t)
    return T


class _PairClearance:
    """i → the distance between two of the robot's shapes at pose i of a path (A, B: their
    poses), as cheaply as it can be settled against the margin: their bounding spheres' gap
    ``bound`` (i,), then their distance (every pose: the distance itself), refined by
    their meshes (:class:`~inspectsdk._coal.Refined`). Fills ``used`` and ``is_exact``."""

    def __init__(self, exact, A, B, bound, used, is_exact, margin_m: float, every: bool):
        self._exact = exact
        self.A, self.B, self.bound, self.used, self.is_exact = A, B, bound, used, is_exact
        self.margin_m, self.every = margin_m, every

    def exact(self, i: int) -> float:
        """Coal's distance at pose i: the first shape in the second's frame."""
        return self._exact(_in_frame_of(self.B[i], self.A[i]))

    def __call__(self, i: int) -> float:
        if self.is_exact[i]:
            return float(self.used[i])
        if not self.every and self.bound[i] >= self.margin_m:
            self.used[i] = self.bound[i]
            return float(self.used[i])
        self.used[i], self.is_exact[i] = self.exact(i), True
        return float(self.used[i])


class _Clearance:
    """i → the clearance of one shape to one mesh obstacle at pose i of a path, as cheaply
    as it can be settled against the margin: the scene's sphere bound, then coal's distance
    (every pose: the distance itself). Fills ``used`` (the value at each pose asked) and
    ``is_exact``."""

    def __init__(self, scene, name, Ts, exact, bound, used, is_exact, margin_m, every):
        self.scene, self.name, self.Ts, self.bound = scene, name, Ts, bound
        self.used, self.is_exact, self.margin_m, self.every = used, is_exact, margin_m, every
        self.exact = exact
        self.within = _coal.Within(exact.shape, exact.obstacle)

    def __call__(self, i: int) -> float:
        used, m = self.used, self.margin_m
        if self.is_exact[i]:
            return float(used[i])
        if not self.every:
            used[i] = self.scene.bound(self.name, self.Ts[i], self.bound, m)
            if used[i] >= m:
                return float(used[i])
        used[i], self.is_exact[i] = self.exact(self.Ts[i]), True
        return float(used[i])

    def far(self, i: int) -> bool:
        """Whether pose i is at least the margin plus :data:`NEAR_M` from the mesh (coal's
        yes/no test; recorded as that bound)."""
        far = self.margin_m + NEAR_M
        if self.is_exact[i] or self.within(self.Ts[i], far):
            return bool(self.used[i] >= far)
        self.used[i] = max(float(self.used[i]), far)
        return True


#: Each mesh's coal BVH and surface bound, kept while the mesh lives and is unchanged (its
#: hash: trimesh's, of its vertices and faces), as trimesh keeps a mesh's ray caster.
_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _mesh_model(m: trimesh.Trimesh) -> tuple[Any, trimesh.Trimesh, _coal.SurfaceBound, float]:
    """(coal BVH, the mesh, its surface bound, its smallest piece [m]) of a mesh obstacle,
    built once per mesh: the bound's KD-tree on a thread (it lets the interpreter go) while
    coal builds the BVH."""
    key = hash(m)
    kept = _MODELS.get(m)
    if kept is not None and kept[0] == key:
        return kept[1], m, kept[2], kept[3]
    v = np.asarray(m.vertices, float)
    with ThreadPoolExecutor(1) as pool:  # coal holds the interpreter: its BVH comes last
        bound = _coal.SurfaceBound(v, m.faces, pool=pool)
        piece = _coal.smallest_piece(v, m.faces)
        bvh = _coal.mesh(v, m.faces)
        model = (key, bvh, bound.wait(), piece)
    _MODELS[m] = model
    return bvh, m, model[2], model[3]


def _inside(mesh: trimesh.Trimesh, p: np.ndarray) -> bool:
    """Whether a point (in the mesh's frame) lies inside a closed mesh."""
    if not mesh.is_watertight:
        return False
    return bool(mesh.contains(p[None])[0])


def _runs(hits: list[tuple[int, float]]) -> list[tuple[int, int, float]]:
    """(first, last, smallest clearance) of each run of consecutive poses."""
    runs: list[list] = []
    for i, d in hits:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1], runs[-1][2] = i, min(runs[-1][2], d)
        else:
            runs.append([i, i, d])
    return [(a, b, d) for a, b, d in runs]


def check_collisions(
    robot: Robot,
    traj_or_joints: JointTrajectory | JointPaths,
    part: trimesh.Trimesh | None,
    T_base_part: np.ndarray | None = None,
    sensor: SensorSpec | None = None,
    margin_m: float = MARGIN_M,
    table_z_m: float | None = 0.0,
    fixture: trimesh.Trimesh | None = None,
    T_flange_sensor: np.ndarray | None = None,
    every_pose: bool = False,
    workers: int | None = 1,
) -> CollisionReport:
    """Check the robot's links and the sensor housing against the part, the table and a fixture.

    Args:
        robot: The robot; its description's ``chain`` holds the links' collision shapes.
        traj_or_joints: A timed trajectory (every sample, the moves between passes too) or
            joint paths (each pass's poses, and the straight joint-space motion between them).
        part: The part mesh, in its own frame (None: no part; the table, a fixture and the
            arm against itself are checked).
        T_base_part: (4, 4) the part's pose in the base frame; the joint paths' own by
            default, required with a trajectory.
        sensor: The sensor, whose :attr:`~inspectsdk.SensorSpec.housing_box` is checked on
            the flange.
        margin_m: Clearance below this is a hit [m].
        table_z_m: The table top's height in the base frame [m] (0: the plane the robot
            stands on); None: no table. The base link is not checked against it.
        fixture: A fixture mesh in the part frame, moved with the part.
        T_flange_sensor: The sensor mount; the joint paths' or the description's by default.
        every_pose: Query every pose (exact smallest clearances; slower).
        workers: Processes to check passes in (``None``: every core).
    """
    d = robot.description
    sensor = sensor or SensorSpec()
    if not (np.isfinite(margin_m) and margin_m >= 0):
        raise CollisionError("margin_m", f"{margin_m!r}: use a margin >= 0 [m]")
    if _is_joint_paths(traj_or_joints):
        T_bp = traj_or_joints.T_base_part if T_base_part is None else T_base_part
        T_fs = traj_or_joints.T_flange_sensor if T_flange_sensor is None else T_flange_sensor
    elif _is_trajectory(traj_or_joints):
        if T_base_part is None:
            raise CollisionError("T_base_part", "a timed trajectory needs the part's pose")
        T_bp = T_base_part
        T_fs = d.T_flange_sensor if T_flange_sensor is None else T_flange_sensor
    else:
        raise CollisionError("traj_or_joints", f"{type(traj_or_joints).__name__}: not a path")
    T_bp = check_poses(T_bp, "T_base_part")[0]
    T_fs = check_poses(T_fs, "T_flange_sensor")[0]
    scene = CollisionScene(robot, part, sensor, T_fs, table_z_m, fixture)
    return scene.check_path(traj_or_joints, T_bp, margin_m, every_pose, workers)


def _report(
    scene: CollisionScene,
    segments: list[tuple],
    T_bp: np.ndarray,
    margin_m: float,
    every_pose: bool,
    workers: int | None,
) -> CollisionReport:
    """The report of a scene's checks of joint segments (pass, q, pose index, t)."""
    results = parallel_map(
        lambda k, q, idx, t: scene.check(q, T_bp, margin_m, every_pose),
        segments,
        workers_for(workers, len(segments)),
    )
    hits: list[Hit] = []
    clearance: dict[int, float] = {}
    closest: dict[int, tuple[str, str]] = {}
    queries = 0
    exact: dict[int, bool] = {}
    own: tuple[float, tuple[str, str]] = (np.inf, ("", ""))
    for (k, _, idx, t), (pair_hits, best, pair, n, is_exact, mine) in zip(
        segments, results, strict=True
    ):
        queries += n
        own = min(own, mine, key=lambda o: o[0])
        if best < clearance.get(k, np.inf):
            clearance[k], closest[k], exact[k] = best, pair, is_exact
        for shape, obstacle, h in pair_hits:
            for a, b, dist in _runs(h):
                ts = None if t is None else float(t[a])
                hits.append(Hit(k, int(idx[a]), int(idx[b]), ts, shape, obstacle, dist))
    hits.sort(key=lambda h: (h.pass_index < 0, h.pass_index, h.first))
    names = tuple(o[0] for o in scene.obstacles)
    paired = bool(scene.self_pairs)
    return CollisionReport(
        tuple(hits),
        clearance,
        closest,
        float(margin_m),
        queries,
        names,
        exact,
        own[0],
        own[1] if paired and np.isfinite(own[0]) else None,
        min(float(margin_m), SELF_MARGIN_M) if paired else None,
    )


def _joint_segments(joints: JointPaths) -> list[tuple[int, np.ndarray, np.ndarray, None]]:
    """(pass, q, pose index, None) per run of reached poses of each pass."""
    out = []
    for jp in joints:
        ok = np.isfinite(jp.q).all(axis=1)
        idx = np.asarray(jp.profile_index)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            out.append((jp.pass_index, jp.q[a:b], idx[a:b], None))
    return out


def _trajectory_segments(
    traj: JointTrajectory,
) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(pass, q, sample index, t) per run of samples of one pass (or of one move)."""
    p = traj.pass_index
    edges = np.flatnonzero(np.diff(p)) + 1
    bounds = [0, *edges.tolist(), len(p)]
    out = []
    for a, b in itertools.pairwise(bounds):
        lo = max(a - 1, 0)  # from the previous segment's last sample: no gap between them
        out.append((int(p[a]), traj.q[lo:b], np.arange(lo, b), traj.t[lo:b]))
    return out
