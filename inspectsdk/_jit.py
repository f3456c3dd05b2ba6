"""numba compilation of the package's per-point loops, at first use."""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import cache
from typing import Any

_LOCK = threading.Lock()


@cache
def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` compiled with numba (cached on disk), serial and without the interpreter's
    lock: the simulator's threads run such loops side by side, and a process that scans
    alone (each of the training's env processes) starts no threads (numba's parallel loop
    there cut the training to a third). Threads that ask at once wait for one import (a
    half-imported numba raised AttributeError in the others).

    Raises:
        ImportError: numba is not installed.
    """
    with _LOCK:
        import numba

        return numba.njit(cache=True, nogil=True)(fn)
