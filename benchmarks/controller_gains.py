"""Is the feedback controller tuned? Its gains on D - W_d and α, scored on the held-out
procedural surfaces (the selection set of ``inspectsdk train``: scan metrics at 256 rays,
points pooled) and on the three single-pass parts (full N, noise, seed 0).

The shipped controller, and the base of the shipped residual policy, uses 0.5 on both
(``env.feedback_law``). Tuning belongs on the held-out surfaces; the parts' columns show
what it would change there.

    python benchmarks/controller_gains.py
"""

from __future__ import annotations

from _common import machine

import inspectsdk as isk
from inspectsdk.env import controller_action, feedback_law
from inspectsdk.train import TrainConfig, validation_metrics, validation_surfaces

GAINS = ((0.5, 0.5), (1.0, 0.5), (0.5, 1.0), (1.0, 1.0), (0.75, 0.75))  # (g_d, g_alpha)
PARTS = ("training_piece", "pen_holder", "drone_body")


def main() -> None:
    cfg, sensor = TrainConfig().env, isk.SensorSpec()
    surfaces = validation_surfaces()
    parts = {name: isk.parts.get(name) for name in PARTS}
    print(f"machine: {machine()}")
    print("distance MAE mm / orientation MAE deg; the shipped gains are the first row")
    for g_d, g_alpha in GAINS:
        law = feedback_law(sensor, cfg, g_d=g_d, g_alpha=g_alpha)

        def policy(obs, law=law):
            return controller_action(obs, law)

        h = validation_metrics(policy, surfaces, sensor, cfg, n_points=256)
        row = [
            f"g_d {g_d:4.2f} g_alpha {g_alpha:4.2f}: held-out "
            f"{h['distance_mae_mm']:.3f} / {h['orientation_mae_deg']:.3f}"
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
