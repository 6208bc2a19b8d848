"""Tactile calibration: the transducer's own gains, the host's online tare.

A replaceable transducer carries its factory calibration (gain in Pa per ADC
count and zero count per taxel, plus taxel geometry) and reports it through
CALIBRATION, so swapping a transducer needs no offline recalibration. What
drifts (the zero under the current mounting) is removed by an online tare on
the host. Both are keyed to the transducer serial: a tare taken on one
transducer is never applied to another.
"""

from __future__ import annotations

import json
import struct
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbd.devices.protocol import ProtocolError, pack_str, unpack_str
from pbd.files import write_atomic

_GEOMETRY = struct.Struct("<BBf")


@dataclass(frozen=True)
class TactileCalibration:
    """Factory calibration of one transducer (taxels in row-major order)."""

    transducer_serial: str
    rows: int
    cols: int
    pitch_m: float
    gain_pa_per_count: np.ndarray
    zero_counts: np.ndarray

    @property
    def channels(self) -> int:
        """Number of taxels."""
        return self.rows * self.cols

    @property
    def taxel_area_m2(self) -> float:
        """Area each taxel integrates over (force = Σ pressure · area)."""
        return self.pitch_m * self.pitch_m

    def to_pascal(self, counts: np.ndarray) -> np.ndarray:
        """Pressures in Pa of raw ADC counts."""
        return (counts.astype(np.float64) - self.zero_counts) * self.gain_pa_per_count

    def to_counts(self, pressures_pa: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_pascal` as floats (the simulated transducer uses it)."""
        return pressures_pa / self.gain_pa_per_count + self.zero_counts

    def encode(self) -> bytes:
        """CALIBRATION body."""
        return (
            pack_str(self.transducer_serial)
            + _GEOMETRY.pack(self.rows, self.cols, self.pitch_m)
            + np.asarray(self.gain_pa_per_count, dtype="<f4").tobytes()
            + np.asarray(np.round(self.zero_counts), dtype="<u2").tobytes()
        )

    @classmethod
    def decode(cls, body: bytes) -> TactileCalibration:
        """Parse a CALIBRATION body."""
        serial, offset = unpack_str(body, 0)
        if len(body) < offset + _GEOMETRY.size:
            raise ProtocolError("CALIBRATION body too short")
        rows, cols, pitch = _GEOMETRY.unpack_from(body, offset)
        offset += _GEOMETRY.size
        n = rows * cols
        if len(body) != offset + 6 * n:
            raise ProtocolError("CALIBRATION body length does not match rows × cols")
        gain = np.frombuffer(body, dtype="<f4", count=n, offset=offset).astype(np.float64)
        zero = np.frombuffer(body, dtype="<u2", count=n, offset=offset + 4 * n)
        if pitch <= 0 or not np.all(gain > 0):
            raise ProtocolError("CALIBRATION has a non-positive pitch or gain")
        return cls(serial, rows, cols, float(pitch), gain, zero.astype(np.float64))


class TareStore:
    """Tare offsets (Pa per taxel) keyed by transducer serial, optionally persisted.

    With a ``path`` the offsets survive restarts (JSON, rewritten on each
    change), so a remounted transducer comes back tared.
    """

    def __init__(self, path: Path | str | None = None) -> None:
        self._path = Path(path) if path is not None else None
        self._offsets: dict[str, np.ndarray] = {}
        self._lock = threading.Lock()
        if self._path is not None and self._path.exists():
            raw = json.loads(self._path.read_text())
            self._offsets = {k: np.asarray(v, dtype=np.float64) for k, v in raw.items()}

    def get(self, transducer_serial: str) -> np.ndarray | None:
        """Offsets for that transducer, or None if it was never tared."""
        with self._lock:
            value = self._offsets.get(transducer_serial)
            return None if value is None else value.copy()

    def set(self, transducer_serial: str, offsets: np.ndarray | None) -> None:
        """Store (or with None forget) the offsets of a transducer."""
        with self._lock:
            if offsets is None:
                self._offsets.pop(transducer_serial, None)
            else:
                self._offsets[transducer_serial] = np.asarray(offsets, dtype=np.float64).copy()
            if self._path is not None:
                data = {k: v.tolist() for k, v in self._offsets.items()}
                write_atomic(self._path, json.dumps(data, indent=1))
