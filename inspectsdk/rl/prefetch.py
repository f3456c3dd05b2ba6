"""Each env's next episode set up one episode ahead in a worker process.

The worker imports the envs' modules only (not stable-baselines3 nor torch), so that it
is ready soon after the training starts.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import shutil
import tempfile
import traceback
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym

from ..scan import BatchScan
from ..simulate import get_raycaster
from .env import ProfilometerEnv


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
