"""The training envs stepped together in one process: one batched scan a step.

:class:`ScanVecEnv` is a stable-baselines3 vector env of :class:`ProfilometerEnv` s (each
under SB3's ``Monitor``). A step advances every env's scan in one
:meth:`~inspectsdk.scan.BatchScan.step` of their stacked scans
(:meth:`~inspectsdk.scan.BatchScan.stack`), each row exactly as its env would step alone;
the vector env then hands each env its row, so that the Monitor logs its episodes as ever.
It returns what SB3's ``SubprocVecEnv`` of the same envs returns, to the bit (rewards in
float64, as that one stacks them), so a training run on it is the same run.

Each env's next episode — its surface drawn, its pass laid and its first profile taken —
is set up one episode ahead in a worker process (:class:`Prefetch`), so that the envs'
resets run beside the training instead of inside its steps.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import shutil
import tempfile
import traceback
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from ..control import residual_action
from ..scan import BatchScan
from ..simulate import get_raycaster
from .env import ProfilometerEnv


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

    def seed(self, seed: int | None = None):
        out = super().seed(seed)
        if self._prefetch is not None:  # the worker's share of the first scans reset takes
            for i in range(self.num_envs - FIRST_IN_WORKER, self.num_envs):
                self._prefetch.prepare(i, self._seeds[i])
        return out

    def reset(self):
        # the envs whose first scans this process sets up first, while the worker starts
        n = self.num_envs
        for i in sorted(range(n), key=lambda i: i >= n - FIRST_IN_WORKER):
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


#: Of the first scans of a seeded reset, those of the last envs the worker sets up while
#: it starts (its imports take as long as a few scans here); this process, the rest.
FIRST_IN_WORKER = 2


class Prefetch:
    """Each env's next scan (:meth:`ProfilometerEnv.new_scan`), set up one episode ahead
    in a worker process that holds copies of the envs and their random generators."""

    def __init__(self, envs: Sequence[ProfilometerEnv]):
        ctx = mp.get_context("forkserver")
        self._conn, child = ctx.Pipe()
        # the scans come through files (in memory where /dev/shm is): a pipe would hold the
        # worker until this process reads it, and feed the megabytes through in small pieces
        shm = Path("/dev/shm")
        self._dir = Path(tempfile.mkdtemp(prefix="inspectsdk-", dir=shm if shm.is_dir() else None))
        self._envs = list(envs)
        self._proc = ctx.Process(target=_worker, args=(child, self._envs, self._dir), daemon=True)
        self._proc.start()
        child.close()
        #: env -> the seed its one scan asked for was asked with (None: its generator's
        #: next), while that scan is on its way or ready
        self._asked: dict[int, int | None] = {}
        self._ready: dict[int, BatchScan] = {}

    def prepare(self, i: int, seed: int | None) -> None:
        """Start setting up env ``i``'s next scan: with a ``seed``, the first of its
        generator seeded so; else its generator's next. What was on its way is dropped."""
        if i in self._asked:
            if self._asked[i] == seed:
                return
            self._take(i)
        self._send(i, seed)
        self._asked[i] = seed

    def _send(self, i: int, start: int | dict | None) -> None:
        """Ask for env ``i``'s next scan from ``start``: a seed, a generator state, or
        (None) where its generator stands."""
        try:
            self._conn.send((i, start))
        except OSError:
            raise RuntimeError("the envs' prefetch worker died") from None

    def _take(self, i: int) -> BatchScan:
        while i not in self._ready:
            try:
                j, path, error = self._conn.recv()
            except (EOFError, OSError):
                raise RuntimeError("the envs' prefetch worker died") from None
            if error:
                raise RuntimeError(f"setting up env {j}'s next episode failed:\n{error}")
            with open(path, "rb") as f:
                scan = pickle.load(f)
            os.unlink(path)
            if scan._caster == _TRAINING_PIECE:  # this process's own, built once
                scan._caster = get_raycaster(self._envs[j].training_piece(), scan.backend)
            self._ready[j] = scan
        del self._asked[i]
        return self._ready.pop(i)

    def fetch(self, i: int, seed: int | None) -> BatchScan:
        """Env ``i``'s next scan, as :meth:`prepare` describes; the one after it is set up
        meanwhile. A seeded scan not asked for ahead is set up here, by the env just
        seeded; the worker's copy of its generator then goes on from where it stands."""
        if seed is not None and self._asked.get(i, -1) != seed:
            if i in self._asked:  # set up from the generator before the seed
                self._take(i)
            env = self._envs[i]
            scan = env.new_scan()
            self._send(i, dict(env.np_random.bit_generator.state))
            self._asked[i] = None
            return scan
        self.prepare(i, seed)
        scan = self._take(i)
        self.prepare(i, None)
        return scan

    def close(self) -> None:
        """Stop the worker; what it set up ahead is dropped."""
        self._proc.terminate()
        self._proc.join()
        self._conn.close()
        shutil.rmtree(self._dir, ignore_errors=True)


#: In a scan from the worker, the ray caster of the training piece, which the training
#: process keeps (:meth:`ProfilometerEnv.training_piece`).
_TRAINING_PIECE = "training piece"


def _worker(conn, envs: list[ProfilometerEnv], folder: Path) -> None:
    count = 0
    while True:
        try:
            i, start = conn.recv()
        except EOFError:
            return
        try:
            env = envs[i]
            if isinstance(start, dict):  # the state of the generator in the training process
                env.np_random.bit_generator.state = start
            elif start is not None:
                gym.Env.reset(env, seed=start)  # seeds its generator, as its reset would
            scan = env.new_scan()
            if scan.part is env._training_piece:
                scan._caster = _TRAINING_PIECE
            scan.__dict__["part"] = None  # stepping needs the caster only, not the mesh
            path = folder / f"{os.getpid()}-{count}.pkl"
            count += 1
            with open(path, "wb") as f:
                pickle.dump(scan, f, protocol=pickle.HIGHEST_PROTOCOL)
            conn.send((i, str(path), None))
        except Exception:
            conn.send((i, None, traceback.format_exc()))
