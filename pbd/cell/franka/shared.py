"""A block of float64 in shared memory written by one process and read by others.

The writer bumps a sequence number to odd before writing and to even after;
a reader retries until it sees the same even number on both sides of its
copy, so it never gets half of one cycle and half of the next.
"""

from __future__ import annotations

from collections.abc import Sequence
from multiprocessing import resource_tracker, shared_memory

import numpy as np


class SharedBlock:
    """``size`` float64 values after a sequence counter, shared by name."""

    def __init__(self, size: int, name: str | None = None) -> None:
        nbytes = (size + 1) * 8
        if name is None:
            self._shm = shared_memory.SharedMemory(create=True, size=nbytes)
            self.owner = True
        else:
            self._shm = shared_memory.SharedMemory(name=name)
            # Python < 3.13 registers an attached block with the resource tracker, which
            # would unlink it when this (reading) process exits: only the owner unlinks.
            resource_tracker.unregister(self._shm._name, "shared_memory")  # type: ignore[attr-defined]
            self.owner = False
        self.name = self._shm.name
        self._array = np.ndarray((size + 1,), dtype=np.float64, buffer=self._shm.buf)
        if self.owner:
            self._array[:] = 0.0
        self._seq = 0

    def write(self, values: Sequence[float] | np.ndarray) -> None:
        """Publish ``values`` (the whole block) as one consistent snapshot."""
        a = self._array
        self._seq += 1
        a[0] = 2 * self._seq - 1
        a[1:] = values
        a[0] = 2 * self._seq

    def read(self) -> np.ndarray:
        """A consistent copy of the block."""
        a = self._array
        while True:
            before = a[0]
            copy = a[1:].copy()
            if before == a[0] and int(before) % 2 == 0:
                return copy

    def close(self) -> None:
        self._array = None  # type: ignore[assignment]
        self._shm.close()
        if self.owner:
            self._shm.unlink()
