"""Rows of floats recorded once per robot cycle, without allocating in the loop.

Appending to Python lists grows the heap every cycle: fresh memory, whose first
touch is a page fault (in a virtual machine possibly the host's too), and objects
the garbage collector would scan. Here rows go into preallocated chunks, each
touched in full when it is made (``ROWS_PER_CHUNK`` cycles apart), so a
recording cycle writes into memory that is already there.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ROWS_PER_CHUNK = 8192
"""8 s of cycles at 1 kHz per chunk (0.85 MB at the link's 13 columns)."""


class CycleRecord:
    """A growing table of ``width`` float64 columns."""

    def __init__(self, width: int, rows_per_chunk: int = ROWS_PER_CHUNK) -> None:
        self.width = width
        self.rows_per_chunk = rows_per_chunk
        self._chunks: list[np.ndarray] = []
        self._row = rows_per_chunk  # the next append makes the first chunk

    def append(self, row: Sequence[float]) -> None:
        """One row of ``width`` floats."""
        if self._row == self.rows_per_chunk:
            chunk = np.empty((self.rows_per_chunk, self.width))
            chunk.fill(0.0)  # touch every page now, not one per cycle
            self._chunks.append(chunk)
            self._row = 0
        self._chunks[-1][self._row] = row
        self._row += 1

    def rows(self) -> np.ndarray:
        """Every row appended so far (a copy, ``N x width``)."""
        if not self._chunks:
            return np.empty((0, self.width))
        return np.concatenate([*self._chunks[:-1], self._chunks[-1][: self._row]])
