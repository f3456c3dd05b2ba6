"""Pen holder (150 × 75 × 75 mm, PLA): one straight pass with the shipped RL policy, compared
with the feedback controller, the same controller looking 5 mm ahead ("preview") and the
straight baseline, then IK on the UR3e, toppra timing and a URScript program.

    python examples/pen_holder.py      # writes out/examples/pen_holder/
"""

import numpy as np
from _common import out_dir, sensor

import inspectsdk as isk
from inspectsdk.export import export
from inspectsdk.report import write_report
from inspectsdk.robot import load_robot
from inspectsdk.timing import time_parameterize


def main() -> None:
    out = out_dir("pen_holder")
    part, s = isk.parts.pen_holder(), sensor()
    passes = [isk.centre_pass(part)]
    results = {}
    for policy in ("default", "feedback", "preview", "straight"):
        plan = isk.plan_passes(part, passes, s, policy=policy)
        results[policy] = (plan, isk.evaluate(part, plan, s, seed=0))
        m = results[policy][1]
        print(
            f"{policy:<9} distance MAE {m.distance_mae_mm:6.3f} mm  orientation MAE "
            f"{m.orientation_mae_deg:6.3f}°  coverage {100 * m.coverage:5.1f} %"
        )
    plan = results["default"][0]
    robot = load_robot("ur3e", kinematics="placo")
    T_base_part = np.eye(4)
    T_base_part[:3, 3] = [-0.30, -0.13, 0.0]  # on the table under the UR3e's home pose
    joints = robot.solve(plan, T_base_part)
    print(joints.report())
    traj = time_parameterize(joints, robot, s)
    export(traj, out / "pen_holder.script")
    export(traj, out / "pen_holder.csv")
    export(results["default"][1], out / "scan.ply")
    write_report(out, part, results, main="default")
    print(f"UR3e motion {traj.duration_s:.1f} s; wrote {out}")


if __name__ == "__main__":
    main()
