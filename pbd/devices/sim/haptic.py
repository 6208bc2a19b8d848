"""Firmware emulator of the pbd haptic controller.

It keeps uploaded patterns in a bounded memory, plays them by id on an
actuator mask or toward a direction (weighting its own actuators with the
same cosine law as the host's renderer), takes streamed amplitudes (held
until the next update, zeroed by a watchdog if the host goes quiet) and
acknowledges every command at once with its timestamp. ``amplitudes(t)``
is what each LRA is driven with at time ``t``, for tests and the sim cell.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pbd.devices.haptic import HapticLayout, Pattern, default_layout, direction_weights
from pbd.devices.protocol import DeviceInfo, DeviceKind, Message, MsgType, ProtocolError, Status
from pbd.devices.sim.firmware import PbdFirmware


@dataclass
class _Playback:
    pattern: Pattern
    gain: float
    started: float


class HapticSimulator(PbdFirmware):
    """A simulated haptic controller; ``serve()`` it, then open the URL with the driver."""

    def __init__(
        self,
        layout: HapticLayout | None = None,
        *,
        memory_bytes: int = 8192,
        max_patterns: int = 32,
        stream_watchdog_s: float = 0.1,
        model: str = "PBD-HAP8",
        serial: str = "HC-000001",
        firmware: str = "1.1.0",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(clock)
        self.layout = layout or default_layout()
        self.patterns: dict[int, Pattern] = {}
        self.stream_updates = 0
        self._dirs = self.layout.directions
        self._memory = memory_bytes
        self._max_patterns = max_patterns
        self._watchdog = stream_watchdog_s
        self._identity = (model, serial, firmware)
        n = len(self.layout)
        self._playing: list[_Playback | None] = [None] * n
        self._stream = np.zeros(n)
        self._stream_at = -np.inf

    def info(self) -> DeviceInfo:
        """What the device reports in INFO."""
        return DeviceInfo(DeviceKind.HAPTIC, *self._identity, "", len(self.layout))

    def report(self) -> dict:
        """Counters of the emulated firmware."""
        with self.lock:
            return {
                "kind": "haptic",
                "commands": self.commands,
                "stream_updates": self.stream_updates,
                "patterns": len(self.patterns),
            }

    def amplitudes(self, at: float | None = None) -> np.ndarray:
        """Drive amplitude 0..1 of each actuator at time ``at`` (now by default)."""
        t = self.clock() if at is None else at
        with self.lock:
            out = np.zeros(len(self.layout))
            if t - self._stream_at <= self._watchdog:
                out = self._stream.copy()
            for i, play in enumerate(self._playing):
                if play is not None:
                    out[i] = max(out[i], play.gain * _envelope_at(play, t))
            return out

    # --- commands --------------------------------------------------------------------------

    def handle_get_info(self, msg: Message, now: float) -> None:
        self.send(MsgType.INFO, msg.seq, self.info().encode())

    def handle_get_layout(self, msg: Message, now: float) -> None:
        self.send(MsgType.LAYOUT, msg.seq, self.layout.encode())

    def handle_upload_pattern(self, msg: Message, now: float) -> None:
        try:
            pattern = Pattern.decode(msg.body)
        except ProtocolError:
            raise
        except ValueError:
            self.ack(msg, Status.BAD_ARGUMENT)
            return
        others = {k: v for k, v in self.patterns.items() if k != pattern.pattern_id}
        used = sum(len(p.envelope) for p in others.values())
        if len(others) >= self._max_patterns or used + len(pattern.envelope) > self._memory:
            self.ack(msg, Status.MEMORY_FULL)
            return
        others[pattern.pattern_id] = pattern
        self.patterns = others
        self.ack(msg)

    def handle_play(self, msg: Message, now: float) -> None:
        if len(msg.body) != 6:
            raise ProtocolError("PLAY body is 6 bytes")
        pid, mask, intensity = struct.unpack("<BIB", msg.body)
        gains = np.array(
            [intensity / 255 if mask >> i & 1 else 0.0 for i in range(len(self.layout))]
        )
        self._start(msg, pid, gains, now)

    def handle_play_direction(self, msg: Message, now: float) -> None:
        if len(msg.body) != 8:
            raise ProtocolError("PLAY_DIRECTION body is 8 bytes")
        pid, dx, dy, dz, intensity = struct.unpack("<BhhhB", msg.body)
        if dx == dy == dz == 0:
            self.ack(msg, Status.BAD_ARGUMENT)
            return
        gains = intensity / 255 * direction_weights(self._dirs, np.array([dx, dy, dz], float))
        self._start(msg, pid, gains, now)

    def handle_stop(self, msg: Message, now: float) -> None:
        if len(msg.body) != 4:
            raise ProtocolError("STOP body is 4 bytes")
        (mask,) = struct.unpack("<I", msg.body)
        for i in range(len(self.layout)):
            if mask >> i & 1:
                self._playing[i] = None
                self._stream[i] = 0.0
        self.ack(msg)

    def handle_stream_amplitudes(self, msg: Message, now: float) -> None:
        n = len(self.layout)
        if len(msg.body) != 1 + n or msg.body[0] != n:
            self.ack(msg, Status.BAD_LENGTH)
            return
        self._stream = np.frombuffer(msg.body, dtype=np.uint8, offset=1) / 255.0
        self._stream_at = now
        self.stream_updates += 1
        self.ack(msg)

    def _start(self, msg: Message, pid: int, gains: np.ndarray, now: float) -> None:
        pattern = self.patterns.get(pid)
        if pattern is None:
            self.ack(msg, Status.NO_SUCH_PATTERN)
            return
        for i, gain in enumerate(gains):
            if gain > 0.0:
                self._playing[i] = _Playback(pattern, float(gain), now)
        self.ack(msg)


def _envelope_at(play: _Playback, t: float) -> float:
    p = play.pattern
    elapsed = t - play.started
    if elapsed < 0:
        return 0.0
    index = int(elapsed / p.step_s)
    if p.repeat and index >= len(p.envelope) * p.repeat:
        return 0.0
    return float(p.envelope[index % len(p.envelope)])
