"""Train the default policy from scratch with the shipped config and report what it took.

Prints wall-clock time, steps per second and episodes, then the policy's metrics on the four
built-in parts (full-resolution noisy scans); on held-out procedural surfaces (no evaluation
part involved), each checkpoint's scan metrics (the selection's score) and mean reward per
step (the training objective) next to the controller's (for a residual run, the one its
agent corrects); the shift that zeroes its
correction at the set point (``TrainConfig.zero_at_rest``); where the exported policy comes to
rest; and what it costs the robot on the pen holder (profiles, pitch jitter, UR3e
motion time). Target (issue 3): <= 15 min on 2 cores.

``--speed``: the training's steps per second — its envs stepped in one batched scan
(ScanVecEnv, the default) and one process each (SubprocVecEnv) — beside SB3's PPO on a
trivial environment of the same spaces, the same PPO settings and envs, in the same run (one
process, DummyVecEnv; and in subprocesses, SubprocVecEnv): N steps each (16 384 by default),
each trivial run just after the run of ours it is compared with, the ratios of the pairs'
median over ``--repeats``; the same after the first reset (PPO's setup, left out of both);
and whether the two ways trained the same network, to the bit.
Target (issue 21): >= 0.6 of the one-process trivial figure.

``--selection RUN``: the checkpoint selection of a finished run folder, timed in one process
and over the cores (``select_checkpoint(workers=...)``), median over ``--repeats``; whether
both gave the same scores, and whether they are the scores the run recorded.

    python benchmarks/training.py [--out runs/benchmark] [--timesteps N]
    python benchmarks/training.py --report runs/default   # print an earlier run's figures
    python benchmarks/training.py --speed [--timesteps N] [--repeats 3]
    python benchmarks/training.py --selection runs/default [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from _common import machine, ur3e_motion_s

from inspectsdk.rl import TrainConfig, train
from inspectsdk.rl.selection import (
    SELECTION_RAYS,
    select_checkpoint,
    selection_reference,
    validation_metrics,
    validation_surfaces,
)
from inspectsdk.rl.train import ppo_settings
from inspectsdk.scan import EnvConfig
from inspectsdk.sensor import SensorSpec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/benchmark")
    ap.add_argument("--timesteps", type=int, default=0)
    ap.add_argument("--report", help="print the figures of an earlier run folder instead")
    ap.add_argument("--roll", action="store_true", help="the shipped config with the roll")
    ap.add_argument("--speed", action="store_true", help="steps/s beside a trivial env's")
    ap.add_argument("--selection", help="time the checkpoint selection of this run folder")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    if args.selection:
        selection_speed(Path(args.selection), args.repeats)
        return
    if args.speed:
        speed(args.timesteps or 16384, args.repeats)
        return
    run = Path(args.report or args.out)
    if args.report:
        meta = json.loads((run / "policy.json").read_text())
        print(f"run: {args.report} (figures measured by that run)")
    else:
        cfg = TrainConfig()
        if args.roll:
            cfg = replace(cfg, env=replace(cfg.env, roll=True))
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
    total_s = tr["seconds"] + tr.get("selection_seconds", 0.0)
    if "selection_seconds" in tr:
        print(
            f"checkpoint selection on held-out surfaces: {tr['selection_seconds'] / 60:.1f} min; "
            f"training in all {total_s / 60:.1f} min; exported {meta['exported']}"
        )
    print(f"target <= 15 min: {'met' if total_s <= 900 else 'NOT met'}")
    for name, m in meta["metrics"].items():
        print(
            f"  {name:<15} distance MAE {m['distance_mae_mm']:7.3f} mm  median "
            f"{m['distance_median_mm']:7.3f} mm  orientation MAE {m['orientation_mae_deg']:6.3f}°"
            f"  median {m['orientation_median_deg']:6.3f}°  incidence MAE "
            f"{m['incidence_mae_deg']:6.3f}°  coverage {100 * m['coverage']:.1f}%"
            f"  complete passes {m['complete_passes']}/{m['passes']}"
        )
    cfg = EnvConfig.from_dict(meta["train_config"]["env"])
    run_cfg = TrainConfig.from_dict(meta["train_config"])
    # the selection's reference: for a residual run the controller its agent corrects, else
    # the controller on the run's state (with its preview, if any)
    reference = selection_reference(run_cfg, SensorSpec())
    if run_cfg.residual:
        fb_label = "its base controller"
    else:
        fb_label = "feedback controller" + (" + preview" if cfg.preview_m > 0 else "")
    sel = meta.get("selection")
    if sel is None:
        sel = select_checkpoint(run, SensorSpec(), cfg, "metrics", reference)
    by = sel.get("by", "reward")
    surfaces = validation_surfaces(across=cfg.roll)
    n = len(surfaces)
    if by == "metrics":
        print(
            f"held-out procedural surfaces ({n}), scan metrics at {SELECTION_RAYS} rays "
            "(points pooled), the selection's score:"
        )

        def jitter(v: dict) -> str:  # runs saved before the selection saw it lack it
            if "pitch_jitter_deg" not in v:
                return ""
            smooth = {True: "  smooth", False: "  jittery", None: ""}[v.get("smooth")]
            return f"  jitter {v['pitch_jitter_deg']:.3f}°{smooth}"

        for name, v in sel["scores"].items():
            print(
                f"  {name:<36} distance MAE {v['distance_mae_mm']:6.3f} mm  orientation MAE "
                f"{v['orientation_mae_deg']:6.3f}°  complete {v['complete']:4.0%}  worst ratio "
                f"to the reference {v['worst_ratio']:.3f}{jitter(v)}"
            )
        fb = sel["feedback"]
        print(
            f"  {fb_label:<36} distance MAE {fb['distance_mae_mm']:6.3f} mm  "
            f"orientation MAE {fb['orientation_mae_deg']:6.3f}°  complete {fb['complete']:4.0%}"
            f"{jitter(fb)}"
        )
        reward = select_checkpoint(run, SensorSpec(), cfg, "reward", reference)
    else:
        reward = sel
    print(f"held-out procedural surfaces ({n}), deterministic, mean reward per step:")
    for name, v in reward["scores"].items():
        print(f"  {name:<36} {v['reward_per_step']:8.4f}  failed {v['failed']:.0%}")
    fb = reward["feedback"]
    print(f"  {fb_label:<36} {fb['reward_per_step']:8.4f}  failed {fb['failed']:.0%}")
    print(f"selected by {by}: {sel['selected']}; by reward: {reward['selected']}")
    if "rest_shift" in meta:  # TrainConfig.zero_at_rest (policy.zero_at_rest)
        dz, dth = meta["rest_shift"][1:3]
        print(
            f"zero at rest: the exported actor's Δz and Δθ shifted by {dz:+.4f} and {dth:+.4f}"
            " of the action range (0 at the set point)"
        )
    print("held-out procedural surfaces, scan metrics (full N, noise; points pooled):")
    for name, pol in (("exported policy.onnx", str(run / "policy.onnx")), (fb_label, reference)):
        m = validation_metrics(pol, surfaces, SensorSpec(), cfg)
        inc = f"  incidence MAE {m['incidence_mae_deg']:6.3f}°" if cfg.roll else ""
        print(
            f"  {name:<36} distance MAE {m['distance_mae_mm']:6.3f} mm  orientation MAE "
            f"{m['orientation_mae_deg']:6.3f}°{inc}  passes complete {m['complete']:.0%}"
        )
    position_probe(run / "policy.onnx")
    motion_cost(run / "policy.onnx")


def speed(steps: int, repeats: int) -> None:
    """--speed: see the module's docstring."""
    import statistics
    import tempfile
    import time
    import zipfile

    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from inspectsdk.scan import action_dim, obs_dim

    cfg = replace(TrainConfig(), total_timesteps=steps, selection="none")
    dims = obs_dim(cfg.env), action_dim(cfg.env)

    class Trivial(gym.Env):
        """The training env's spaces; zero observations, zero reward, 1 000-step episodes."""

        observation_space = gym.spaces.Box(-1.0, 1.0, (dims[0],), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (dims[1],), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.t = 0
            return np.zeros(dims[0], np.float32), {}

        def step(self, action):
            self.t += 1
            return np.zeros(dims[0], np.float32), 0.0, self.t >= 1000, False, {}

    class Setup(BaseCallback):
        """The time from learn()'s start to the first step: PPO's setup, the envs' reset."""

        def _on_training_start(self) -> None:
            self.setup_s = time.perf_counter() - self.t0

        def _on_step(self) -> bool:
            return True

    def trivial(vec) -> tuple[float, float]:
        torch.set_num_threads(1)
        venv = vec([Trivial for _ in range(cfg.n_envs)])
        model = PPO("MlpPolicy", venv, **ppo_settings(cfg))
        setup = Setup()
        t0 = setup.t0 = time.perf_counter()
        model.learn(steps, callback=setup)
        dt = time.perf_counter() - t0
        venv.close()
        return steps / dt, steps / (dt - setup.setup_s)

    print(f"machine: {machine()}")
    keys = ("ours", "trivial, one process", "ours, subprocs", "trivial, subprocs")
    runs: dict[str, list[float]] = {k: [] for k in keys}
    steady: dict[str, list[float]] = {k: [] for k in keys}  # after the first reset
    same: list[bool] = []
    setup: list[float] = []  # ours' setup and its whole run [s]
    seconds: list[float] = []
    for _ in range(repeats):
        # ours beside the trivial env run just after it: the machine's speed drifts
        with tempfile.TemporaryDirectory() as tmp:
            nets = []
            for key, vec_env, trivial_vec, trivial_key in (
                ("ours", "batch", DummyVecEnv, "trivial, one process"),
                ("ours, subprocs", "subprocess", SubprocVecEnv, "trivial, subprocs"),
            ):
                path = train(
                    cfg, Path(tmp) / key, progress=False, evaluate_parts=False, vec_env=vec_env
                )
                tr = json.loads(path.with_suffix(".json").read_text())["training"]
                runs[key].append(tr["steps_per_second"])
                steady[key].append(steps / (tr["seconds"] - tr["setup_seconds"]))
                if key == "ours":
                    setup.append(tr["setup_seconds"])
                    seconds.append(tr["seconds"])
                with zipfile.ZipFile(path.parent / "model.zip") as z:
                    nets.append(z.read("policy.pth"))
                full, after = trivial(trivial_vec)
                runs[trivial_key].append(full)
                steady[trivial_key].append(after)
            same.append(nets[0] == nets[1])
    med = {k: statistics.median(v) for k, v in runs.items()}
    print(
        f"training speed, {cfg.n_envs} envs, {steps} steps, median of {repeats}: ours "
        f"{med['ours']:.0f} steps/s (ScanVecEnv), {med['ours, subprocs']:.0f} (SubprocVecEnv); "
        f"trivial env {med['trivial, one process']:.0f} steps/s in one process, "
        f"{med['trivial, subprocs']:.0f} in subprocesses"
    )

    def paired(a: str, b: str, of: dict[str, list[float]]) -> list[float]:
        return [x / y for x, y in zip(of[a], of[b], strict=True)]

    pairs = paired("ours", "trivial, one process", runs)
    ratio = statistics.median(pairs)
    vs_subprocs = statistics.median(paired("ours", "ours, subprocs", runs))
    print(
        f"ratio to the one-process trivial env run just after it, median of {repeats} "
        f"({', '.join(f'{r:.2f}' for r in pairs)}): {ratio:.2f} (target >= 0.6: "
        f"{'met' if ratio >= 0.6 else 'NOT met'}); to the subprocess one "
        f"{statistics.median(paired('ours', 'trivial, subprocs', runs)):.2f}; "
        f"ScanVecEnv / SubprocVecEnv {vs_subprocs:.2f}"
    )
    after = paired("ours", "trivial, one process", steady)
    print(
        f"after the first reset (PPO's setup left out of both): ours "
        f"{statistics.median(steady['ours']):.0f} steps/s, ratio "
        f"{statistics.median(after):.2f} ({', '.join(f'{r:.2f}' for r in after)}); its "
        f"setup {statistics.median(setup):.2f} s of {statistics.median(seconds):.1f} s"
    )
    print(f"the same network from both, to the bit: {sum(same)} of {repeats} runs")


def selection_speed(run: Path, repeats: int) -> None:
    """--selection: see the module's docstring."""
    import os
    import statistics
    import time

    meta = json.loads((run / "policy.json").read_text())
    run_cfg = TrainConfig.from_dict(meta["train_config"])
    sensor = SensorSpec(**meta["sensor"])
    reference = selection_reference(run_cfg, sensor)
    cores = os.cpu_count() or 1
    print(f"machine: {machine()}")
    seconds: dict[int, list[float]] = {1: [], cores: []}
    picks = {}
    for _ in range(repeats):
        for workers in seconds:
            t0 = time.perf_counter()
            picks[workers] = select_checkpoint(
                run, sensor, run_cfg.env, run_cfg.selection, reference, workers=workers
            )
            seconds[workers].append(time.perf_counter() - t0)
    med = {w: statistics.median(v) for w, v in seconds.items()}
    n = len(picks[1]["scores"]) + 1
    print(
        f"checkpoint selection of {run} ({n - 1} candidates and the reference), median of "
        f"{repeats}: {med[1]:.1f} s in one process, {med[cores]:.1f} s over {cores} workers "
        f"({med[1] / med[cores]:.2f}x); {med[cores] / n:.1f} s a candidate"
    )
    print(
        f"the same scores both ways: {picks[1] == picks[cores]}; "
        f"the scores the run recorded: {meta.get('selection') == picks[1]} "
        f"(selected {picks[1]['selected']}, recorded {meta.get('exported')})"
    )


def motion_cost(path: Path) -> None:
    """What a policy costs the robot on the pen holder's pass: profiles, pitch jitter
    (``metrics.pitch_jitter_deg``) and the UR3e's motion time (``_common.ur3e_motion_s``),
    next to the feedback controller's. The checkpoint selection sees the jitter on the
    held-out surfaces, not the robot's time."""
    from inspectsdk import parts, plan_passes
    from inspectsdk.metrics import pitch_jitter_deg
    from inspectsdk.passes import default_passes
    from inspectsdk.planner import PITCH_SMOOTHING
    from inspectsdk.policy import OnnxPolicy

    part, s = parts.pen_holder(), SensorSpec()
    env = OnnxPolicy(path).env_config
    roll = bool(env is not None and env.roll)  # the run's own task
    print("pen holder pass, what the robot pays (its own pitch, and smoothed as plan_passes does):")
    for name, pol in (("exported policy.onnx", str(path)), ("feedback", "feedback")):
        for sigma in (0.0, PITCH_SMOOTHING):
            plan = plan_passes(
                part, default_passes(part, s), s, policy=pol, pitch_smoothing=sigma, roll=roll
            )
            print(
                f"  {name:<28} σ {sigma:3.1f}  profiles {plan.n_profiles:5d}  mean |Δ²θ| "
                f"{pitch_jitter_deg(plan):.3f}°  UR3e motion {ur3e_motion_s(plan):5.2f} s"
            )


def position_probe(path: Path) -> None:
    """Where the exported policy comes to rest, by where the sensor is: at Δs = Δs_opt and
    pitch 0, the α at which it stops pitching (Δθ = 0, at D = W_d), the D - W_d at which it
    stops moving along the axis (Δz = 0, at α = 0; dynamic clipping holds it there), and its
    forward step, for positions u along the pass (normalised: the training surfaces span -1
    to -0.47, the door's passes -1 to +0.92) and heights h. The feedback law rests at α = 0,
    D = W_d, Δy = Δs_opt; a policy that reads only the surface prints the same in every row."""
    import numpy as np

    from inspectsdk.policy import OnnxPolicy
    from inspectsdk.scan import obs_dim

    policy, s = OnnxPolicy(path), SensorSpec()
    k_obs = obs_dim(policy.env_config or EnvConfig())
    sweep = np.linspace(-1.0, 1.0, 801)  # α [deg] / D - W_d [mm]
    print("at rest: α where Δθ = 0, D - W_d where Δz = 0, and the forward step Δy")
    for u in (-1.0, 0.0, 0.9):
        row = []
        for h in (-0.2, 0.0, 0.2):
            obs = np.zeros((len(sweep), k_obs), np.float32)
            obs[:, 0], obs[:, 2], obs[:, 6] = u, h, 0.5
            at_wd = obs.copy()
            at_wd[:, 5] = np.radians(sweep) / EnvConfig().alpha_norm_rad
            if k_obs > 7:  # the preview sees the same surface ahead
                at_wd[:, 7] = at_wd[:, 5]
            a = policy(at_wd)
            k = int(np.argmin(np.abs(a[:, 2])))
            level = obs.copy()
            level[:, 4] = sweep * 1e-3 / (s.measuring_range_m / 2)
            if k_obs > 7:
                level[:, 8] = level[:, 4]
            j = int(np.argmin(np.abs(policy(level)[:, 1])))
            dy = a[400, 0] * EnvConfig().step_limits[0] / s.profile_spacing_m
            row.append(
                f"h {h:+.1f}: α {sweep[k]:+.2f}° D-W_d {sweep[j]:+.2f} mm Δy {dy:.2f}·Δs_opt"
            )
        print(f"  u {u:+.1f}  " + "  ".join(row))


if __name__ == "__main__":
    main()
