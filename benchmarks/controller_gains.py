"""Is the controller tuned? Its gains on D - W_d and α, its look at the surface ahead
(``EnvConfig.preview_m``) with the lever pitch (``control.lever_pitch``: the surface's turn fed
forward by ``lever`` and divided by the lever of a pitch step), and the share of each pitch
step's shift of the laser line that the advance makes up for (``hold``,
``control.hold_advance``; the "preview" planner's 0.3 is chosen here). Scored on the held-out
procedural surfaces (the selection set of ``inspectsdk train``: scan metrics at 256 rays,
points pooled) and on the three single-pass parts (full N, noise, seed 0), each with the
pitch jitter of its plans (mean |Δ²θ| between profiles, deg); all with each controller's own
pitch (``pitch_smoothing=0``: ``benchmarks/smoothing.py`` measures the smoothing).

Every row runs on the shipped policy's state (``TrainConfig().env``: the position hidden, D
the profile's median depth) with its preview set by the row. Tuning belongs on the held-out
surfaces (extrusions, whose profiles' median and mean depths agree); the parts' columns
show what it changes there. ``Controller``'s defaults are the tuned gains (g_d 1.0,
g_alpha 0.5). The superseded "weighted" preview law (α and α_ahead weighed) and its rows are
in docs/experiments.md.

    python benchmarks/controller_gains.py
"""

from __future__ import annotations

from dataclasses import replace

from _common import machine

import inspectsdk as isk
from inspectsdk.control import Controller
from inspectsdk.metrics import pitch_jitter_deg
from inspectsdk.rl import TrainConfig
from inspectsdk.rl.selection import validation_metrics, validation_surfaces

# (g_d, g_alpha, preview_m, pitch law, lever feedforward, hold)
ROWS = (
    (0.5, 0.5, 0.0, "", 0.0, 0.0),
    (1.0, 0.5, 0.0, "", 0.0, 0.0),
    (0.5, 1.0, 0.0, "", 0.0, 0.0),
    (1.0, 1.0, 0.0, "", 0.0, 0.0),
    (0.75, 0.75, 0.0, "", 0.0, 0.0),
    (1.0, 0.5, 0.005, "lever", 1.0, 0.0),
    (1.0, 0.5, 0.005, "lever", 0.7, 0.0),
    (1.0, 0.5, 0.005, "lever", 0.5, 0.0),
    (1.0, 0.5, 0.008, "lever", 0.7, 0.0),
    (1.0, 0.5, 0.005, "lever", 0.7, 0.2),
    (1.0, 0.5, 0.005, "lever", 0.7, 0.3),
    (1.0, 0.5, 0.005, "lever", 0.7, 0.5),
    (1.0, 0.5, 0.005, "lever", 0.7, 1.0),
    (1.0, 0.5, 0.0, "", 0.0, 0.3),
)
PARTS = ("training_piece", "pen_holder", "drone_body")


def main() -> None:
    base, sensor = TrainConfig().env, isk.SensorSpec()
    surfaces = validation_surfaces()
    parts = {name: isk.parts.get(name) for name in PARTS}
    print(f"machine: {machine()}")
    print(
        "distance MAE mm / orientation MAE deg / pitch jitter deg / coverage % / profile "
        "spacings within ±50 % of Δs_opt %  (held-out: coverage and spacing are surface means)"
    )
    for g_d, g_alpha, preview, law, w, hold in ROWS:
        cfg = replace(base, preview_m=preview)
        policy = Controller(sensor, cfg, g_d=g_d, g_alpha=g_alpha, lever=w or None, hold=hold)
        h = validation_metrics(policy, surfaces, sensor, cfg, n_points=256)
        label = f"preview {preview * 1e3:3.0f} mm {law:<8} {w:3.1f}" if preview else " " * 25
        row = [
            f"g_d {g_d:4.2f} g_alpha {g_alpha:4.2f} {label} spacing {hold:3.1f}: held-out "
            f"{h['distance_mae_mm']:.3f} / {h['orientation_mae_deg']:.3f} / "
            f"{h['pitch_jitter_deg']:.3f} / {100 * h['coverage']:.1f} / "
            f"{100 * h['spacing_within_50pct']:.1f}"
        ]
        for name, part in parts.items():
            plan = isk.plan_passes(  # the controller's own pitch, as on the held-out surfaces
                part,
                isk.default_passes(part, sensor),
                sensor,
                policy,
                config=cfg,
                pitch_smoothing=0,
                roll=False,  # the paper's task, as the held-out scores
            )
            m = isk.evaluate(part, plan, sensor, seed=0)
            row.append(
                f"{name} {m.distance_mae_mm:.3f} / {m.orientation_mae_deg:.3f} / "
                f"{pitch_jitter_deg(plan):.3f} / {100 * m.coverage:.1f} / "
                f"{100 * m.spacing_within_50pct:.1f}"
            )
        print("  " + "  ".join(row), flush=True)


if __name__ == "__main__":
    main()
