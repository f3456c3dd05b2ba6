"""A Ray session for the batch and the seed sweep: the cluster at an address (or
``RAY_ADDRESS``), else a local Ray, stopped afterwards where this started it."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ._parallel import WORKERS_ENV

#: Each task keeps to one thread of these, and to one process (``INSPECTSDK_WORKERS``).
_THREADS = ("OMP", "OPENBLAS", "MKL", "NUMBA")


def wanted(use_ray: bool | None, address: str | None) -> bool:
    """Whether to run on Ray: ``use_ray``, or where it is None, whether Ray is installed.
    Raises ValueError for an ``address`` that cannot be joined (no Ray, or ``use_ray=False``:
    ``--no-ray``)."""
    if use_ray is None:
        import importlib.util

        use_ray = importlib.util.find_spec("ray") is not None
    if address and not use_ray:
        raise ValueError(
            f"address {address!r}: joining a Ray cluster needs Ray (pip install "
            "'inspectsdk[scale]'), and not --no-ray"
        )
    return use_ray


@contextmanager
def session(address: str | None, workers: int | None, what: str) -> Iterator[Any]:
    """``with session(address, workers, "batch") as ray:``, ray initialised: joined to
    ``address`` (or ``RAY_ADDRESS``), else a local Ray with ``workers`` CPUs (all by
    default). Raises ImportError naming ``what`` where Ray is not installed."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"{what} on Ray needs ray: pip install 'inspectsdk[scale]'") from exc
    address = address or os.environ.get("RAY_ADDRESS")
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        else:
            kwargs["num_cpus"] = workers or os.cpu_count() or 1
        env = {f"{t}_NUM_THREADS": "1" for t in _THREADS}
        env[WORKERS_ENV] = "1"  # and to its own process: no forked pools of a Ray worker
        kwargs["runtime_env"] = {"env_vars": env}
        ray.init(**kwargs)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
