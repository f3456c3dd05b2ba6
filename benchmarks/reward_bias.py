"""What the paper's reward prefers: the feedback controller with a constant bias added to its
action, scored on the held-out procedural surfaces (the selection set of ``inspectsdk
train``), reward per step and each component, next to the mean |D - W_d| it holds.

A bias in Δz > 0 keeps the sensor closer than W_d (the controller's retreat balances it);
a bias in Δθ tilts it. What a bias costs in reward is what a policy trained on that reward
has to gain by not holding it. Steps of a scan that fails are left out of the means, so
compare rows with the same number of failed scans.

    python benchmarks/reward_bias.py
"""

from __future__ import annotations

import numpy as np
from _common import machine

from inspectsdk.control import Controller
from inspectsdk.passes import centre_pass
from inspectsdk.rl import TrainConfig
from inspectsdk.rl.selection import validation_surfaces
from inspectsdk.scan import BatchScan, EnvConfig
from inspectsdk.sensor import SensorSpec


def score(
    bias: np.ndarray, surfaces: list, sensor: SensorSpec, cfg: EnvConfig
) -> tuple[np.ndarray, int]:
    """Per step over all surfaces (failing steps left out): R, R_d, R_θ, R_Δs, |D - W_d|;
    and how many surfaces' scans failed."""
    fb = Controller(sensor, cfg)
    rows, failed = [], 0
    for k, part in enumerate(surfaces):
        scan = BatchScan(part, [centre_pass(part)], sensor, cfg, seed=k)
        obs = scan.reset()
        while True:
            obs, r, term, trunc, info = scan.step(np.clip(fb(obs) + bias, -1.0, 1.0))
            if term[0] or trunc[0]:
                failed += int(not info["success"][0])
                break
            e = abs(scan.D[0] - sensor.working_distance_m)
            rows.append((r[0], info["r_d"][0], info["r_theta"][0], info["r_ds"][0], e))
    return np.nanmean(np.array(rows), axis=0), failed


def main() -> None:
    sensor, cfg = SensorSpec(), TrainConfig().env
    surfaces = validation_surfaces()
    print(f"machine: {machine()}")
    print(f"feedback + a constant bias, {len(surfaces)} held-out surfaces, per step:")
    for name, bias in (
        ("none", (0, 0, 0)),
        ("Δz +0.08mm/step", (0, 0.08, 0)),
        ("Δz +0.2mm/step", (0, 0.2, 0)),
        ("Δθ +0.15°/step", (0, 0, 0.15)),
        ("Δθ -0.15°/step", (0, 0, -0.15)),
    ):
        (r, r_d, r_t, r_s, e), failed = score(np.array(bias, float), surfaces, sensor, cfg)
        print(
            f"  bias {name:<15} R {r:8.5f}  R_d {r_d:9.6f}  R_θ {r_t:8.5f}  R_Δs {r_s:8.5f}"
            f"  mean |D - W_d| {e * 1e3:.3f} mm  failed {failed}"
        )


if __name__ == "__main__":
    main()
