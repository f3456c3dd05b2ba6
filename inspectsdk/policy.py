"""Policies: observation (n, k) → action (n, 3) in [-1, 1]; k = 7, the paper's state, or 9
with :attr:`~inspectsdk.scan.EnvConfig.preview_m`; under :attr:`~inspectsdk.scan.EnvConfig.roll`
two entries more and actions (n, 4).

:func:`load_policy` accepts the shipped ONNX policy by name, ``"default"`` or ``"paper"`` (the
same file: :func:`~inspectsdk.plan_passes` plans ``"paper"`` in the paper's two-DOF task and
``"default"`` with the roll), a path to an ``.onnx`` file
(onnxruntime), a file of a loader registered in the ``inspectsdk.policy_loaders`` entry-point
group by its suffix (the learning wing registers stable-baselines3's ``.zip``, which needs the
``train`` extra), a callable, or a controller by name, ``"feedback"`` or ``"preview"``
(:mod:`inspectsdk.control`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from . import _plugins
from .control import PRESETS, Controller
from .errors import SubjectError
from .scan import EnvConfig, action_dim, obs_dim, obs_names
from .sensor import SensorSpec

Policy = Callable[[np.ndarray], np.ndarray]
POLICY_DIR = Path(__file__).parent / "policies"
DEFAULT_POLICY = POLICY_DIR / "default.onnx"
#: The shipped policy by name (its training record is the JSON beside it): "paper" plans in the
#: paper's two-DOF task, "default" with the roll (plan_passes).
SHIPPED = {"default": DEFAULT_POLICY, "paper": DEFAULT_POLICY}
#: The entry-point group of policy file loaders, by file suffix: ``Loader(path, config)``
#: returns a policy. The learning wing registers "zip" (stable-baselines3 models).
LOADERS = "inspectsdk.policy_loaders"


class PolicyError(SubjectError, ValueError):
    """A policy cannot be loaded or produced a bad action."""

    label, subject_attr = "Policy", "source"


def trained_env(source: str, data: dict[str, Any]) -> EnvConfig | None:
    """The environment config a run's JSON records (``train_config.env``), or None."""
    env = data.get("train_config", {}).get("env")
    if env is None:
        return None
    try:
        return EnvConfig.from_dict(env)
    except (TypeError, ValueError) as exc:
        raise PolicyError(source, f"its JSON holds a bad environment config: {exc}") from exc


def check_size(source: str, size: object, cfg: EnvConfig) -> None:
    if size != obs_dim(cfg):
        raise PolicyError(
            source,
            f"expects observations of size {size}, the environment gives "
            f"{obs_dim(cfg)} ({', '.join(obs_names(cfg))})",
        )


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
        self.env_config = trained_env(str(meta), self.metadata) or config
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
        check_size(str(path), inp.shape[-1], self.env_config or EnvConfig())
        m = action_dim(self.env_config or EnvConfig())
        if (
            not outputs
            or len(outputs[0].shape) != 2
            or (isinstance(outputs[0].shape[-1], int) and outputs[0].shape[-1] != m)
        ):
            shape = outputs[0].shape if outputs else None
            raise PolicyError(
                str(path), f"output shape {shape}; a policy returns (batch, {m}) actions"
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
    if text in PRESETS:
        try:
            return PRESETS[text](sensor, config)
        except ValueError as exc:
            raise PolicyError(text, str(exc)) from exc
    if text in SHIPPED:
        if not SHIPPED[text].is_file():
            raise PolicyError(
                text,
                f"the shipped policy {SHIPPED[text]} is missing; train one with `inspectsdk train`",
            )
        return OnnxPolicy(SHIPPED[text], config)
    suffix = Path(text).suffix.lower()
    if suffix == ".onnx":
        return OnnxPolicy(text, config)
    loaders = _plugins.available(LOADERS)
    if suffix.lstrip(".") in loaders:
        try:
            loader = _plugins.load(LOADERS, suffix.lstrip("."))
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise PolicyError(
                text,
                f"its loader needs the training extra: pip install 'inspectsdk[train]' ({exc})",
            ) from exc
        return loader(text, config)
    raise PolicyError(
        text,
        "unknown policy: use 'default', 'paper', 'feedback', 'preview', 'straight', a .onnx file, "
        f"a file of a registered loader ({', '.join('.' + n for n in loaders) or 'none'}), "
        "or a callable obs -> action",
    )


class RolledPolicy:
    """A policy of the two-DOF task run under :attr:`~inspectsdk.scan.EnvConfig.roll`: it
    sees the state without the roll entries and gives (Δy, Δz, Δθ); the roll Δφ is the
    controller's, -g_roll·β. ``env_config`` is its task with the roll."""

    def __init__(self, policy: Any, sensor: SensorSpec, config: EnvConfig):
        self.policy = policy
        self.env_config = replace(config, roll=True)
        self.roll = Controller(sensor, self.env_config)
        self._k = obs_dim(replace(config, roll=False))

    def __str__(self) -> str:
        return policy_name(self.policy)  # errors name the policy the user gave

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, np.float64))
        try:
            a = np.array(self.policy(obs[:, : self._k]), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PolicyError(str(self), f"returned something that is not an array: {exc}") from exc
        if a.shape != (len(obs), 3):
            raise PolicyError(
                str(self),
                f"returned shape {a.shape} for {len(obs)} observations; expected ({len(obs)}, 3)",
            )
        return np.concatenate([a, self.roll.linear(obs)[:, 3:]], axis=1)


def with_roll(policy: Any, sensor: SensorSpec, config: EnvConfig) -> Any:
    """``policy`` (of the two-DOF task under ``config``) planning with the roll: a
    :class:`Controller` gains its roll law; any other policy becomes a
    :class:`RolledPolicy`."""
    if isinstance(policy, Controller):
        return replace(policy, config=replace(policy.config, roll=True))
    return RolledPolicy(policy, sensor, config)
