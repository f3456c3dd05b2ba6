"""Policies: observation (n, k) → action (n, 3) in [-1, 1]; k = 7, the paper's state, or 9
with :attr:`~inspectsdk.env.EnvConfig.preview_m`.

:func:`load_policy` accepts the shipped ``"default"`` ONNX policy, a path to an ``.onnx`` file
(onnxruntime) or a stable-baselines3 ``.zip`` (torch, loaded on first use), a callable, or the
non-learned ``"feedback"`` controller, or ``"preview"`` [ours]: that controller looking
:data:`PREVIEW_M` ahead at the CAD surface, its pitch by :func:`~inspectsdk.env.lever_pitch`,
holding the profile's median depth at W_d (:data:`PREVIEW_CONFIG`), with its advance making
up for :data:`PREVIEW_SPACING` of the line shift of each pitch step
(:func:`~inspectsdk.env.hold_advance`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from .env import (
    ControllerLaw,
    EnvConfig,
    obs_dim,
    obs_names,
    observation_mask,
    residual_action,
    set_point_observation,
)
from .errors import InspectError
from .sensor import SensorSpec

Policy = Callable[[np.ndarray], np.ndarray]
POLICY_DIR = Path(__file__).parent / "policies"
DEFAULT_POLICY = POLICY_DIR / "default.onnx"
PREVIEW_LAWS = ("lever", "weighted")  # FeedbackPolicy.preview_law
PREVIEW_M = 0.005  # [ours] the look ahead of the "preview" planner [m]
#: [ours] the state of the "preview" planner: the CAD surface PREVIEW_M ahead, and D the
#: profile's median depth (EnvConfig.depth_statistic)
PREVIEW_CONFIG = EnvConfig(preview_m=PREVIEW_M, depth_statistic="median")
#: [ours] the "preview" planner's FeedbackPolicy.spacing_feedforward (env.hold_advance)
PREVIEW_SPACING = 0.3


class PolicyError(InspectError, ValueError):
    """A policy cannot be loaded or produced a bad action."""

    def __init__(self, source: str, problem: str):
        self.source = source
        self.problem = problem
        super().__init__(f"Policy {source!r}: {problem}")


@dataclass(frozen=True)
class FeedbackPolicy:
    """A proportional controller on D - W_d and α, under the same action limits and clipping
    as the learned policy: the honest non-learned competitor.

    Per step: Δz = g_d·(D - W_d), Δθ = g_alpha·α, Δy = Δs_opt + g_s·(Δs_opt - Δs), each
    then scaled to action units and clipped to [-1, 1] (:func:`~inspectsdk.env.feedback_law`,
    which holds the tuned default gains). Under a ``config`` with the preview
    (:attr:`~inspectsdk.env.EnvConfig.preview_m`) [ours] the pitch also looks ahead:
    ``preview_law="lever"`` (the default) feeds the surface's turn forward and divides by the
    lever of a pitch step (:func:`~inspectsdk.env.lever_pitch`, ``feedforward``);
    ``"weighted"`` (the law before) aims at α and α_ahead weighed by ``w_ahead``, linear; its
    pitch turns in stop-and-go pulses on curves. ``spacing_feedforward`` [ours]: the share
    of each pitch step's shift of the laser line that the step's advance makes up for
    (:class:`~inspectsdk.env.ControllerLaw`, :func:`~inspectsdk.env.hold_advance`); 0, off,
    for ``"feedback"``, :data:`PREVIEW_SPACING` for ``"preview"``.
    """

    sensor: SensorSpec = field(default_factory=SensorSpec)
    config: EnvConfig = field(default_factory=EnvConfig)
    g_d: float = 1.0
    g_alpha: float = 0.5
    g_s: float = 0.5
    w_ahead: float = 0.3
    preview_law: str = "lever"
    feedforward: float = 0.7
    spacing_feedforward: float = 0.0

    def __post_init__(self) -> None:
        if self.preview_law not in PREVIEW_LAWS:
            raise ValueError(
                f"FeedbackPolicy.preview_law={self.preview_law!r}: use one of {PREVIEW_LAWS}"
            )

    def __str__(self) -> str:
        return "preview" if self.config.preview_m > 0 else "feedback"

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.law(obs)  # built once: the planner calls this every step

    @property
    def env_config(self) -> EnvConfig:
        """The environment it runs in (``config``): :func:`~inspectsdk.plan_passes` uses
        it when given no config, as it does a policy file's."""
        return self.config

    @cached_property
    def law(self) -> ControllerLaw:
        """The controller as a :class:`~inspectsdk.env.ControllerLaw`."""
        lever = self.feedforward if self.preview_law == "lever" else None
        return ControllerLaw(
            self.sensor,
            self.config,
            self.g_d,
            self.g_alpha,
            self.g_s,
            self.w_ahead,
            lever,
            self.spacing_feedforward,
        )


