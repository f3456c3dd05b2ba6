"""Built-in parametric parts of docs/method.md §6, at the paper's dimensions, in metres.

Each builder is deterministic and returns a validated :class:`~inspectsdk.part.Part` in its own
frame: Z up, resting on z = 0, centred on x = y = 0, the long side along X (the pass direction).
The shapes are reconstructions from the paper's descriptions; their parameters are the
builders' arguments.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from .part import Part, from_arrays

MM = 1e-3


def heightfield_solid(
    xs: np.ndarray, ys: np.ndarray, z_top: np.ndarray, z_bottom: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a closed solid: a top surface z_top over a grid, a flat bottom.

    Args:
        xs: (nx,) increasing grid coordinates [m].
        ys: (ny,) increasing grid coordinates [m].
        z_top: (nx, ny) heights of the top surface [m], all above ``z_bottom``.
        z_bottom: Height of the flat bottom [m].

    Returns:
        vertices (2·nx·ny, 3), faces (k, 3) int, outward-facing and watertight.
    """
    nx, ny = len(xs), len(ys)
    if z_top.shape != (nx, ny) or np.any(z_top <= z_bottom):
        raise ValueError("z_top must be (nx, ny) and above z_bottom everywhere")
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = np.stack([gx, gy, z_top], axis=-1).reshape(-1, 3)
    bottom = np.stack([gx, gy, np.full_like(gx, z_bottom)], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([top, bottom])
    nb = nx * ny
    idx = np.arange(nb).reshape(nx, ny)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    top_f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    bottom_f = top_f[:, ::-1] + nb
    # boundary loop, counter-clockwise seen from above
    loop = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
    p, q = loop, np.roll(loop, -1)
    walls = np.concatenate([np.stack([p, p + nb, q], 1), np.stack([q, p + nb, q + nb], 1)])
    return vertices, np.concatenate([top_f, bottom_f, walls])


def _polyline_profile(
    segments: Sequence[tuple[str, float, float]], z0: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Knots (x, z) of a 2-D height profile built from segments, starting at x = 0, z = z0.

    Segments: ("flat", length, 0), ("ramp", angle_deg, rise) — signed rise at that slope,
    ("arc", radius, bulge) — a circular arc of that chord-bulge (> 0 convex, < 0 concave)
    spanning the chord whose sagitta is |bulge|.
    """
    xs, zs = [0.0], [z0]
    for kind, a, b in segments:
        x, z = xs[-1], zs[-1]
        if kind == "flat":
            xs.append(x + a)
            zs.append(z)
        elif kind == "ramp":
            dx = abs(b) / math.tan(math.radians(a))
            xs.append(x + dx)
            zs.append(z + b)
        elif kind == "arc":
            r, s = a, abs(b)
            half = math.sqrt(r * r - (r - s) ** 2)
            t = np.linspace(-half, half, max(8, int(2 * half / step)))[1:]
            sag = np.sqrt(r * r - t**2) - (r - s)
            xs.extend((x + half + t).tolist())
            zs.extend((z + math.copysign(1.0, b) * sag).tolist())
        else:
            raise ValueError(kind)
    return np.array(xs), np.array(zs)


def _dense(knots_x: np.ndarray, step: float) -> np.ndarray:
    xs = np.arange(knots_x[0], knots_x[-1], step)
    return np.unique(np.round(np.concatenate([xs, knots_x]), 12))


def training_piece(step_m: float = 0.5 * MM) -> Part:
    """The generic training piece, 1050 × 150 × 50 mm.

    An extrusion across its width (Y) of a height profile along its length (X) with flats,
    20° and 30° ramps, a 45° chamfer, a convex arc and a concave arc.
    """
    segments = [
        ("flat", 90, 0),
        ("ramp", 20, 15),
        ("flat", 90, 0),
        ("ramp", 30, -15),
        ("flat", 80, 0),
        ("ramp", 45, 15),
        ("flat", 70, 0),
        ("arc", 150, 15),
        ("flat", 70, 0),
        ("arc", 150, -15),
        ("flat", 60, 0),
        ("ramp", 30, 15),
        ("flat", 60, 0),
        ("ramp", 20, -30),
    ]
    kx, kz = _polyline_profile(segments, z0=20.0, step=step_m / MM)
    kx = np.append(kx, 1050.0)
    kz = np.append(kz, kz[-1])
    if kx[-2] >= kx[-1]:
        raise AssertionError("training piece profile longer than 1050 mm")
    xs = _dense(kx, step_m / MM)
    z = np.interp(xs, kx, kz)
    ys = np.array([-75.0, 75.0])
    v, f = heightfield_solid((xs - 525.0) * MM, ys * MM, np.repeat(z[:, None], 2, 1) * MM)
    return from_arrays(v, f, name="training_piece")


def car_door(step_m: float = 6 * MM) -> Part:
    """A car door outer panel, 1440 × 1060 × 190 mm.

    Predominantly flat and doubly curved (a crown in both directions), with smooth curvature
    transitions: the lower quarter turns down steeply (slopes above 30°), the front and rear
    edges roll off; a character line runs along X; a small bump defect (Ø ≈ 24 mm, 1.5 mm
    high) sits in the strongly inclined lower region.
    """
    step = step_m / MM
    char_y, bump = 150.0, (250.0, -420.0)
    xs = np.linspace(-720, 720, round(1440 / step) + 1)
    xs = np.union1d(xs, np.arange(bump[0] - 30, bump[0] + 30, 1.0))
    ys = np.linspace(-530, 530, round(1060 / step) + 1)
    ys = np.union1d(ys, np.arange(char_y - 20, char_y + 20, 1.0))
    ys = np.union1d(ys, np.arange(bump[1] - 30, bump[1] + 30, 1.0))
    x, y = np.meshgrid(xs, ys, indexing="ij")
    u, v = x / 720.0, y / 530.0
    z = 165.0 - 40.0 * u**2 - 22.0 * v**2
    low = np.clip((-v - 0.45) / 0.55, 0, 1)  # 0 above v = -0.45, 1 at the lower edge
    z -= 80.0 * low**2
    ends = np.clip((np.abs(u) - 0.8) / 0.2, 0, 1)
    z -= 35.0 * ends**2
    # character line: a soft step of 4 mm over ~12 mm, highest just above the line
    z += 4.0 * (0.5 + 0.5 * np.tanh((y - char_y) / 6.0)) * np.exp(-(((y - char_y) / 120.0) ** 2))
    z += 1.5 * np.exp(-(((x - bump[0]) ** 2 + (y - bump[1]) ** 2) / (2 * 6.0**2)))
    z += 190.0 - z.max()
    v_, f_ = heightfield_solid(xs * MM, ys * MM, z * MM)
    return from_arrays(v_, f_, name="car_door")


def pen_holder(sections: int = 256) -> Part:
    """A pen holder, 150 × 75 × 75 mm, lying on its side along X.

    A thin-walled cup of revolution whose radius changes continuously along its axis (a
    barrel, Ø 75 mm at the middle, Ø 57 mm at the ends), closed at x = -75 mm and open at
    x = +75 mm, with a round hole (Ø 16 mm) through its upper side.
    """
    n = 160
    t = np.linspace(0.0, 150.0, n)
    r_out = 33.0 + 4.5 * np.cos(math.pi * (t / 75.0 - 1.0))
    wall, floor = 3.0, 4.0
    r_in = r_out - wall
    inner = t >= floor
    # closed cross-section in the (r, axial) plane: outer wall up, rim, inner wall down, floor
    prof = np.concatenate(
        [
            [[0.0, 0.0]],
            np.stack([r_out, t], 1),
            np.stack([r_in[inner][::-1], t[inner][::-1]], 1),
            [[0.0, floor]],
        ]
    )
    cup = trimesh.creation.revolve(prof, sections=sections)
    # revolve() made the axis +Z, base at z=0: lay it along +X, centred, resting on z = 0
    lay = trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0])
    cup.apply_transform(lay)
    cup.apply_translation([-cup.bounds[:, 0].mean(), 0, 0])
    cup.apply_translation([0, 0, -cup.bounds[0, 2]])
    hole = trimesh.creation.cylinder(radius=8.0, height=60.0, sections=64)
    hole.apply_translation([25.0, 0, cup.bounds[1, 2]])
    body = trimesh.boolean.difference([cup, hole], engine="manifold")
    body.apply_scale(MM)
    return from_arrays(body.vertices, body.faces, name="pen_holder")


def drone_body(step_m: float = 1 * MM) -> Part:
    """A drone body, 350 × 95 × 65 mm.

    A long top surface with rounded ends and angular facets whose slopes along X reach +27°
    and -20°, and rounded shoulders across Y.
    """
    step = step_m / MM
    rise, fall = 27.0, 20.0
    nose = 25.0
    x1 = nose + 20.0 / math.tan(math.radians(rise))  # +27° facet: 45 → 65 mm
    x2 = 185.0
    x3 = x2 + 26.0 / math.tan(math.radians(fall))  # -20° facet: 65 → 39 mm
    x4 = 350.0 - 20.0
    xs = np.union1d(np.arange(0.0, 350.0 + 1e-9, step), [nose, x1, x2, x3, x4])
    h = np.interp(xs, [nose, x1, x2, x3, x4], [45.0, 65.0, 65.0, 39.0, 39.0])
    front = xs < nose
    h[front] = 20.0 + 25.0 * np.sqrt(np.clip(1 - ((nose - xs[front]) / nose) ** 2, 0, 1))
    back = xs > x4
    h[back] = 15.0 + 24.0 * np.sqrt(np.clip(1 - ((xs[back] - x4) / 20.0) ** 2, 0, 1))
    h = np.maximum(h, 8.0)
    ys = np.arange(-47.5, 47.5 + 1e-9, 2.5)
    shoulder = 14.0 * (np.abs(ys) / 47.5) ** 4
    z = np.maximum(h[:, None] - shoulder[None, :], 5.0)
    v, f = heightfield_solid((xs - 175.0) * MM, ys * MM, z * MM)
    return from_arrays(v, f, name="drone_body")


#: The built-in parts by name.
#: The shapes across the pass of :func:`random_surface` (``across=``).
ACROSS_SHAPES = ("none", "tilt", "twist", "saddle")


def random_surface(
    rng: np.random.Generator, length_m: float = 0.4, across: str | None = None
) -> Part:
    """A procedural training surface: an extrusion of random flats, ramps (up to ±35°) and
    convex/concave arcs, 150 mm wide — never one of the evaluation parts.

    ``across`` shapes it across the pass (y) too, after the same draws of the profile:
    "tilt" (a constant tilt of 20–35° either way), "twist" (a tilt turning linearly along
    the pass between two draws in ±35°), "saddle" (curved across, radius 80–300 mm
    either way, with a 10 mm bow along the pass the other way), "none", or "any" (one of those
    four at random). None: the extrusion, as without the argument."""
    if across is not None and across not in (*ACROSS_SHAPES, "any"):
        raise ValueError(f"random_surface(across={across!r}): use one of {ACROSS_SHAPES} or 'any'")
    segs: list[tuple[str, float, float]] = [("flat", 40.0, 0.0)]
    z, x = 60.0, 40.0
    while x < length_m / MM - 60:
        kind = rng.choice(["flat", "ramp", "arc"], p=[0.3, 0.45, 0.25])
        if kind == "flat":
            segs.append(("flat", float(rng.uniform(10, 60)), 0.0))
            x += segs[-1][1]
        elif kind == "ramp":
            ang = float(rng.uniform(5, 35))
            rise = float(rng.uniform(5, 25)) * (1 if rng.random() < 0.5 else -1)
            if not 25 < z + rise < 110:
                rise = -rise
            segs.append(("ramp", ang, rise))
            z += rise
            x += abs(rise) / math.tan(math.radians(ang))
        else:
            r = float(rng.uniform(60, 250))
            sag = float(rng.uniform(3, min(20, r / 4)))
            sign = 1 if rng.random() < 0.5 else -1
            if z - sag < 25:
                sign = 1
            segs.append(("arc", r, sign * sag))
            x += 2 * math.sqrt(r * r - (r - sag) ** 2)
    segs.append(("flat", 40.0, 0.0))
    kx, kz = _polyline_profile(segs, z0=60.0, step=0.5)
    xs = _dense(kx, 0.5)
    zz = np.interp(xs, kx, kz)
    if across is None:
        v, f = heightfield_solid(
            (xs - xs.mean()) * MM, np.array([-75.0, 75.0]) * MM, np.repeat(zz[:, None], 2, 1) * MM
        )
        return from_arrays(v, f, name="random_surface")
    if across == "any":
        across = str(rng.choice(ACROSS_SHAPES))
    # no knots closer than 1 µm: vertex merging would leave zero-area faces on the grid
    xs = xs[np.concatenate([[True], np.diff(xs) > 1e-3])]
    zz = np.interp(xs, kx, kz)
    ys = np.linspace(-75.0, 75.0, 31)
    if across == "tilt":
        tilt = np.full_like(xs, math.radians(rng.uniform(20, 35)) * rng.choice([-1, 1]))
        extra = np.tan(tilt)[:, None] * ys[None, :]
    elif across == "twist":
        a, b = np.radians(rng.uniform(-35, 35, 2))
        t = (xs - xs.min()) / max(float(np.ptp(xs)), 1e-9)  # 0..1 along the pass
        extra = np.tan(a + (b - a) * t)[:, None] * ys[None, :]
    elif across == "saddle":
        r = float(rng.uniform(80, 300)) * float(rng.choice([-1, 1]))  # across, either way
        bow = 10.0 * (2 * (xs - xs.mean()) / max(float(np.ptp(xs)), 1e-9)) ** 2 * np.sign(r)
        extra = bow[:, None] - (ys**2)[None, :] / (2 * r)  # along: a 10 mm bow the other way
    else:
        extra = np.zeros((len(xs), len(ys)))
    z = zz[:, None] + extra
    z = z - z.min() + 25.0  # the bottom stays 25 mm below the lowest point
    v, f = heightfield_solid((xs - xs.mean()) * MM, ys * MM, z * MM)
    return from_arrays(v, f, name=f"random_surface_{across}")


#: The kinds of :func:`closed_shape`.
CLOSED_SHAPES = ("box", "cylinder", "blob", "cup", "pocket", "bracket")


def closed_shape(rng: np.random.Generator, kind: str = "blob") -> Part:
    """A procedural closed solid resting on z = 0, centred on x = y = 0, for coverage
    planning: "box" (sides 80–300 mm, turned about Z by up to 90°), "cylinder" (Ø 60–160 mm,
    60–200 mm long, standing or lying along a random horizontal axis), "blob" (a sphere
    squashed to 120–300 × 100–250 × 60–160 mm and dented and bulged by 6 smooth random
    Gaussian bumps, its lowest 5 % pressed flat to stand on), or "cup" (a thin-walled cup,
    Ø 60–140 mm at its base, its mouth 0.8–1.2 times that, 60–180 mm tall, walls 3–6 mm,
    standing open side up or lying open to a random horizontal side: an inside seen only
    through its mouth), "pocket" (a block 100–250 × 80–200 mm, 30–80 mm tall, with a
    rectangular pocket inside walls 5–20 mm thick, its floor 5 mm up to 60 % of the height;
    a housing or a tray) or "bracket" (an L: a plate 120–250 × 60–160 mm, 5–15 mm thick,
    and at one end a wall 5–15 mm thick, 50–150 mm tall); the last two turned about Z by
    up to 90°, their walls steep to 0.5 mm."""
    if kind not in CLOSED_SHAPES:
        raise ValueError(f"closed_shape(kind={kind!r}): use one of {CLOSED_SHAPES}")
    if kind == "box":
        m = trimesh.creation.box(extents=rng.uniform(80, 300, 3) * MM)
        m.apply_transform(
            trimesh.transformations.rotation_matrix(rng.uniform(0, math.pi / 2), [0, 0, 1])
        )
    elif kind == "cylinder":
        r, h = rng.uniform(30, 80) * MM, rng.uniform(60, 200) * MM
        m = trimesh.creation.cylinder(radius=r, height=h, sections=96)
        if rng.random() < 0.5:  # lying on its side
            m.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
            m.apply_transform(
                trimesh.transformations.rotation_matrix(rng.uniform(0, math.pi), [0, 0, 1])
            )
    elif kind in ("pocket", "bracket"):
        if kind == "pocket":
            lx, ly = rng.uniform(100, 250), rng.uniform(80, 200)
            height, rim = rng.uniform(30, 80), rng.uniform(5, 20)
            floor_z = rng.uniform(5, 0.6 * height)

            def axis(n: float) -> np.ndarray:
                return np.array([0, rim, rim + 0.5, n - rim - 0.5, n - rim, n]) - n / 2

            xs, ys = axis(lx), axis(ly)
            z = np.full((6, 6), height)
            z[2:4, 2:4] = floor_z
        else:
            lx, ly = rng.uniform(120, 250), rng.uniform(60, 160)
            plate, wall_h, wall_t = rng.uniform(5, 15), rng.uniform(50, 150), rng.uniform(5, 15)
            xs = np.array([0, wall_t, wall_t + 0.5, lx]) - lx / 2
            ys = np.array([-ly / 2, ly / 2])
            z = np.array([[wall_h, wall_h], [wall_h, wall_h], [plate, plate], [plate, plate]])
        m = trimesh.Trimesh(*heightfield_solid(xs * MM, ys * MM, z * MM))
        m.apply_transform(
            trimesh.transformations.rotation_matrix(rng.uniform(0, math.pi / 2), [0, 0, 1])
        )
    elif kind == "cup":
        r0, h = rng.uniform(30, 70), rng.uniform(60, 180)
        r1, wall, floor = r0 * rng.uniform(0.8, 1.2), rng.uniform(3, 6), rng.uniform(4, 8)
        t = np.linspace(0.0, h, 48)
        r_out = r0 + (r1 - r0) * t / h
        inner = t >= floor
        prof = np.concatenate(
            [
                [[0.0, 0.0]],
                np.stack([r_out, t], 1),
                np.stack([r_out[inner][::-1] - wall, t[inner][::-1]], 1),
                [[0.0, floor]],
            ]
        )
        m = trimesh.creation.revolve(prof * MM, sections=128)
        if rng.random() < 0.5:  # lying on its side
            m.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
            m.apply_transform(
                trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * math.pi), [0, 0, 1])
            )
    else:
        m = trimesh.creation.icosphere(subdivisions=4)
        v = m.vertices.copy()
        bump = np.zeros(len(v))
        for _ in range(6):
            c = rng.normal(size=3)
            c /= np.linalg.norm(c)
            bump += rng.uniform(-0.25, 0.25) * np.exp(-np.sum((v - c) ** 2, 1) / 0.3)
        v *= (1.0 + bump)[:, None]
        v *= np.array([rng.uniform(60, 150), rng.uniform(50, 125), rng.uniform(30, 80)]) * MM
        z_cut = v[:, 2].min() + 0.05 * float(np.ptp(v[:, 2]))
        v[:, 2] = np.maximum(v[:, 2], z_cut)
        m = trimesh.Trimesh(v, m.faces)
    m.apply_translation([-m.bounds[:, 0].mean(), -m.bounds[:, 1].mean(), -m.bounds[0, 2]])
    return from_arrays(m.vertices, m.faces, name=f"{kind}")


BUILDERS: dict[str, Callable[[], Part]] = {
    "car_door": car_door,
    "drone_body": drone_body,
    "pen_holder": pen_holder,
    "training_piece": training_piece,
}


def names() -> list[str]:
    """Names of the built-in parts."""
    return sorted(BUILDERS)


def get(name: str) -> Part:
    """Build a built-in part by name (see :func:`names`)."""
    from .errors import PluginNotFoundError

    if name not in BUILDERS:
        raise PluginNotFoundError("built-in parts", name, names(), what="built-in part")
    return BUILDERS[name]()
