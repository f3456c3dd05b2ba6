"""Export of a trained actor, with the controller it corrects, to ONNX.

The graph is traced from a torch module that runs the actor and then the very code of
:class:`~inspectsdk.control.Controller` (its :meth:`~inspectsdk.control.Controller.act`) on
torch tensors through :class:`TorchOps`: one definition of the controller, for planning in
numpy and for the exported file.
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..control import Controller


class TorchOps:
    """:class:`~inspectsdk._array.ArrayOps` on torch tensors (``b`` a tensor or a float)."""

    @staticmethod
    def clip(a: Any, lo: float, hi: float) -> Any:
        import torch

        return torch.clamp(a, lo, hi)

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        import torch

        return torch.where(cond, a, b)

    @staticmethod
    def maximum(a: Any, b: Any) -> Any:
        import torch

        return torch.clamp(a, min=b) if isinstance(b, float | int) else torch.maximum(a, b)

    @staticmethod
    def minimum(a: Any, b: Any) -> Any:
        import torch

        return torch.clamp(a, max=b) if isinstance(b, float | int) else torch.minimum(a, b)

    @staticmethod
    def columns(*cols: Any) -> Any:
        import torch

        return torch.stack(cols, dim=1)


def _policy_module(model: Any, base: Controller | None, obs_mask: np.ndarray | None) -> Any:
    """The torch module obs (n, k) → action (n, 3) that the export traces."""
    import torch

    class Exported(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            policy = model.policy  # the graph computes in float64 (a copy of the actor)
            self.policy_net = copy.deepcopy(policy.mlp_extractor.policy_net).double()
            self.action_net = copy.deepcopy(policy.action_net).double()
            size = int(model.observation_space.shape[0])
            mask = np.ones(size) if obs_mask is None else np.asarray(obs_mask)
            self.register_buffer("mask", torch.as_tensor(mask, dtype=torch.float64))
            if base is not None:
                self.register_buffer("W", torch.as_tensor(base.W, dtype=torch.float64))
                self.register_buffer("b", torch.as_tensor(base.b, dtype=torch.float64))

        def forward(self, obs: Any) -> Any:
            x = obs.double() * self.mask
            action = torch.clamp(self.action_net(self.policy_net(x)), -1.0, 1.0)
            if base is not None:
                linear = torch.clamp(x @ self.W.T + self.b, -1.0, 1.0)
                action = torch.clamp(base.act(x, linear, TorchOps()) + action, -1.0, 1.0)
            return action.float()

    return Exported().eval()


def export_onnx(
    model: Any,
    path: str | Path,
    residual_on: Controller | None = None,
    obs_mask: np.ndarray | None = None,
) -> None:
    """Write the deterministic actor of an SB3 PPO MlpPolicy as ONNX: obs (batch, k) float32
    → action (batch, 3), clipped to [-1, 1] as SB3's predict does, computed in float64 inside
    (the controller runs in float64 in numpy too). ``residual_on``: the
    controller the actor corrects; the graph then outputs clip(controller(obs) +
    clip(actor(obs))), as the training environment executes. ``obs_mask`` (k,)
    (:func:`~inspectsdk.scan.observation_mask`) multiplies the observation first, so the
    file gives the trained actions when fed the full state."""
    import onnx
    import torch

    module = _policy_module(model, residual_on, obs_mask)
    size = int(model.observation_space.shape[0])
    example = torch.zeros((2, size), dtype=torch.float32)
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # the exporter's notes on operators of other packages
    try:
        with torch.no_grad():
            program = torch.onnx.export(
                module,
                (example,),
                dynamo=True,
                input_names=["obs"],
                output_names=["action"],
                dynamic_shapes=({0: torch.export.Dim("batch")},),
                verbose=False,
            )
    finally:
        quiet.setLevel(level)
    if program is None:  # pragma: no cover - only without dynamo
        raise RuntimeError("torch.onnx.export returned no program")
    tmp = Path(str(path) + ".tmp")
    program.save(str(tmp))
    onnx.checker.check_model(onnx.load(str(tmp)))
    tmp.replace(path)