# the base controller of residual runs saved before TrainConfig.residual_base existed
LEGACY_RESIDUAL_BASE = (0.5, 0.5, 0.5, 0.0)


def _trained_env(source: str, data: dict[str, Any]) -> EnvConfig | None:
    """The environment config a run's JSON records (``train_config.env``), or None."""
    env = data.get("train_config", {}).get("env")
    if env is None:
        return None
    try:
        return EnvConfig.from_dict(env)
    except (TypeError, ValueError) as exc:
        raise PolicyError(source, f"its JSON holds a bad environment config: {exc}") from exc


def _check_size(source: str, size: object, cfg: EnvConfig) -> None:
    if size != obs_dim(cfg):
        raise PolicyError(
            source,
            f"expects observations of size {size}, the environment gives "
            f"{obs_dim(cfg)} ({', '.join(obs_names(cfg))})",
        )


REST_AXES = (1, 2)  # the action entries zero_at_rest zeroes: Δz, Δθ (not Δy)


def zero_at_rest(model: Any, cfg: EnvConfig) -> np.ndarray:
    """[ours] Shift the output bias of an SB3 PPO actor, in place, so that its mean action's
    Δz and Δθ (:data:`REST_AXES`) are 0 at the controller's set point
    (:func:`~inspectsdk.env.set_point_observation`, masked as the policy sees it): a
    residual agent then leaves the controller alone on a flat surface at W_d, where PPO's
    noisy gradient leaves a small constant correction (run v14s1: -0.015 and -0.018 of the
    action range, so the sensor rested pitched 0.03° off the normal, and on the door, whose
    orientation errors are mostly below 0.01°, that one offset cost 0.02° of MAE). The last
    layer is linear, so the shift is exact and carries into the ONNX export. Returns the
    shift (3,) in action units (0 for Δy: zeroing its rest step too scored worse on the
    held-out surfaces, README)."""
    import torch

    policy = model.policy
    obs = set_point_observation(cfg) * observation_mask(cfg)
    with torch.no_grad():
        x = torch.as_tensor(obs[None], dtype=torch.float32)
        latent = policy.mlp_extractor.forward_actor(policy.extract_features(x))
        mean = policy.action_net(latent)[0].double().numpy()
        shift = np.zeros(3)
        shift[list(REST_AXES)] = -mean[list(REST_AXES)]
        policy.action_net.bias += torch.as_tensor(shift, dtype=policy.action_net.bias.dtype)
    return shift


