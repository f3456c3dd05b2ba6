"""Run independent jobs (one per scan pass) in forked worker processes.

IK and toppra timing are Python-bound, so threads do not help; each pass is independent, so
processes do. Workers are forked (Linux): they inherit the robot and its kinematics without
pickling them, and return plain arrays. BLAS runs on one thread while they do (set here
before the fork, which they inherit): two workers on two cores, each with OpenBLAS's own
threads, ran toppra at half the speed of one process.
Where fork is unavailable, or for one worker, the jobs run in this process; either way the
results are the same.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from typing import Any

from .errors import InspectError

_JOB: Callable[..., Any] | None = None


def _worker_init() -> None:
    """A worker ends on SIGTERM (the pool's own stop) whatever handler its parent had (the
    CLI raises on SIGTERM, which inside a worker could leave the pool's queue locked), and
    leaves Ctrl-C to its parent, which stops the pool."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(args: tuple) -> Any:
    assert _JOB is not None
    return _JOB(*args)


#: The environment variable that sets the worker count where none is given (every core
#: without it); a Ray task of the batch sets it to 1, its one CPU.
WORKERS_ENV = "INSPECTSDK_WORKERS"


def workers_for(workers: int | None, jobs: int) -> int:
    """The worker count to use: ``None`` means ``$INSPECTSDK_WORKERS``, else every core;
    never more than the jobs."""
    if workers is None:
        value = os.environ.get(WORKERS_ENV, "")
        if value and not (value.isdigit() and int(value) >= 1):
            raise InspectError(f"{WORKERS_ENV}={value!r}: give a whole number >= 1, or unset it")
        workers = int(value) if value else os.cpu_count() or 1
    n = int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1 or None, got {workers}")
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n, jobs))


def parallel_map(fn: Callable[..., Any], jobs: Sequence[tuple], workers: int) -> list[Any]:
    """[fn(*job) for job in jobs], over ``workers`` forked processes, in order."""
    global _JOB
    if workers <= 1 or len(jobs) < 2:
        return [fn(*job) for job in jobs]
    from threadpoolctl import threadpool_limits

    _JOB = fn
    try:
        with (
            threadpool_limits(limits=1),
            multiprocessing.get_context("fork").Pool(workers, _worker_init) as pool,
        ):
            # many small jobs (placement candidates) in chunks, a few large ones (passes) one
            # by one
            return pool.map(_run, jobs, chunksize=max(1, len(jobs) // (16 * workers)))
    finally:
        _JOB = None
