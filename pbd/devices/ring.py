"""A fixed-capacity ring of tactile samples in preallocated numpy arrays.

Preallocation keeps the 1 kHz reader free of allocation and lets windowed
statistics be computed with vector operations on a contiguous copy.
"""

from __future__ import annotations

import threading

import numpy as np


class SampleRing:
    """The last ``capacity`` samples: seq, device time, host time, flags, pressures."""

    def __init__(self, capacity: int, channels: int) -> None:
        self.capacity = capacity
        self.channels = channels
        self._seq = np.zeros(capacity, dtype=np.int64)
        self._device_us = np.zeros(capacity, dtype=np.int64)
        self._host = np.zeros(capacity, dtype=np.float64)
        self._flags = np.zeros(capacity, dtype=np.uint16)
        self._pressures = np.zeros((capacity, channels), dtype=np.float64)
        self._next = 0
        self._count = 0
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return self._count

    def push(
        self, seq: int, device_us: int, host: float, flags: int, pressures: np.ndarray
    ) -> None:
        """Append one sample, overwriting the oldest when full."""
        with self._lock:
            i = self._next
            self._seq[i] = seq
            self._device_us[i] = device_us
            self._host[i] = host
            self._flags[i] = flags
            self._pressures[i] = pressures
            self._next = (i + 1) % self.capacity
            self._count = min(self._count + 1, self.capacity)

    def since_device_us(self, start_us: int) -> dict[str, np.ndarray]:
        """Copies (oldest first) of the samples whose device time is ≥ ``start_us``."""
        with self._lock:
            order = (np.arange(self._count) + self._next - self._count) % self.capacity
            keep = order[self._device_us[order] >= start_us]
            return {
                "seq": self._seq[keep].copy(),
                "device_us": self._device_us[keep].copy(),
                "host": self._host[keep].copy(),
                "flags": self._flags[keep].copy(),
                "pressures": self._pressures[keep].copy(),
            }

    def clear(self) -> None:
        """Forget every sample (e.g. after the transducer changed)."""
        with self._lock:
            self._next = 0
            self._count = 0
