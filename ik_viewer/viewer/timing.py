"""Frame-time bookkeeping, numpy only (no GL)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


class FrameTimes:
    """The last ``capacity`` frame times in milliseconds, in a preallocated ring."""

    def __init__(self, capacity: int) -> None:
        self._ms = np.zeros(capacity)
        self._count = 0

    def append(self, ms: float) -> None:
        self._ms[self._count % self._ms.size] = ms
        self._count += 1

    def clear(self) -> None:
        self._count = 0

    def __len__(self) -> int:
        return min(self._count, self._ms.size)

    def __getitem__(self, i: int) -> float:
        """``[-1]`` is the latest frame."""
        n = len(self)
        if not -n <= i < n:
            raise IndexError(i)
        first = self._count - n
        return float(self._ms[(first + i % n) % self._ms.size])

    def values(self) -> NDArray[np.float64]:
        """Oldest first."""
        n = len(self)
        idx = (np.arange(self._count - n, self._count)) % self._ms.size
        return self._ms[idx]

    def __array__(self, dtype: Any = None, copy: Any = None) -> NDArray[np.float64]:
        v = self.values()
        return v.astype(dtype) if dtype is not None else v
