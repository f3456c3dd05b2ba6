"""The learning wing: the Gymnasium environment, PPO training, checkpoint selection, SB3
policies and the ONNX export. Needs the ``train`` extra (gymnasium, torch,
stable-baselines3, onnx); ``import inspectsdk.rl`` registers ``inspectsdk/Profilometer-v0``.

    from inspectsdk.rl import TrainConfig, train
    train(TrainConfig(seed=2), "runs/mine")
    train_seeds(TrainConfig(), [0, 1, 2], "runs/sweep")  # as Ray tasks where Ray is installed
"""

from .config import SELECTIONS, TrainConfig, base_controller
from .env import ENV_ID, ProfilometerEnv, register
from .seeds import train_seeds
from .train import train

register()

__all__ = [
    "ENV_ID",
    "SELECTIONS",
    "ProfilometerEnv",
    "TrainConfig",
    "base_controller",
    "register",
    "train",
    "train_seeds",
]
