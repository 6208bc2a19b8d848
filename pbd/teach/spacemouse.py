"""A 3Dconnexion SpaceMouse as a teleoperation source, read from Linux ``hidraw``.

No driver library: the device's HID input reports are read from
``/dev/hidrawN`` (non-blocking) and parsed here:

- report 1: translation, three little-endian int16 (x, y, z); on the
  wireless models report 1 carries 12 bytes, translation then rotation;
- report 2: rotation, three int16 (rx, ry, rz);
- report 3: the buttons, a little-endian bit mask.

The puck is a velocity device: a deflection (±``full_scale`` counts, with a
``deadband``) is a TCP velocity up to ``max_linear`` m/s and ``max_angular``
rad/s, integrated into a virtual controller pose that the clutch then maps
like any other controller. Button 0 is a deadman: held, the clutch is
engaged; released, the robot holds. Button 1 captures the next keyframe.
``axes`` maps the device's raw axes (x right, y towards the user, z down)
to the world (default: push forward = +x, left = +y, lift = +z).
"""

from __future__ import annotations

import errno
import os
import struct
from collections.abc import Callable

import numpy as np

from pbd.teach import buttons as B
from pbd.teach.sources import TeleopSample, apply_delta

RAW_TO_WORLD = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def report(report_id: int, *values: int) -> bytes:
    """One HID input report as the device sends it (for simulators and tests)."""
    if report_id == 3:
        return struct.pack("<BH", 3, values[0])
    return struct.pack(f"<B{len(values)}h", report_id, *values)


class SpaceMouseSource:
    """Reads a SpaceMouse's hidraw node; ``read()`` returns a sample per poll while present."""

    def __init__(
        self,
        path: str,
        clock: Callable[[], float],
        *,
        wireless: bool = False,
        max_linear: float = 0.1,
        max_angular: float = 0.5,
        full_scale: int = 350,
        deadband: int = 10,
        axes: np.ndarray = RAW_TO_WORLD,
    ) -> None:
        self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        self._clock = clock
        self._lengths = {1: 13 if wireless else 7, 2: 7, 3: 3}
        self.max_linear, self.max_angular = max_linear, max_angular
        self.full_scale, self.deadband = full_scale, deadband
        self.axes = np.asarray(axes, dtype=float)
        self.translation = np.zeros(3)
        self.rotation = np.zeros(3)
        self.buttons = 0
        self.pose = np.eye(4)
        self.present = True
        self.bad_reports = 0
        self._buffer = b""
        self._pressed: set[str] = set()
        self._last: float | None = None

    def _drain(self) -> None:
        while True:
            try:
                data = os.read(self.fd, 64)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EINTR):
                    return
                self.present = False  # unplugged
                return
            if not data:
                return  # FIFO without a writer (simulator gone) or end of stream
            self._buffer += data
            self._parse()

    def _parse(self) -> None:
        buf = self._buffer
        while buf:
            length = self._lengths.get(buf[0])
            if length is None:
                self.bad_reports += 1
                buf = buf[1:]  # resynchronise on the next report id
                continue
            if len(buf) < length:
                break
            rep, buf = buf[:length], buf[length:]
            if rep[0] == 1:
                values = struct.unpack(f"<{(length - 1) // 2}h", rep[1:])
                self.translation = np.array(values[:3], dtype=float)
                if len(values) == 6:
                    self.rotation = np.array(values[3:], dtype=float)
            elif rep[0] == 2:
                self.rotation = np.array(struct.unpack("<3h", rep[1:]), dtype=float)
            else:
                mask = struct.unpack("<H", rep[1:])[0]
                if mask & 2 and not self.buttons & 2:
                    self._pressed.add(B.NEXT_KEYFRAME)
                self.buttons = mask
        self._buffer = buf

    def _scaled(self, raw: np.ndarray, top: float) -> np.ndarray:
        live = np.where(np.abs(raw) > self.deadband, raw, 0.0)
        return self.axes @ (np.clip(live / self.full_scale, -1.0, 1.0) * top)

    def read(self) -> TeleopSample | None:
        self._drain()
        if not self.present:
            return None
        now = self._clock()
        dt = 0.0 if self._last is None else max(now - self._last, 0.0)
        self._last = now
        v = self._scaled(self.translation, self.max_linear)
        w = self._scaled(self.rotation, self.max_angular)
        self.pose = apply_delta(self.pose, v * dt, w * dt)
        pressed, self._pressed = frozenset(self._pressed), set()
        return TeleopSample(self.pose.copy(), pressed, bool(self.buttons & 1), now)

    def close(self) -> None:
        os.close(self.fd)
