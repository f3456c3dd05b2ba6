"""Training piece (1050 × 150 × 50 mm): the surface the policy was trained on (with random
procedural surfaces); scan it with every planner and write the report.

    python examples/training_piece.py      # writes out/examples/training_piece/
"""

from _common import out_dir, sensor

import inspectsdk as isk
from inspectsdk.report import write_report


def main() -> None:
    out = out_dir("training_piece")
    part, s = isk.parts.training_piece(), sensor()
    passes = [isk.centre_pass(part)]
    scored = {}
    for p in ("default", "feedback", "straight"):
        plan = isk.plan_passes(part, passes, s, policy=p)
        scored[p] = (plan, isk.evaluate(part, plan, s))
        m = scored[p][1]
        print(
            f"{p:<9} distance MAE {m.distance_mae_mm:6.3f} mm  orientation MAE "
            f"{m.orientation_mae_deg:6.3f}°  status {plan[0].status}"
        )
    write_report(out, part, scored, main="default")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
