"""The training run's settings."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from ..control import PRESETS, Controller
from ..scan import EnvConfig
from ..sensor import SensorSpec

#: TrainConfig.selection: how the exported checkpoint is chosen.
SELECTIONS = ("metrics", "reward", "none")


@dataclass(frozen=True)
class TrainConfig:
    """A PPO training run (stable-baselines3). The PPO settings are the paper's (SB3's
    defaults) but for: 8 envs of 256 steps, so that each update sees 2048 samples as the
    paper's single env did; the initial action noise (``log_std_init`` -3: std 0.05 instead
    of 1, since Δy must hold Δs_opt, half the action range, precisely and the agent corrects
    a controller that is already good); and the training surfaces (the training piece with
    probability ``p_training_piece``, else a procedural surface).

    Attributes:
        residual: The agent learns a correction added to the action of the controller
            ``base`` (:class:`~inspectsdk.rl.ProfilometerEnv`), so that training starts from
            the controller instead of from scratch.
        base: The controller preset (:data:`~inspectsdk.control.PRESETS`) a residual agent
            corrects, under ``env``; a run's checkpoints are scored against it.
        zero_at_rest: Shift the agent's output bias so that it corrects neither Δz nor Δθ at
            the controller's set point (:func:`~inspectsdk.rl.sb3.zero_at_rest`), in the
            selection's candidates and in the export; the PPO run itself is unchanged.
        selection: How the exported checkpoint is chosen on held-out procedural surfaces
            (:func:`~inspectsdk.rl.selection.select_checkpoint`): "metrics", "reward", or
            "none" (the final model).
        env: The task settings; the shipped run hides the sensor position, looks 5 mm ahead
            and holds the median depth (docs/method.md, Deviations).
        backend: The ray caster the training and the checkpoint selection scan with:
            "embree" (built in) or an installed ``inspectsdk.simulators`` plugin ("pybullet").
    """

    total_timesteps: int = 300_000
    n_envs: int = 8
    seed: int = 1
    learning_rate: float = 3e-4
    n_steps: int = 256
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    net_arch: tuple[int, ...] = (64, 64)
    log_std_init: float = -3.0
    p_training_piece: float = 0.3
    surface_length_m: float = 0.4
    checkpoint_every: int = 50_000
    residual: bool = True
    base: str = "preview"
    zero_at_rest: bool = True
    selection: str = "metrics"
    backend: str = "embree"
    env: EnvConfig = field(
        default_factory=lambda: EnvConfig(
            observe_position=False, preview_m=0.005, depth_statistic="median"
        )
    )

    def __post_init__(self) -> None:
        if self.selection not in SELECTIONS:
            raise ValueError(
                f"TrainConfig.selection={self.selection!r}: use one of {', '.join(SELECTIONS)}"
            )
        if self.base not in PRESETS:
            raise ValueError(f"TrainConfig.base={self.base!r}: use one of {', '.join(PRESETS)}")
        if self.base == "preview" and not (
            math.isfinite(self.env.preview_m) and self.env.preview_m > 0
        ):
            raise ValueError(
                "TrainConfig.base='preview' looks ahead: it needs env=EnvConfig(preview_m=...) > 0"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The inverse of :meth:`to_dict`, also on its JSON round trip (lists → tuples)."""
        d = dict(data)
        if "net_arch" in d:
            d["net_arch"] = tuple(d["net_arch"])
        if "env" in d:
            d["env"] = EnvConfig.from_dict(d["env"])
        return cls(**d)


def base_controller(cfg: TrainConfig, sensor: SensorSpec) -> Controller:
    """The controller a residual agent of run ``cfg`` corrects, and that its checkpoints are
    scored against."""
    return PRESETS[cfg.base](sensor, cfg.env)
