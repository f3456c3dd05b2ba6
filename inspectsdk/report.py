"""The scan report: PNG figures and one HTML page that shows them.

    write_report("out/pen_holder", part, {"default": (plan, metrics), "straight": ...})

Figures, in the spirit of the paper's: sensor height and pitch along each pass for every
planner; histograms and boxplots of the distance and orientation errors per planner; the
point cloud coloured by distance error (top view); the point-density map; the trajectory over
the part in 3-D. matplotlib runs with its non-interactive Agg backend.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import Metrics
from .part import Part
from .plan import Plan
from .report_3d import SetupMotion

log = logging.getLogger(__name__)

Results = Mapping[str, tuple[Plan, Metrics]]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _profile_along(plan: Plan, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance along the pass [mm], sensor height above the pass start [mm], pitch [deg]."""
    tr = plan[k]
    p = tr.scan_pass
    rel = tr.T_part_sensor[:, :3, 3] - np.asarray(p.start)
    u = rel @ p.direction * 1e3
    h = rel @ -p.approach_unit * 1e3
    return u, h, np.degrees(tr.pitch_rad)


def fig_height_pitch(results: Results, path: Path, max_passes: int = 3) -> None:
    plt = _plt()
    n = min(max_passes, min(len(plan) for plan, _ in results.values()))
    fig, axes = plt.subplots(2, n, figsize=(5.5 * n, 6), squeeze=False, sharex="col")
    for k in range(n):
        rolled = False
        for name, (plan, _) in results.items():
            u, h, pitch = _profile_along(plan, k)
            axes[0, k].plot(u, h, label=name, lw=1.2)
            line = axes[1, k].plot(u, pitch, label=name, lw=1.2)[0]
            roll = np.degrees(plan[k].roll_rad)
            if roll.any():  # the roll beside the pitch, dashed, in the same colour
                axes[1, k].plot(u, roll, ls="--", color=line.get_color(), lw=1.0)
                rolled = True
        axes[0, k].set_title(f"pass {k}")
        axes[0, k].set_ylabel("sensor height above pass start [mm]")
        axes[1, k].set_ylabel("pitch, roll dashed [deg]" if rolled else "pitch [deg]")
        axes[1, k].set_xlabel("advance along the pass [mm]")
        for ax in axes[:, k]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend()
    fig.suptitle("Sensor height and pitch along the passes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_errors(results: Results, path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    rng = np.random.default_rng(0)
    dist, ori, names = [], [], []
    for name, (_, m) in results.items():
        d = m.distance_errors_m * 1e3
        o = np.degrees(m.orientation_errors_rad)
        if len(d) > 200_000:  # plotting sample; the statistics in the titles use all points
            pick = rng.choice(len(d), 200_000, replace=False)
            d, o = d[pick], o[pick]
        dist.append(d)
        ori.append(o)
        names.append(f"{name}\nMAE {m.distance_mae_mm:.2f} mm / {m.orientation_mae_deg:.2f}°")
    bins_d = np.linspace(-30, 30, 121)
    bins_o = np.linspace(-45, 45, 121)
    for d, o, name in zip(dist, ori, results, strict=True):
        axes[0, 0].hist(d, bins=bins_d, alpha=0.5, label=name, density=True)
        axes[0, 1].hist(o, bins=bins_o, alpha=0.5, label=name, density=True)
    axes[0, 0].set_xlabel("distance error z_s − W_d [mm]")
    axes[0, 1].set_xlabel("orientation error (pitch plane) [deg]")
    for ax in axes[0]:
        ax.set_ylabel("density")
        ax.legend()
        ax.grid(alpha=0.3)
    axes[1, 0].boxplot(dist, showfliers=False)
    axes[1, 0].set_xticks(range(1, len(names) + 1), names, fontsize=8)
    axes[1, 0].set_ylabel("distance error [mm]")
    axes[1, 1].boxplot(ori, showfliers=False)
    axes[1, 1].set_xticks(range(1, len(names) + 1), names, fontsize=8)
    axes[1, 1].set_ylabel("orientation error [deg]")
    for ax in axes[1]:
        ax.axhline(0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
    fig.suptitle("Distance and orientation errors over all valid points")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_cloud(part: Part, m: Metrics, name: str, path: Path) -> None:
    """The cloud coloured by distance error, from above (x–y) and from the front (x–z)."""
    plt = _plt()
    p = m.cloud_points * 1e3
    e = m.cloud_distance_errors_m * 1e3
    if len(p) > 300_000:
        pick = np.random.default_rng(0).choice(len(p), 300_000, replace=False)
        p, e = p[pick], e[pick]
    b = part.bounds * 1e3
    ext = np.maximum(b[1] - b[0], 1e-9)
    top, front = ext[1] / ext[0], ext[2] / ext[0]
    fig, axes = plt.subplots(
        2,
        1,
        figsize=(11, max(2.0, 10 * top) + max(1.5, 10 * front) + 1.5),
        height_ratios=[max(top, 0.15), max(front, 0.1)],
        layout="constrained",
    )
    lim = max(1.0, float(np.percentile(np.abs(e), 99))) if len(e) else 1.0
    sc = None
    for ax, (i, j), view in zip(axes, ((0, 1), (0, 2)), ("top", "front"), strict=True):
        order = np.argsort(p[:, 3 - i - j])  # the nearer points drawn last
        if view == "front":
            order = order[::-1]
        sc = ax.scatter(
            p[order, i], p[order, j], c=e[order], s=0.3, cmap="coolwarm", vmin=-lim, vmax=lim,
            rasterized=True,
        )  # fmt: skip
        ax.set_aspect("equal")
        ax.set_xlim(b[0, i], b[1, i])
        ax.set_ylim(b[0, j], b[1, j])
        ax.set_xlabel("xyz"[i] + " [mm]")
        ax.set_ylabel("xyz"[j] + " [mm]")
        ax.set_title(f"{view} view", fontsize=9)
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="distance error [mm]", shrink=0.8)
    fig.suptitle(f"Scanned points coloured by distance error ({name})")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_joints(robot: Any, trajectory: Any, path: Path) -> None:
    """Each joint's position and velocity over the motion against its limits (dashed);
    the scan passes shaded."""
    plt = _plt()
    d = robot.description
    t, q, qd = trajectory.t, trajectory.q, trajectory.qd
    n = q.shape[1]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, layout="constrained")
    for k in range(n):
        line = axes[0].plot(t, np.degrees(q[:, k]), lw=1.0, label=trajectory.joint_names[k])[0]
        c = line.get_color()
        for lim in (d.lower[k], d.upper[k]):
            if abs(lim) < 100:  # a continuous joint's huge limits stay off the plot
                axes[0].axhline(np.degrees(lim), color=c, ls="--", lw=0.6)
        axes[1].plot(t, np.degrees(qd[:, k]) / np.degrees(d.velocity[k]), lw=1.0, color=c)
    axes[1].axhline(1.0, color="k", ls="--", lw=0.6)
    axes[1].axhline(-1.0, color="k", ls="--", lw=0.6)
    scanning = trajectory.pass_index >= 0
    for ax in axes:
        ax.fill_between(t, 0, 1, where=scanning, color="0.9", transform=ax.get_xaxis_transform())
    axes[0].set_ylabel("position [deg] (limits dashed)")
    axes[1].set_ylabel("velocity / its limit")
    axes[1].set_xlabel("time [s] (grey: scanning)")
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(n, 6))
    fig.suptitle(f"{d.name} joints over the motion ({trajectory.duration_s:.1f} s)")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _pass_table(plan: Plan, m: Metrics, trajectory: Any, setups: Sequence[SetupMotion] = ()) -> str:
    """One row per pass: its setup (where split), profiles, length, robot time, status and
    the cloud's errors."""
    # pass → (its setup, its motion, its index in that motion)
    where = {k: (-1, trajectory, k) for k in range(len(plan))}
    for j, setup in enumerate(setups):
        where.update({k: (j, setup.trajectory, i) for i, k in enumerate(setup.passes)})
    rows = []
    for k, tr in enumerate(plan):
        sel = m.cloud_pass == k
        ed = np.abs(m.cloud_distance_errors_m[sel].astype(float)) * 1e3
        ea = np.degrees(np.abs(m.cloud_orientation_errors_rad[sel].astype(float)))
        j, motion, i = where[k]
        secs = "—"
        if motion is not None:
            pt = motion.profile_t[motion.profile_pass == i]
            secs = f"{pt[-1] - pt[0]:.2f}" if len(pt) else "—"
        d, a = (f"{x.mean():.3f}" if len(x) else "—" for x in (ed, ea))
        setup_cell = f"<td>{j + 1 if j >= 0 else '—'}</td>" if setups else ""
        rows.append(
            f"<tr><td>{k}</td>{setup_cell}<td>{len(tr)}</td>"
            f"<td>{1e3 * tr.scan_pass.length_m:.0f}</td>"
            f"<td>{secs}</td><td>{html.escape(tr.status)}</td><td>{d}</td><td>{a}</td>"
            f"<td>{int(sel.sum()):,}</td></tr>"
        )
    return (
        "<h2>Passes</h2><table><tr><th>pass</th>"
        + ("<th>setup</th>" if setups else "")
        + "<th>profiles</th><th>length [mm]</th>"
        "<th>robot time [s]</th><th>status</th><th>distance MAE [mm]</th>"
        "<th>orientation MAE [°]</th><th>cloud points</th></tr>" + "".join(rows) + "</table>"
        "<p>Per-pass errors over the cloud's points (scan.ply).</p>"
    )


