"""The scan task as a Gymnasium environment, ``inspectsdk/Profilometer-v0``, registered when
:mod:`inspectsdk.rl` is imported."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from ..control import Controller, feedback, residual_action
from ..part import Part
from ..parts import random_surface, training_piece
from ..passes import centre_pass
from ..scan import BatchScan, EnvConfig, action_dim, obs_dim
from ..sensor import SensorSpec

ENV_ID = "inspectsdk/Profilometer-v0"


class ProfilometerEnv(gym.Env):
    """One scan pass as a Gymnasium episode (docs/method.md §5).

    Each reset draws a surface: the training piece with probability ``p_training_piece``, else
    a fresh :func:`~inspectsdk.parts.random_surface` (under :attr:`EnvConfig.roll` one of any
    shape across the pass, ``across="any"``), and scans it along X through its middle.

    With ``residual=True`` the agent's action is added to the action of the controller
    ``base`` (:func:`~inspectsdk.control.feedback` under ``config`` if None) before
    execution, so an untrained agent (zero output) scans like the controller and training
    learns corrections to it.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        sensor: SensorSpec | None = None,
        config: EnvConfig | None = None,
        p_training_piece: float = 0.3,
        surface_length_m: float = 0.4,
        part: Part | None = None,
        residual: bool = False,
        base: Controller | None = None,
        backend: str = "embree",
    ):
        super().__init__()
        self.sensor = sensor or SensorSpec()
        self.config = config or EnvConfig()
        self.p_training_piece = p_training_piece
        self.surface_length_m = surface_length_m
        self.fixed_part = part
        self.residual = residual
        self.base = base or feedback(self.sensor, self.config)
        self.backend = backend
        dim = obs_dim(self.config)
        self._obs = np.zeros(dim, np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (action_dim(self.config),), np.float32)
        self._scan: BatchScan | None = None
        self._training_piece: Part | None = None
        #: where reset takes its scan from, given its seed (a vector env's worker,
        #: :class:`~inspectsdk.rl.vec.ScanVecEnv`); None: :meth:`new_scan`
        self.fetch: Callable[[int | None], BatchScan] | None = None
        #: the result of this env's row of a batched step, which :meth:`step` returns
        #: (:class:`~inspectsdk.rl.vec.ScanVecEnv`)
        self.stepped: tuple | None = None

    def training_piece(self) -> Part:
        """The training piece (:func:`~inspectsdk.parts.training_piece`), built once."""
        if self._training_piece is None:
            self._training_piece = training_piece()
        return self._training_piece

    def _draw_part(self) -> Part:
        if self.fixed_part is not None:
            return self.fixed_part
        if self.np_random.random() < self.p_training_piece:
            return self.training_piece()
        across = "any" if self.config.roll else None
        return random_surface(self.np_random, self.surface_length_m, across=across)

    def new_scan(self) -> BatchScan:
        """The next episode's scan, after its first profile: a surface and a noise seed
        drawn from :attr:`np_random`."""
        part = self._draw_part()
        scan = BatchScan(
            part,
            [centre_pass(part)],
            self.sensor,
            self.config,
            backend=self.backend,
            seed=int(self.np_random.integers(2**31)),
        )
        scan.reset()
        return scan

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._scan = self.new_scan() if self.fetch is None else self.fetch(seed)
        self._obs = self._scan.observation()[0]
        return self._obs, {}

    def step(self, action):
        assert self._scan is not None, "call reset() first"
        if self.stepped is not None:  # a vector env stepped this env's row
            row, self.stepped = self.stepped, None
            self._obs = row[0]
            return row
        a = np.asarray(action, np.float64)
        if self.residual:  # the agent corrects the controller's action
            a = residual_action(self._obs, a, self.base)
        obs, r, term, trunc, info = self._scan.step(a[None])
        self._obs = obs[0]
        out = {k: v[0] for k, v in info.items()}
        return obs[0], float(r[0]), bool(term[0]), bool(trunc[0]), out


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (done when :mod:`inspectsdk.rl` is imported)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="inspectsdk.rl.env:ProfilometerEnv")
