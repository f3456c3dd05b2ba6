"""Where the coverage plans' distance error comes from: each profile's errors along its laser
line split into a constant (the standoff), a tilt across the line (the roll left short of
level), a curvature across the line, and the rest (noise, edges, a line over two faces).

For each part, ``plan_coverage`` then ``plan_passes(..., roll="each", way="each")`` (as
``inspectsdk plan --passes coverage`` plans), a noisy scan (seed 0), and its cloud (every 8th
ray). Within each profile the distance errors e are fitted by least squares in the line's
coordinate x (sensor frame x_s): e ~ a, then e ~ a + b x, then e ~ a + b x + c x². The sum of
e² splits exactly into what the constant explains (**standoff**), what the tilt adds
(**tilt**), what the curvature adds (**curve**) and what is left (**rest**). The tilt's part
is told by the profile's roll: **unrolled** (the pass kept without the roll: its level plan
covered clearly more, ``choose_plans``), **at limit** (rolled to
``EnvConfig.roll_limit_rad``), **short** (rolled, not to level: the hold-back turned it back
where the housing would meet the part or the table, or the roll is still turning).

Printed: distance MAE and RMS of the cloud [mm], and each part's share of the summed e².
The held-out shapes are those of ``surface_coverage.py`` (their own seed); this script
measures, it tunes nothing.

    python benchmarks/distance_error.py [--parts pen_holder,drone_body] [--shapes 3]
        [--kinds box,cylinder,...]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _common import machine
from surface_coverage import HELD_OUT_SEED

from inspectsdk import SensorSpec, evaluate, parts, plan_coverage, plan_passes
from inspectsdk.scan import EnvConfig

CAUSES = ("standoff", "unrolled", "at limit", "short", "curve", "rest")


def split_profiles(m, plan, roll_limit_rad: float) -> dict[str, float]:
    """The summed squared distance error [m²] of scan ``m``'s cloud by cause (:data:`CAUSES`),
    the fits taken within each (pass, profile) of ``plan``."""
    e = m.cloud_distance_errors_m.astype(np.float64)
    key = m.cloud_pass.astype(np.int64) * 10_000_000 + m.cloud_profile.astype(np.int64)
    order = np.argsort(key, kind="stable")
    e, key = e[order], key[order]
    pas, prof = m.cloud_pass[order].astype(np.int64), m.cloud_profile[order].astype(np.int64)
    pts = m.cloud_points[order].astype(np.float64)
    x = np.empty(len(e))
    roll = np.empty(len(e))
    rolled = np.empty(len(e), dtype=bool)
    for i, t in enumerate(plan):
        sel = pas == i
        if not sel.any():
            continue
        T = t.T_part_sensor[prof[sel]]
        x[sel] = np.einsum("kj,kj->k", T[:, :3, 0], pts[sel] - T[:, :3, 3])
        roll[sel] = t.roll_rad[prof[sel]]
        rolled[sel] = bool(np.any(t.roll_rad != 0))
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])

    def sums(v: np.ndarray) -> np.ndarray:
        return np.add.reduceat(v, start)

    S = np.stack([sums(x**k) for k in range(5)])  # (5, g)
    Tm = np.stack([sums(x**k * e) for k in range(3)])  # (3, g)
    E2 = sums(e * e)
    n = S[0]

    def sse(order_: int) -> np.ndarray:
        """Each profile's residual sum of squares after a polynomial fit of that order."""
        k = order_ + 1
        A = np.stack([np.stack([S[i + j] for j in range(k)], -1) for i in range(k)], -2)
        b = np.stack([Tm[i] for i in range(k)], -1)
        A = A + 1e-18 * np.eye(k)  # a profile whose points lie at one x
        coef = np.linalg.solve(A, b[..., None])[..., 0]
        return E2 - np.einsum("gi,gi->g", coef, b)

    fit = n >= 4  # too few points to tell a curve from noise: all "rest"
    s0, s1, s2 = sse(0), sse(1), sse(2)
    s0, s1, s2 = (np.where(fit, np.maximum(v, 0.0), E2) for v in (s0, s1, s2))
    s1, s2 = np.minimum(s1, s0), np.minimum(np.minimum(s2, s1), s0)
    tilt = s0 - s1
    g_roll, g_rolled = roll[start], rolled[start]
    at_limit = g_rolled & (np.abs(g_roll) >= roll_limit_rad - math.radians(0.5))
    return {
        "standoff": float((np.where(fit, E2 - s0, 0.0)).sum()),
        "unrolled": float(tilt[~g_rolled].sum()),
        "at limit": float(tilt[at_limit].sum()),
        "short": float(tilt[g_rolled & ~at_limit].sum()),
        "curve": float((s1 - s2).sum()),
        "rest": float(s2.sum()),
    }


def row(name: str, part, sensor: SensorSpec) -> str:
    passes = plan_coverage(part, sensor)
    plan = plan_passes(part, passes, sensor, roll="each", way="each")
    m = evaluate(part, plan, sensor, seed=0)
    split = split_profiles(m, plan, EnvConfig.roll_limit_rad)
    total = sum(split.values())
    e = m.cloud_distance_errors_m.astype(np.float64)
    mae, rms = 1e3 * float(np.abs(e).mean()), 1e3 * math.sqrt(float((e * e).mean()))
    shares = "".join(f"{100 * split[c] / max(total, 1e-30):>10.1f}%" for c in CAUSES)
    return f"{name:<14}{len(passes):>7}{mae:>10.3f}{rms:>10.3f}{shares}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="pen_holder,drone_body")
    ap.add_argument("--shapes", type=int, default=3, help="held-out shapes of each kind")
    ap.add_argument("--kinds", default=",".join(parts.CLOSED_SHAPES), help="shape kinds")
    args = ap.parse_args()
    sensor = SensorSpec()
    print(f"# distance error by cause, {machine()}")
    print(
        f"{'part':<14}{'passes':>7}{'MAE mm':>10}{'RMS mm':>10}"
        + "".join(f"{c:>11}" for c in CAUSES)
    )
    shapes = [
        (f"{kind} {k}", parts.closed_shape(np.random.default_rng([HELD_OUT_SEED, k]), kind))
        for kind in (k for k in args.kinds.split(",") if k)
        for k in range(args.shapes)
    ]
    builtin = [(n, parts.get(n)) for n in args.parts.split(",") if n]
    for name, part in shapes + builtin:
        print(row(name, part, sensor), flush=True)


if __name__ == "__main__":
    main()