class OnnxPolicy:
    """A policy in an ONNX file, run by onnxruntime (input "obs" (n, k) float32).

    ``env_config`` is the environment it was trained in, from the JSON beside the file
    (``train_config.env``), else the ``config`` given, else None; the planner runs the
    policy under it."""

    def __init__(self, path: str | Path, config: EnvConfig | None = None):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise PolicyError(str(path), "no such file")
        try:
            self.session = ort.InferenceSession(str(self.path), providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types on corrupt files
            raise PolicyError(str(path), f"is not a valid ONNX model: {exc}") from exc
        meta = self.path.with_suffix(".json")
        try:
            self.metadata: dict[str, Any] = json.loads(meta.read_text()) if meta.is_file() else {}
        except json.JSONDecodeError as exc:
            raise PolicyError(str(meta), f"is not valid JSON: {exc}") from exc
        self.env_config = _trained_env(str(meta), self.metadata) or config
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1:
            names = ", ".join(f"{i.name!r}" for i in inputs)
            raise PolicyError(str(path), f"has {len(inputs)} inputs ({names}); a policy has one")
        inp = inputs[0]
        if inp.type != "tensor(float)":
            raise PolicyError(
                str(path),
                f"input {inp.name!r} is {inp.type}; a policy takes tensor(float) (float32)",
            )
        if len(inp.shape) != 2:
            raise PolicyError(
                str(path),
                f"input {inp.name!r} has shape {inp.shape}; a policy takes (batch, observation)",
            )
        _check_size(str(path), inp.shape[-1], self.env_config or EnvConfig())
        if (
            not outputs
            or len(outputs[0].shape) != 2
            or (isinstance(outputs[0].shape[-1], int) and outputs[0].shape[-1] != 3)
        ):
            shape = outputs[0].shape if outputs else None
            raise PolicyError(
                str(path), f"output shape {shape}; a policy returns (batch, 3) actions"
            )
        self._input = inp.name

    def __str__(self) -> str:
        return str(self.path)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        try:
            out = self.session.run(None, {self._input: np.asarray(obs, dtype=np.float32)})[0]
        except Exception as exc:  # onnxruntime's own error types
            raise PolicyError(str(self.path), f"failed to run: {exc}") from exc
        return np.asarray(out, dtype=np.float64)


class SB3Policy:
    """A stable-baselines3 model ``.zip``, deterministic actions (torch)."""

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
        # the run's policy.json says whether the agent corrects the feedback controller
        # (residual), which state entries it saw, and whether its correction is zeroed at
        # rest (zero_at_rest)
        self.residual_on: ControllerLaw | None = None
        self.env_config = config
        run: dict[str, Any] = {}
        for meta in (self.path.parent / "policy.json", self.path.parent.parent / "policy.json"):
            if meta.is_file():
                data = json.loads(meta.read_text())
                self.env_config = _trained_env(str(meta), data) or config
                from .train import LEGACY_FIELDS  # train imports this module

                run = {**LEGACY_FIELDS, **data.get("train_config", {})}
                if self.env_config is not None and run.get("residual"):
                    self.residual_on = ControllerLaw.from_gains(
                        SensorSpec(**data["sensor"]),
                        self.env_config,
                        run["residual_base"],
                        run["residual_lever"],
                        run["residual_spacing"],
                    )
                break
        cfg = self.env_config or EnvConfig()
        shape = tuple(self.model.observation_space.shape or ())
        _check_size(str(path), shape[0] if len(shape) == 1 else shape, cfg)
        self.obs_mask = observation_mask(cfg).astype(np.float32)
        #: the shift zero_at_rest gave the actor's output (zeros where the run did not)
        self.rest_shift = zero_at_rest(self.model, cfg) if run.get("zero_at_rest") else np.zeros(3)

    def __str__(self) -> str:
        return str(self.path)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32) * self.obs_mask
        action, _ = self.model.predict(obs, deterministic=True)
        if self.residual_on is not None:
            return residual_action(obs, action, self.residual_on)
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def policy_name(policy: object) -> str:
    """How errors and plans name a policy: its file, its name, or its function's name."""
    if isinstance(policy, str | Path):
        return str(policy)
    if type(policy).__str__ is not object.__str__:
        return str(policy)
    return str(getattr(policy, "__name__", type(policy).__name__))


def load_policy(
    policy: str | Path | Policy, sensor: SensorSpec | None = None, config: EnvConfig | None = None
) -> Policy:
    """A callable policy from a name, a file or a callable (see the module docstring)."""
    if callable(policy):
        return policy
    text = str(policy)
    if text == "feedback":
        return FeedbackPolicy(sensor or SensorSpec(), config or EnvConfig())
    if text == "preview":
        if config is not None and config.preview_m <= 0:
            raise PolicyError(
                text,
                "looks ahead, so it needs a config with preview_m > 0 (leave config out "
                f"for {PREVIEW_M * 1e3:g} mm)",
            )
        cfg = config or PREVIEW_CONFIG
        return FeedbackPolicy(sensor or SensorSpec(), cfg, spacing_feedforward=PREVIEW_SPACING)
    if text == "default":
        if not DEFAULT_POLICY.is_file():
            raise PolicyError(
                text,
                f"the shipped policy {DEFAULT_POLICY} is missing; train "
                "one with `inspectsdk train`",
            )
        return OnnxPolicy(DEFAULT_POLICY, config)
    suffix = Path(text).suffix.lower()
    if suffix == ".onnx":
        return OnnxPolicy(text, config)
    if suffix == ".zip":
        return SB3Policy(text, config)
    raise PolicyError(
        text,
        "unknown policy: use 'default', 'feedback', 'preview', 'straight', a .onnx "
        "or SB3 .zip file, or a callable obs -> action",
    )
