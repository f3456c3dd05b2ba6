"""Is the feedback controller tuned? Its gains on D - W_d and α, and [ours] its look at the
surface ahead (``EnvConfig.preview_m``, weight w_ahead), scored on the held-out procedural
surfaces (the selection set of ``inspectsdk train``: scan metrics at 256 rays, points
pooled) and on the three single-pass parts (full N, noise, seed 0).

Tuning belongs on the held-out surfaces; the parts' columns show what it changes there.
``env.feedback_law``'s defaults are the tuned gains (g_d 1.0, g_alpha 0.5); before this
table they were 0.5 and 0.5 (first row).

    python benchmarks/controller_gains.py
"""

from __future__ import annotations

from dataclasses import replace

from _common import machine

import inspectsdk as isk
from inspectsdk.policy import FeedbackPolicy
from inspectsdk.train import TrainConfig, validation_metrics, validation_surfaces

# (g_d, g_alpha, preview_m, w_ahead)
ROWS = (
    (0.5, 0.5, 0.0, 0.0),
    (1.0, 0.5, 0.0, 0.0),
    (0.5, 1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, 0.0),
    (0.75, 0.75, 0.0, 0.0),
    (1.0, 0.5, 0.003, 0.5),
    (1.0, 0.5, 0.005, 0.5),
    (1.0, 0.5, 0.008, 0.5),
    (1.0, 0.5, 0.005, 0.3),
)
PARTS = ("training_piece", "pen_holder", "drone_body")


def main() -> None:
    base, sensor = TrainConfig().env, isk.SensorSpec()
    surfaces = validation_surfaces()
    parts = {name: isk.parts.get(name) for name in PARTS}
    print(f"machine: {machine()}")
    print("distance MAE mm / orientation MAE deg")
    for g_d, g_alpha, preview, w in ROWS:
        cfg = replace(base, preview_m=preview)
        policy = FeedbackPolicy(sensor, cfg, g_d=g_d, g_alpha=g_alpha, w_ahead=w)
        h = validation_metrics(policy, surfaces, sensor, cfg, n_points=256)
        row = [
            f"g_d {g_d:4.2f} g_alpha {g_alpha:4.2f} preview {preview * 1e3:3.0f} mm "
            f"w {w:3.1f}: held-out {h['distance_mae_mm']:.3f} / {h['orientation_mae_deg']:.3f}"
        ]
        for name, part in parts.items():
            plan = isk.plan_passes(
                part, isk.default_passes(part, sensor), sensor, policy, config=cfg
            )
            m = isk.evaluate(part, plan, sensor, seed=0)
            row.append(f"{name} {m.distance_mae_mm:.3f} / {m.orientation_mae_deg:.3f}")
        print("  " + "  ".join(row), flush=True)


if __name__ == "__main__":
    main()
