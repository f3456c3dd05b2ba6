"""Drone body (350 × 95 × 65 mm): one pass over facets of +27° and -20°; RL policy vs the
baselines, the UR5 program.

    python examples/drone.py      # writes out/examples/drone/
"""

import numpy as np
from _common import out_dir, sensor

import inspectsdk as isk
from inspectsdk.export import export
from inspectsdk.report import write_report
from inspectsdk.robot import load_robot
from inspectsdk.timing import time_parameterize


def main() -> None:
    out = out_dir("drone")
    part, s = isk.parts.drone_body(), sensor()
    passes = [isk.centre_pass(part)]
    results = {
        p: isk.plan_passes(part, passes, s, policy=p)
        for p in ("default", "feedback", "preview", "straight")
    }
    scored = {p: (plan, isk.evaluate(part, plan, s)) for p, plan in results.items()}
    for p, (_, m) in scored.items():
        print(
            f"{p:<9} distance MAE {m.distance_mae_mm:6.3f} mm  orientation MAE "
            f"{m.orientation_mae_deg:6.3f}°"
        )
    robot = load_robot("ur5", kinematics="pinocchio")
    T_base_part = np.eye(4)
    T_base_part[:3, 3] = [-0.45, -0.11, 0.0]
    joints = robot.solve(results["default"], T_base_part)
    print(joints.report())
    traj = time_parameterize(joints, robot, s)
    export(traj, out / "drone.script")
    write_report(out, part, scored, main="default")
    print(f"UR5 motion {traj.duration_s:.1f} s; wrote {out}")


if __name__ == "__main__":
    main()
