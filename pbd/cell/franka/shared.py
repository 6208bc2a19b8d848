"""A block of float64 in shared memory written by one process and read by others.

The writer bumps a sequence number to odd before writing and to even after;
a reader retries until it sees the same even number on both sides of its
copy, so it never gets half of one cycle and half of the next. Writes and the
non-waiting read go through ``struct`` (one C call per part): the robot link
writes every cycle, and numpy's per-call overhead on a few dozen floats costs
more than the copy.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from multiprocessing import resource_tracker, shared_memory

import numpy as np

_SEQ = struct.Struct("d")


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
        self._buf = self._shm.buf
        self._array = np.ndarray((size + 1,), dtype=np.float64, buffer=self._buf)
        if self.owner:
            self._array[:] = 0.0
        self._seq = 0
        self._all = struct.Struct(f"{size + 1}d")
        self._parts: dict[int, struct.Struct] = {}

    def write(self, values: Sequence[float]) -> None:
        """Publish ``values`` (the whole block) as one consistent snapshot."""
        self.write_parts((0, values))

    def write_parts(self, *parts: tuple[int, Sequence[float]]) -> None:
        """Publish several ``(index, values)`` runs of the block as one snapshot."""
        buf = self._buf
        self._seq += 1
        _SEQ.pack_into(buf, 0, 2 * self._seq - 1)
        for at, values in parts:
            packer = self._parts.get(len(values))
            if packer is None:
                packer = self._parts[len(values)] = struct.Struct(f"{len(values)}d")
            packer.pack_into(buf, 8 * (at + 1), *values)
        _SEQ.pack_into(buf, 0, 2 * self._seq)

    def read(self) -> np.ndarray:
        """A consistent copy of the block."""
        while True:
            copy = self.read_once()
            if copy is not None:
                return copy

    def read_once(self) -> np.ndarray | None:
        """A consistent copy, or None if a write was under way: a real-time reader must not
        spin on a writer that was stopped in the middle of one."""
        a = self._array
        before = a[0]
        copy = a[1:].copy()
        if before == a[0] and int(before) % 2 == 0:
            return copy
        return None

    def try_read(self) -> tuple[float, ...] | None:
        """A consistent copy, or None while a write is under way (a reader that must not
        wait: the writer may have been stopped in the middle of one)."""
        values = self._all.unpack_from(self._buf, 0)
        seq = values[0]
        if seq % 2 == 0 and _SEQ.unpack_from(self._buf, 0)[0] == seq:
            return values[1:]
        return None

    def close(self) -> None:
        self._array = None  # type: ignore[assignment]
        self._buf = None  # type: ignore[assignment]
        self._shm.close()
        if self.owner:
            self._shm.unlink()
