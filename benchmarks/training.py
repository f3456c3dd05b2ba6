"""Train the default policy from scratch with the shipped config and report what it took.

Prints wall-clock time, steps per second and episodes, then the policy's metrics on the four
built-in parts (full-resolution noisy scans). Target (issue 3): <= 15 min on 2 cores.

    python benchmarks/training.py [--out runs/benchmark] [--timesteps N]
    python benchmarks/training.py --report runs/default   # print an earlier run's figures
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from _common import machine

from inspectsdk.train import TrainConfig, train


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/benchmark")
    ap.add_argument("--timesteps", type=int, default=0)
    ap.add_argument("--report", help="print the figures of an earlier run folder instead")
    args = ap.parse_args()
    if args.report:
        meta = json.loads((Path(args.report) / "policy.json").read_text())
        print(f"run: {args.report} (figures measured by that run)")
    else:
        cfg = TrainConfig()
        if args.timesteps:
            cfg = replace(cfg, total_timesteps=args.timesteps)
        print(f"machine: {machine()}")
        path = train(cfg, args.out, progress=False)
        meta = json.loads(path.with_suffix(".json").read_text())
    tr = meta["training"]
    print(
        f"training: {tr['seconds'] / 60:.1f} min wall-clock, {tr['timesteps']} steps, "
        f"{tr['steps_per_second']:.0f} steps/s, {tr['episodes']} episodes, final mean "
        f"episode reward {tr['final_mean_reward']:.1f}, success {tr['final_success_rate']:.0%}"
    )
    print(f"target <= 15 min: {'met' if tr['seconds'] <= 900 else 'NOT met'}")
    for name, m in meta["metrics"].items():
        print(
            f"  {name:<15} distance MAE {m['distance_mae_mm']:7.3f} mm  median "
            f"{m['distance_median_mm']:7.3f} mm  orientation MAE {m['orientation_mae_deg']:6.3f}°"
            f"  median {m['orientation_median_deg']:6.3f}°  coverage {100 * m['coverage']:.1f}%"
            f"  complete passes {m['complete_passes']}/{m['passes']}"
        )


if __name__ == "__main__":
    main()
