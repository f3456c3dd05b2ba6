"""PPO training of the scan policy (stable-baselines3), its selection and its export.

    inspectsdk train --out runs/default        # the shipped config, TrainConfig()

Writes ``model.zip`` (SB3), ``checkpoints/``, ``monitor/`` (episode logs), ``policy.onnx`` and
``policy.json`` (sensor spec, training config, seed, the selection's scores, measured metrics).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..scan import obs_names, observation_mask
from ..sensor import SensorSpec
from .config import TrainConfig, base_controller
from .env import ProfilometerEnv
from .export import export_onnx
from .sb3 import zero_at_rest
from .selection import measure, select_checkpoint, selection_reference

log = logging.getLogger(__name__)


def _make_env(
    cfg: TrainConfig, sensor: SensorSpec, rank: int, monitor_dir: Path, reset: bool = True
):
    def thunk():
        from stable_baselines3.common.monitor import Monitor

        env = ProfilometerEnv(
            sensor,
            cfg.env,
            cfg.p_training_piece,
            cfg.surface_length_m,
            residual=cfg.residual,
            base=base_controller(cfg, sensor),
            backend=cfg.backend,
        )
        wrapped = Monitor(env, str(monitor_dir / f"env{rank}"), info_keywords=("success",))
        if reset:
            wrapped.reset(seed=cfg.seed + rank)
        return wrapped

    return thunk


def ppo_settings(config: TrainConfig) -> dict[str, Any]:
    """SB3 PPO's keyword arguments for a run of ``config`` (on the CPU, quiet)."""
    import torch

    return {
        "learning_rate": config.learning_rate,
        "n_steps": config.n_steps,
        "batch_size": config.batch_size,
        "n_epochs": config.n_epochs,
        "gamma": config.gamma,
        "gae_lambda": config.gae_lambda,
        "clip_range": config.clip_range,
        "seed": config.seed,
        "device": "cpu",
        "policy_kwargs": {
            "net_arch": list(config.net_arch),
            "activation_fn": torch.nn.Tanh,
            "log_std_init": config.log_std_init,
        },
        "verbose": 0,
    }


def train(
    cfg: TrainConfig | None = None,
    out_dir: str | Path = "runs/default",
    sensor: SensorSpec | None = None,
    progress: bool = True,
    evaluate_parts: bool = True,
    vec_env: str = "batch",
) -> Path:
    """Train a PPO policy, export it and measure it. Returns the ONNX file's path.

    ``vec_env``: how the ``n_envs`` > 1 envs step — "batch", together in this process
    (:class:`~inspectsdk.rl.vec.ScanVecEnv`), or "subprocess", one process each (SB3's
    ``SubprocVecEnv``). Both give the same run, to the bit."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    from tqdm import tqdm

    config = cfg or TrainConfig()
    sensor = sensor or SensorSpec()
    out = Path(out_dir)
    (out / "monitor").mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    if vec_env not in ("batch", "subprocess"):
        raise ValueError(f"train(vec_env={vec_env!r}): use 'batch' or 'subprocess'")
    batch = vec_env == "batch" and config.n_envs > 1
    fns = [
        _make_env(config, sensor, i, out / "monitor", reset=not batch) for i in range(config.n_envs)
    ]
    venv: DummyVecEnv | SubprocVecEnv
    if batch:
        from .vec import ScanVecEnv

        venv = ScanVecEnv(fns)
    else:
        venv = SubprocVecEnv(fns) if config.n_envs > 1 else DummyVecEnv(fns)

    class Bar(BaseCallback):
        def _on_training_start(self) -> None:
            self.setup_s = time.perf_counter() - t0  # PPO's setup: the envs' first reset
            self.bar = tqdm(
                total=config.total_timesteps, unit="step", desc="train", disable=not progress
            )

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    model = PPO("MlpPolicy", venv, **ppo_settings(config))
    bar = Bar()
    ckpt = CheckpointCallback(
        max(config.checkpoint_every // config.n_envs, 1),
        str(out / "checkpoints"),
        name_prefix="ppo",
    )
    t0 = time.perf_counter()
    model.learn(config.total_timesteps, callback=[bar, ckpt])
    train_s = time.perf_counter() - t0
    venv.close()
    model.save(str(out / "model.zip"))
    onnx_path = out / "policy.onnx"
    episodes = _episodes(out / "monitor")
    meta: dict[str, Any] = {
        "sensor": asdict(sensor),
        "train_config": config.to_dict(),
        "seed": config.seed,
        "training": {
            "seconds": train_s,
            "timesteps": config.total_timesteps,
            "steps_per_second": config.total_timesteps / train_s,
            "setup_seconds": bar.setup_s,
            **episodes,
        },
        "observation": list(obs_names(config.env)),
        "exported": "model.zip",
    }
    _write_json(out / "policy.json", meta)  # SB3Policy reads the residual flag from it
    if config.selection != "none":
        t1 = time.perf_counter()
        selection = select_checkpoint(
            out,
            sensor,
            config.env,
            config.selection,
            selection_reference(config, sensor),
            backend=config.backend,
        )
        meta["training"]["selection_seconds"] = time.perf_counter() - t1
        meta["selection"] = selection
        meta["exported"] = selection["selected"]
        _write_json(out / "policy.json", meta)
    chosen = (
        model
        if meta["exported"] == "model.zip"
        else PPO.load(str(out / meta["exported"]), device="cpu")
    )
    if config.zero_at_rest:  # the selection scored the candidates so shifted (SB3Policy)
        meta["rest_shift"] = zero_at_rest(chosen, config.env).tolist()
        _write_json(out / "policy.json", meta)
    export_onnx(
        chosen,
        onnx_path,
        base_controller(config, sensor) if config.residual else None,
        observation_mask(config.env),
    )
    if evaluate_parts:
        meta["metrics"] = measure(onnx_path, sensor, config.env)
        _write_json(out / "policy.json", meta)
    log.info("trained in %.0f s; wrote %s", train_s, onnx_path)
    return onnx_path


def _episodes(monitor_dir: Path) -> dict[str, Any]:
    rows = []
    for f in sorted(monitor_dir.glob("*.monitor.csv")):
        lines = f.read_text().splitlines()[2:]
        rows += [line.split(",") for line in lines if line]
    if not rows:
        return {"episodes": 0}
    r = np.array([float(x[0]) for x in rows])
    success = np.array([x[3].strip() in ("True", "1", "1.0") for x in rows])
    last = slice(max(0, len(r) - 50), None)
    return {
        "episodes": len(rows),
        "final_mean_reward": float(r[last].mean()),
        "final_success_rate": float(success[last].mean()),
    }


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    tmp.replace(path)
