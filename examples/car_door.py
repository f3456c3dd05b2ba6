"""Car door (1440 × 1060 × 190 mm): a boustrophedon raster with the RL policy, compared with
the straight raster. The passes run along the door's height (Y), the direction
``raster_direction`` picks: its lower quarter turns down steeply in Y, and only a slope along
the pass can be followed by the pitch. A UR3e cannot reach the door (the report says where), a
UR10 can with the door standing on a fixture in front of it: IK, toppra timing (the moves
between passes backed away clear of the door), the collision check of the motion (at this
fixture pose the UR10's upper arm and forearm come within the 10 mm margin of the door on the
middle passes), and a URScript program only if it is clear.

    python examples/car_door.py      # writes out/examples/car_door/ (INSPECTSDK_FAST=1: 3 passes)
"""

import numpy as np
from _common import FAST, out_dir, sensor

import inspectsdk as isk
from inspectsdk.export import export
from inspectsdk.report import write_report
from inspectsdk.robot import load_robot
from inspectsdk.timing import time_parameterize


def main() -> None:
    out = out_dir("car_door")
    part, s = isk.parts.car_door(), sensor()
    passes = isk.boustrophedon(part, s, direction=isk.raster_direction(part), overlap=0.2)
    if FAST:
        passes = passes[7:10]
    scored = {}
    for p in ("default", "straight"):
        plan = isk.plan_passes(part, passes, s, policy=p)
        scored[p] = (plan, isk.evaluate(part, plan, s, progress=not FAST))
        m = scored[p][1]
        print(
            f"{p:<9} {len(plan)} passes  distance MAE {m.distance_mae_mm:6.3f} mm  "
            f"orientation MAE {m.orientation_mae_deg:6.3f}°  coverage {100 * m.coverage:.1f} %"
        )
    write_report(out, part, scored, main="default")
    # a 1.4 m door is beyond a UR3e: the reachability report says where
    robot = load_robot("ur3e")
    T = np.eye(4)
    T[:3, 3] = [-0.45, -0.13, -0.1]
    print(robot.solve(scored["default"][0], T).report())
    # the door standing up 0.8 m in front of a UR10, its outer surface towards the base. The
    # program follows the paper's two-DOF plan: rolled about 25° on the door's outer passes,
    # the damped least-squares IK flips the UR10's wrist on two of them here
    ur10 = load_robot("ur10")
    T = np.eye(4)
    T[:3, :3] = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T[:3, 3] = [0.8, 0.0, 0.2]
    two_dof = isk.plan_passes(part, passes, s, policy="paper")
    joints = ur10.solve(two_dof, T, workers=None)
    print(joints.report())
    if joints.ok:
        # given the part, the moves between passes back away clear of it, and the motion is
        # checked for collisions; the fixture stands the door up: no table under the arm here
        traj = time_parameterize(joints, ur10, s, workers=None, part=part, table_z_m=None)
        print(f"UR10 motion {traj.duration_s:.1f} s for {len(traj.profile_t)} profiles")
        report = traj.collisions
        (out / "ur10_collisions.txt").write_text(report.report(most=10_000) + "\n")
        print(report.report(most=4))
        if report.ok:
            export(traj, out / "ur10.script", T_flange_sensor=ur10.description.T_flange_sensor)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