def fig_density(plan: Plan, m: Metrics, name: str, path: Path) -> None:
    plt = _plt()
    n = len(m.density_maps)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(max(8.0, 4.5 * cols), 1.2 + 3.2 * rows),
        squeeze=False,
        layout="constrained",  # room for the two-line title above the panels' own
    )
    vmax = max(1, max(int(d.max()) for d in m.density_maps))
    im = None
    for k, d in enumerate(m.density_maps):
        ax = axes[k // cols, k % cols]
        show = np.ma.masked_less(d.T.astype(float) / m.cell_mm**2, 0)
        im = ax.imshow(
            show,
            origin="lower",
            aspect="auto",
            cmap="viridis",
            vmin=0,
            vmax=vmax / m.cell_mm**2,
            extent=(
                0,
                d.shape[0] * m.cell_mm,
                -d.shape[1] * m.cell_mm / 2,
                d.shape[1] * m.cell_mm / 2,
            ),
        )
        ax.set_title(f"pass {k}", fontsize=9)
        ax.set_xlabel("along the pass [mm]", fontsize=8)
        ax.set_ylabel("along the line [mm]", fontsize=8)
    for k in range(n, rows * cols):
        axes[k // cols, k % cols].axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes, label="points per mm²", shrink=0.8)
    fig.suptitle(
        f"Point density per pass strip ({name})\nwhite: no part under the strip; "
        f"dark: part not scanned; strip coverage {100 * m.coverage:.1f} %"
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_coverage(part: Part, m: Metrics, name: str, path: Path, most: int = 60_000) -> None:
    """The part's surface, as its coverage samples: left, covered or uncovered and why;
    right, each face coloured by the mean absolute distance error of the scan points on it
    (grey: no point)."""
    from scipy.spatial import cKDTree

    from .coverage import REASON_COLOURS, REASONS

    colours = ("#2e9e44", *REASON_COLOURS)  # covered, then each reason
    plt = _plt()
    cov = m.coverage_map
    s = cov.samples
    rng = np.random.default_rng(0)
    pick = rng.choice(len(s), most, replace=False) if len(s) > most else np.arange(len(s))
    p = s.points[pick] * 1e3
    reason = np.full(len(s), -1)
    if len(s):
        reason[~cov.covered] = cov.reason_of_missed
    fig = plt.figure(figsize=(14, 6.5), layout="constrained")
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for i, label in enumerate(("covered", *REASONS)):
        sel = reason[pick] == i - 1
        if sel.any():
            share = float(s.area_m2[reason == i - 1].sum() / max(cov.region_m2, 1e-12))
            ax.scatter(*p[sel].T, s=0.5, c=colours[i], label=f"{label} {100 * share:.1f}%")
    ax.legend(loc="upper left", fontsize=7, markerscale=12)
    ax.set_title(f"Surface coverage {100 * cov.share:.1f}% ({name})", fontsize=10)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    err = np.full(len(part.faces), np.nan)
    q, e = m.cloud_points, np.abs(m.cloud_distance_errors_m) * 1e3
    if len(q) and len(s):
        sub = rng.choice(len(q), min(len(q), 300_000), replace=False)
        _, near = cKDTree(s.points).query(q[sub], workers=-1)
        face = s.faces[near]
        n = np.bincount(face, minlength=len(part.faces))
        tot = np.bincount(face, weights=e[sub], minlength=len(part.faces))
        err[n > 0] = tot[n > 0] / n[n > 0]
    fe = err[s.faces[pick]] if len(s) else np.zeros(0)
    seen = np.isfinite(fe)
    ax2.scatter(*p[~seen].T, s=0.5, c="0.8")
    vmax = max(0.05, float(np.nanpercentile(fe, 98))) if seen.any() else 1.0
    sc = ax2.scatter(*p[seen].T, s=0.5, c=fe[seen], cmap="magma_r", vmin=0, vmax=vmax)
    fig.colorbar(sc, ax=ax2, shrink=0.6, label="mean |distance error| of the face [mm]")
    ax2.set_title("Distance error on the part", fontsize=10)
    for a in (ax, ax2):
        a.set_xlabel("x [mm]", fontsize=8)
        a.set_ylabel("y [mm]", fontsize=8)
        a.set_zlabel("z [mm]", fontsize=8)
        a.set_box_aspect(tuple(np.maximum(np.ptp(part.bounds, axis=0), 1e-6)))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_trajectory_3d(part: Part, plan: Plan, name: str, path: Path) -> None:
    plt = _plt()
    from .report_3d import display_mesh

    fig = plt.figure(figsize=(10, 7))
    ax = fig.add_subplot(projection="3d")
    b = part.bounds
    mesh = display_mesh(part, 20_000)  # the mesh itself, decimated for matplotlib
    v = np.asarray(mesh.vertices) * 1e3
    ax.plot_trisurf(
        v[:, 0], v[:, 1], v[:, 2], triangles=mesh.faces, color="0.75", alpha=0.5, linewidth=0
    )
    tops = []
    for k, tr in enumerate(plan):
        if len(tr) == 0:  # stopped at its start
            continue
        o = tr.T_part_sensor[:, :3, 3] * 1e3
        tops.append(o[:, 2].max())
        ax.plot(o[:, 0], o[:, 1], o[:, 2], lw=1.5, label=f"pass {k}" if k < 6 else None)
        idx = np.linspace(0, len(o) - 1, 12).astype(int)
        z = tr.T_part_sensor[idx, :3, 2] * 40
        ax.quiver(
            o[idx, 0],
            o[idx, 1],
            o[idx, 2],
            z[:, 0],
            z[:, 1],
            z[:, 2],
            color="k",
            lw=0.6,
            arrow_length_ratio=0.15,
        )
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    span = max((b[1] - b[0])[:2].max() * 1e3, max(tops, default=0.0))
    c = b.mean(axis=0) * 1e3
    ax.set_xlim(c[0] - span / 2, c[0] + span / 2)
    ax.set_ylim(c[1] - span / 2, c[1] + span / 2)
    ax.set_zlim(0, max(tops) * 1.05)
    ax.set_box_aspect((1, 1, max(tops) * 1.05 / span))
    ax.set_title(f"Sensor trajectory over the part ({name}; arrows: optical axis)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scene(
    part: Part,
    plan: Plan,
    m: Metrics,
    robot: Any,
    trajectory: Any,
    T_base_part: Any,
    setups: Sequence[SetupMotion] = (),
) -> tuple[str, str]:
    """The 3-D view's HTML and the script tag of plotly.js; a note where plotly is missing."""
    import importlib.util

    from . import report_3d

    if importlib.util.find_spec("plotly") is None:  # it comes with the report extra
        return "<p>(the 3-D view needs plotly: pip install 'inspectsdk[report]')</p>", ""
    fig = report_3d.scene_figure(part, plan, m, robot, trajectory, T_base_part, setups=setups)
    drawn = ""
    if setups:
        drawn = f", the passes coloured by setup ({len(setups)} setups)"
        if robot is not None:
            drawn += ", the robot at each setup's first profile, in the part's frame"
    elif robot is not None:
        drawn = ", the robot at its first and last profile"
    what = (
        "The part coloured by surface coverage or distance error (buttons), the scan "
        "coloured by distance error, what was missed and why, the passes and sensor frames"
        + drawn
        + ". Drag to turn, scroll to zoom, click the legend to hide or show."
    )
    div = f"<h2>3-D view</h2><p>{html.escape(what)}</p>{report_3d.scene_html(fig)}"
    return div, f"<script>{_ERRORS_JS}</script><script>{report_3d.plotlyjs()}</script>"


#: Counts the page's script errors and console.error calls into the body's
#: ``data-console-errors`` once the 3-D view is drawn (what a browser test reads).
_ERRORS_JS = (
    "window.inspectsdkErrors=[];"
    "window.addEventListener('error',function(e){inspectsdkErrors.push(String(e.message))});"
    "(function(){var ce=console.error;console.error=function(){"
    "inspectsdkErrors.push(Array.prototype.join.call(arguments,' '));"
    "return ce.apply(console,arguments)}})();"
)


def _uncovered_lines(m: Metrics) -> dict[str, str]:
    """What the main plan's scan left uncovered, by reason, for the summary list."""
    cov = m.coverage_map
    what = "of the visible region" if cov.default_region else "of the region"
    lines = {"surface coverage": f"{100 * cov.share:.1f}% {what} ({1e4 * cov.region_m2:.1f} cm²)"}
    for reason, a in cov.uncovered_m2.items():
        if a > 0:
            lines[f"uncovered, {reason}"] = f"{1e4 * a:.2f} cm² ({100 * a / cov.region_m2:.1f}%)"
    return lines


def write_report(
    out: str | Path,
    part: Part,
    results: Results,
    main: str | None = None,
    extra: Mapping[str, str] | None = None,
    figures: Sequence[tuple[str, str, Callable[[Path], None]]] = (),
    *,
    robot: Any = None,
    trajectory: Any = None,
    T_base_part: np.ndarray | None = None,
    setups: Sequence[SetupMotion] = (),
) -> Path:
    """Write the figures and ``report.html`` into ``out``; returns the HTML's path.

    The page opens with an interactive 3-D view (:mod:`inspectsdk.report_3d`, plotly.js
    inlined: no server, no internet), then the summary, a table per pass and the figures.

    Args:
        results: planner name → (plan, metrics); ``main`` names the one shown in the 3-D
            view, the cloud, density and trajectory figures (the first by default).
        extra: more lines for the summary table (label → text).
        figures: more figures, as (file name, title, draw(path)); the placement search's
            reachability map, for one.
        robot, trajectory, T_base_part: the robot, its timed motion of the main plan and the
            part's pose: the 3-D view draws the robot, and figures show the joints against
            their limits.
        setups: the main plan's setups where it is split (``trajectory`` then None): the
            pass table says each pass's setup and robot time, and the 3-D view draws each
            setup's passes in a colour of its own and ``robot`` at its first profile.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    main = main or next(iter(results))
    plan, m = results[main]
    figs = [
        (
            "height_pitch.png",
            "Sensor height and pitch along the passes",
            lambda p: fig_height_pitch(results, p),
        ),
        ("errors.png", "Distance and orientation errors", lambda p: fig_errors(results, p)),
        ("cloud.png", "Point cloud, top view", lambda p: fig_cloud(part, m, main, p)),
        ("density.png", "Point density", lambda p: fig_density(plan, m, main, p)),
        (
            "coverage.png",
            "Surface coverage and distance error on the part",
            lambda p: fig_coverage(part, m, main, p),
        ),
        (
            "trajectory_3d.png",
            "Trajectory over the part",
            lambda p: fig_trajectory_3d(part, plan, main, p),
        ),
        *figures,
    ]
    if robot is not None and trajectory is not None:
        title = "Joints against their limits"
        figs.append(("joints.png", title, lambda p: fig_joints(robot, trajectory, p)))
    for k, setup in enumerate(setups, 1):
        if robot is not None and setup.trajectory is not None:
            title = f"Joints against their limits, setup {k}"
            figs.append(
                (f"setup{k}_joints.png", title, partial(fig_joints, robot, setup.trajectory))
            )
    for name, _, draw in figs:
        draw(out / name)
    rows = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{r.distance_mae_mm:.3f}</td>"
        f"<td>{r.distance_median_mm:.3f}</td><td>{r.merged_distance_mae_mm:.3f}</td>"
        f"<td>{r.orientation_mae_deg:.3f}</td>"
        f"<td>{r.orientation_median_deg:.3f}</td><td>{r.incidence_mae_deg:.3f}</td>"
        f"<td>{100 * r.surface_coverage:.1f} %</td><td>{100 * r.coverage:.1f} %</td>"
        f"<td>{r.spacing_mean_mm:.3f}</td><td>{r.n_points:,}</td></tr>"
        for n, (_, r) in results.items()
    )
    extra = {**(extra or {}), **_uncovered_lines(m)}
    more = "".join(f"<li>{html.escape(k)}: {html.escape(v)}</li>" for k, v in extra.items())
    body = "".join(
        f"<h2>{html.escape(t)}</h2><img src='{n}' alt='{html.escape(t)}'>" for n, t, _ in figs
    )
    scene, js = _scene(part, plan, m, robot, trajectory, T_base_part, setups)
    page = f"""<!doctype html><html><head><meta charset="utf-8">
<title>inspectsdk report: {html.escape(part.name)}</title>{js}
<style>body{{font-family:sans-serif;max-width:1200px;margin:auto}}img{{max-width:100%}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}
</style></head><body>
<h1>Scan report: {html.escape(part.name)}</h1>{scene}
<p>Full-resolution simulated scans (N = {plan.sensor.n_points}, noise on), scored by
inspectsdk.evaluate. Distance error z_s − W_d; orientation error in the pitch plane; incidence:
the full angle between each point's normal and the optical axis.</p>
<table><tr><th>planner</th><th>distance MAE [mm]</th><th>distance median [mm]</th>
<th>merged cloud's distance MAE [mm]</th>
<th>orientation MAE [°]</th><th>orientation median [°]</th><th>incidence MAE [°]</th>
<th>surface coverage</th><th>strip coverage</th>
<th>spacing [mm]</th><th>points</th></tr>{rows}</table><ul>{more}</ul>
{_pass_table(plan, m, trajectory, setups)}{body}</body></html>
"""
    path = out / "report.html"
    path.write_text(page)
    return path
