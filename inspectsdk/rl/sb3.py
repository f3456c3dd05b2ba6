"""stable-baselines3 policies: loading a trained model, and zeroing its correction at rest."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..control import Controller, residual_action
from ..policy import PolicyError, check_size, trained_env
from ..scan import EnvConfig, action_dim, observation_mask, set_point_observation
from ..sensor import SensorSpec
from .config import TrainConfig, base_controller

REST_AXES = (1, 2)  # the action entries zero_at_rest zeroes: Δz, Δθ (not Δy); and Δφ (3)


def zero_at_rest(model: Any, cfg: EnvConfig) -> np.ndarray:
    """Shift the output bias of an SB3 PPO actor, in place, so that its mean action's
    Δz and Δθ (:data:`REST_AXES`; and Δφ under the roll) are 0 at the controller's set point
    (:func:`~inspectsdk.scan.set_point_observation`, masked as the policy sees it): a
    residual agent then leaves the controller alone on a flat surface at W_d, where PPO's
    noisy gradient leaves a small constant correction. The last layer is linear, so the shift
    is exact and carries into the ONNX export. Returns the shift (3,) or (4,) in action units
    (0 for Δy, which is not shifted)."""
    import torch

    policy = model.policy
    obs = set_point_observation(cfg) * observation_mask(cfg)
    with torch.no_grad():
        x = torch.as_tensor(obs[None], dtype=torch.float32)
        latent = policy.mlp_extractor.forward_actor(policy.extract_features(x))
        mean = policy.action_net(latent)[0].double().numpy()
        shift = np.zeros(action_dim(cfg))
        axes = [*REST_AXES, 3] if cfg.roll else list(REST_AXES)
        shift[axes] = -mean[axes]
        policy.action_net.bias += torch.as_tensor(shift, dtype=policy.action_net.bias.dtype)
    return shift


class SB3Policy:
    """A stable-baselines3 model ``.zip``, deterministic actions (torch); a run's
    ``policy.json`` beside it (or one folder up, for a checkpoint) says how it acts."""

    def __init__(self, path: str | Path, config: EnvConfig | None = None):
        try:
            from stable_baselines3 import PPO
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise PolicyError(
                str(path), "needs the training extra: pip install 'inspectsdk[train]'"
            ) from exc
        self.path = Path(path)
        if not self.path.is_file():
            raise PolicyError(str(path), "no such file")
        try:
            self.model = PPO.load(str(self.path), device="cpu")
        except Exception as exc:
            raise PolicyError(str(path), f"is not a stable-baselines3 model: {exc}") from exc
        # the run's policy.json says which state entries the agent saw, whether it corrects
        # a controller (residual) and whether its correction is zeroed at rest
        self.residual_on: Controller | None = None
        self.env_config = config
        run = None
        for meta in (self.path.parent / "policy.json", self.path.parent.parent / "policy.json"):
            if meta.is_file():
                data = json.loads(meta.read_text())
                self.env_config = trained_env(str(meta), data) or config
                run = _run_config(str(meta), data)
                if run is not None and run.residual:
                    self.residual_on = base_controller(run, SensorSpec(**data["sensor"]))
                break
        cfg = self.env_config or EnvConfig()
        shape = tuple(self.model.observation_space.shape or ())
        check_size(str(path), shape[0] if len(shape) == 1 else shape, cfg)
        self.obs_mask = observation_mask(cfg).astype(np.float32)
        #: the shift zero_at_rest gave the actor's output (zeros where the run did not)
        self.rest_shift = (
            zero_at_rest(self.model, cfg)
            if run is not None and run.zero_at_rest
            else np.zeros(action_dim(cfg))
        )

    def __str__(self) -> str:
        return str(self.path)

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The actor's mean action at (n, k) or (k,) observations (as given: not masked),
        clipped to the action space: ``model.predict(obs, deterministic=True)``'s actions,
        from the same network calls without its per-call checks and mode switch."""
        import torch

        policy = self.model.policy
        if policy.training:
            policy.set_training_mode(False)
        x = np.asarray(obs, dtype=np.float32)
        with torch.no_grad():
            features = policy.extract_features(torch.as_tensor(x.reshape(-1, x.shape[-1])))
            if isinstance(features, tuple):  # the actor's and the critic's, not shared
                features = features[0]
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()
        space: Any = self.model.action_space  # a Box
        action = np.clip(mean, space.low, space.high)
        return action[0] if x.ndim == 1 else action

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32) * self.obs_mask
        action = self.mean_action(obs)
        if self.residual_on is not None:
            return residual_action(obs, action, self.residual_on)
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def _run_config(source: str, data: dict[str, Any]) -> TrainConfig | None:
    """The run's :class:`TrainConfig` from its policy.json, or None if it records none."""
    if "train_config" not in data:
        return None
    try:
        return TrainConfig.from_dict(data["train_config"])
    except (TypeError, ValueError) as exc:
        raise PolicyError(source, f"holds a training config of another release: {exc}") from exc
