"""The training envs stepped together in one process: one batched scan a step.

:class:`ScanVecEnv` is a stable-baselines3 vector env of :class:`ProfilometerEnv` s (each
under SB3's ``Monitor``). A step advances every env's scan in one
:meth:`~inspectsdk.scan.BatchScan.step` of their stacked scans
(:meth:`~inspectsdk.scan.BatchScan.stack`), each row exactly as its env would step alone;
the vector env then hands each env its row, so that the Monitor logs its episodes as ever.
It returns what SB3's ``SubprocVecEnv`` of the same envs returns, to the bit (rewards in
float64, as that one stacks them), so a training run on it is the same run.

Each env's next episode — its surface drawn, its pass laid and its first profile taken —
is set up one episode ahead in a worker process
(:class:`~inspectsdk.rl.prefetch.Prefetch`), so that the envs' resets run beside the
training instead of inside its steps; a seeded reset's first scans are set up here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from ..control import residual_action
from ..scan import BatchScan
from .env import ProfilometerEnv
from .prefetch import Prefetch


class ScanVecEnv(DummyVecEnv):
    """``env_fns`` (each making a :class:`ProfilometerEnv`, wrapped or not) stepped
    together in one batched scan; with ``prefetch``, each env's next episode is set up in
    a worker process (the Embree backend's only: its ray caster travels between
    processes)."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], prefetch: bool = True):
        super().__init__(list(env_fns))
        self._envs: list[ProfilometerEnv] = []
        for k, env in enumerate(self.envs):
            inner = env.unwrapped
            if not isinstance(inner, ProfilometerEnv):
                raise TypeError(f"ScanVecEnv: env {k} is a {type(inner).__name__}")
            self._envs.append(inner)
        first = self._envs[0]
        for k, e in enumerate(self._envs):
            # a controller's repr holds its settings (its law is made of them)
            if (e.residual, repr(e.base), e.sensor, e.config) != (
                first.residual,
                repr(first.base),
                first.sensor,
                first.config,
            ):
                raise ValueError(f"ScanVecEnv: env {k}'s sensor, config or controller is env 0's")
        self._prefetch = (
            Prefetch(self._envs)
            if prefetch and all(e.backend == "embree" for e in self._envs)
            else None
        )
        if self._prefetch is not None:
            for i, e in enumerate(self._envs):
                e.fetch = partial(self._prefetch.fetch, i)
        self._batch: BatchScan | None = None

    def reset(self):
        # a seeded reset's first scans are set up here, while the worker starts
        for i in range(self.num_envs):
            options = {"options": self._options[i]} if self._options[i] else {}
            obs, self.reset_infos[i] = self.envs[i].reset(seed=self._seeds[i], **options)
            self._save_obs(i, obs)
        self._reset_seeds()
        self._reset_options()
        self._batch = BatchScan.stack([e._scan for e in self._envs])  # type: ignore[misc]
        return self._obs_from_buf()

    def step_wait(self):
        assert self._batch is not None, "call reset() first"
        envs = self._envs
        a = np.asarray(self.actions, np.float64)
        if envs[0].residual:  # each env's agent corrects the controller's action
            a = residual_action(np.stack([e._obs for e in envs]), a, envs[0].base)
        obs, r, term, trunc, info = self._batch.step(a)
        n = self.num_envs
        rewards, dones = np.zeros(n), np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = []
        out = np.empty_like(obs)
        for i, env in enumerate(self.envs):
            envs[i].stepped = (
                obs[i],
                float(r[i]),
                bool(term[i]),
                bool(trunc[i]),
                {k: v[i] for k, v in info.items()},
            )
            # through the env's wrappers (its Monitor), as SubprocVecEnv's worker steps it
            o, rewards[i], terminated, truncated, inf = env.step(self.actions[i])
            dones[i] = terminated or truncated
            inf["TimeLimit.truncated"] = truncated and not terminated
            if dones[i]:
                inf["terminal_observation"] = o
                o, self.reset_infos[i] = env.reset()
                self._batch.put(i, envs[i]._scan)  # type: ignore[arg-type]
            out[i] = o
            infos.append(inf)
        return out, rewards, dones, infos

    def close(self) -> None:
        if self._prefetch is not None:
            self._prefetch.close()
            self._prefetch = None
        super().close()
