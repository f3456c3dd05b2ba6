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
        #: the envs whose next scan is on its way or ready
        self._asked: set[int] = set()
        self._ready: dict[int, BatchScan] = {}

    def prepare(self, i: int) -> None:
        """Start setting up env ``i``'s next scan from where the worker's copy of its
        generator stands, unless one is on its way."""
        if i not in self._asked:
            self._send(i, None)
            self._asked.add(i)

    def _send(self, i: int, state: dict | None) -> None:
        """Ask for env ``i``'s next scan from its generator set to ``state`` (None: where
        it stands)."""
        try:
            self._conn.send((i, state))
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
        self._asked.discard(i)
        return self._ready.pop(i)

    def fetch(self, i: int, seed: int | None) -> BatchScan:
        """Env ``i``'s next scan; the one after it is set up meanwhile. With a ``seed`` (the
        env's generator just seeded), the scan is set up here, and what was on its way
        from the generator before the seed is dropped; the worker's copy of the generator
        then goes on from where it stands."""
        if seed is not None:
            if i in self._asked:
                self._take(i)
            env = self._envs[i]
            scan = env.new_scan()
            self._send(i, dict(env.np_random.bit_generator.state))
            self._asked.add(i)
            return scan
        self.prepare(i)
        scan = self._take(i)
        self.prepare(i)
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
            i, state = conn.recv()
        except EOFError:
            return
        try:
            env = envs[i]
            if state is not None:  # the state of the generator in the training process
                env.np_random.bit_generator.state = state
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
