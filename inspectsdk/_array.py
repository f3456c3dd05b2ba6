"""The few array operations the controller needs, for numpy (planning) and for any other
array library that implements them (the learning wing's ONNX export runs the same controller
code on torch tensors, :class:`inspectsdk.rl.export.TorchOps`)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class ArrayOps(Protocol):
    """Element-wise operations on the arrays of one library; ``b`` may be a Python float."""

    def clip(self, a: Any, lo: float, hi: float) -> Any: ...
    def where(self, cond: Any, a: Any, b: Any) -> Any: ...
    def maximum(self, a: Any, b: Any) -> Any: ...
    def minimum(self, a: Any, b: Any) -> Any: ...
    def columns(self, *cols: Any) -> Any: ...  # (n,) arrays -> (n, k)


class NumpyOps:
    """:class:`ArrayOps` on numpy arrays."""

    @staticmethod
    def clip(a: Any, lo: float, hi: float) -> Any:
        return np.clip(a, lo, hi)

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return np.where(cond, a, b)

    @staticmethod
    def maximum(a: Any, b: Any) -> Any:
        return np.maximum(a, b)

    @staticmethod
    def minimum(a: Any, b: Any) -> Any:
        return np.minimum(a, b)

    @staticmethod
    def columns(*cols: Any) -> Any:
        return np.stack(cols, axis=1)


NUMPY = NumpyOps()
