"""Driver of the pbd haptic handheld controller: an array of LRAs.

Patterns (an amplitude envelope, a carrier frequency, a repeat count) are
uploaded once into device memory and then played by id, on an actuator
mask or toward a direction, so a contact cue costs one small command
rather than a waveform stream (the paper's ~2 ms latency). For continuous
rendering a streaming path sets every actuator's amplitude directly (the
device holds each value until the next update or its watchdog). Every
command is acknowledged with the device's timestamp; the driver measures
each call-to-ACK time and keeps the distribution.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pbd.devices.driver import SessionDriver
from pbd.devices.errors import DeviceError
from pbd.devices.link import SerialLink, open_device
from pbd.devices.protocol import (
    Ack,
    DeviceInfo,
    DeviceKind,
    Message,
    MsgType,
    ProtocolError,
    Status,
)
from pbd.devices.session import Clock, DeviceSession, DeviceState, Reply

log = logging.getLogger(__name__)

Q15 = 32767.0
ALL_ACTUATORS = 0xFFFFFFFF


@dataclass(frozen=True)
class Actuator:
    """One LRA: where it sits on the controller and which way it 'points'."""

    direction: tuple[float, float, float]
    position_m: tuple[float, float, float]
    resonant_hz: int = 170


_ACTUATOR = struct.Struct("<hhhhhhH")


@dataclass(frozen=True)
class HapticLayout:
    """The actuator array in the controller's frame (x forward, y left, z up)."""

    actuators: tuple[Actuator, ...]

    def __len__(self) -> int:
        return len(self.actuators)

    @property
    def directions(self) -> np.ndarray:
        """Unit direction of each actuator, shape (n, 3)."""
        d = np.array([a.direction for a in self.actuators], dtype=np.float64)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def encode(self) -> bytes:
        """LAYOUT body: count, then direction (Q15) and position (0.1 mm) per actuator."""
        out = bytearray([len(self.actuators)])
        for a in self.actuators:
            d = np.asarray(a.direction, dtype=np.float64)
            d = np.round(d / np.linalg.norm(d) * Q15).astype(int)
            p = np.round(np.asarray(a.position_m) * 1e4).astype(int)
            out += _ACTUATOR.pack(*d, *p, a.resonant_hz)
        return bytes(out)

    @classmethod
    def decode(cls, body: bytes) -> HapticLayout:
        """Parse a LAYOUT body."""
        if not body or len(body) != 1 + body[0] * _ACTUATOR.size:
            raise ProtocolError("LAYOUT body length does not match its actuator count")
        actuators = []
        for i in range(body[0]):
            v = _ACTUATOR.unpack_from(body, 1 + i * _ACTUATOR.size)
            actuators.append(
                Actuator(tuple(x / Q15 for x in v[:3]), tuple(x * 1e-4 for x in v[3:6]), v[6])
            )
        return cls(tuple(actuators))


def default_layout() -> HapticLayout:
    """Eight LRAs toward the corners of a cube: every direction within 55° of one."""
    actuators = []
    for sx in (1, -1):
        for sy in (1, -1):
            for sz in (1, -1):
                d = np.array([sx, sy, sz]) / np.sqrt(3.0)
                actuators.append(Actuator(tuple(d), tuple(0.02 * d), 170))
    return HapticLayout(tuple(actuators))


def direction_weights(
    directions: np.ndarray, toward: np.ndarray, sharpness: float = 2.0
) -> np.ndarray:
    """Weight 0..1 of each actuator for a cue toward ``toward``: max(0, cos θ)^sharpness.

    The best-aligned actuator gets 1, so the cue's intensity is what the user feels.
    """
    v = np.asarray(toward, dtype=np.float64)
    norm = np.linalg.norm(v)
    if norm == 0.0:
        return np.zeros(len(directions))
    w = np.clip(directions @ (v / norm), 0.0, 1.0) ** sharpness
    peak = w.max()
    return w / peak if peak > 0 else w


@dataclass(frozen=True)
class Pattern:
    """A vibration stored in device memory: envelope samples 0..1 every ``step_s``."""

    pattern_id: int
    envelope: Sequence[float]
    carrier_hz: float = 170.0
    step_s: float = 0.005
    repeat: int = 1

    _HEAD = struct.Struct("<BHHBH")

    def __post_init__(self) -> None:
        if not 0 <= self.pattern_id <= 255:
            raise ValueError("pattern_id must be 0..255")
        if not 1 <= len(self.envelope) <= 1024:
            raise ValueError("an envelope has 1..1024 points")
        if not all(0.0 <= a <= 1.0 for a in self.envelope):
            raise ValueError("envelope amplitudes must be within 0..1")
        if not 50.0 <= self.carrier_hz <= 500.0:
            raise ValueError("carrier frequency must be within 50..500 Hz")
        if not 0.0005 <= self.step_s <= 0.065:
            raise ValueError("envelope step must be within 0.5..65 ms")
        if not 0 <= self.repeat <= 255:
            raise ValueError("repeat must be 0 (until stopped) .. 255")

    @property
    def duration_s(self) -> float:
        """Length of one repetition."""
        return len(self.envelope) * self.step_s

    def encode(self) -> bytes:
        """UPLOAD_PATTERN body."""
        env = bytes(round(a * 255) for a in self.envelope)
        return (
            self._HEAD.pack(
                self.pattern_id,
                round(self.carrier_hz),
                round(self.step_s * 1e6),
                self.repeat,
                len(env),
            )
            + env
        )

    @classmethod
    def decode(cls, body: bytes) -> Pattern:
        """Parse an UPLOAD_PATTERN body (raises ValueError/ProtocolError if invalid)."""
        if len(body) < cls._HEAD.size:
            raise ProtocolError("UPLOAD_PATTERN body too short")
        pid, carrier, step_us, repeat, n = cls._HEAD.unpack_from(body)
        if len(body) != cls._HEAD.size + n:
            raise ProtocolError("UPLOAD_PATTERN envelope length mismatch")
        env = tuple(b / 255 for b in body[cls._HEAD.size :])
        return cls(pid, env, float(carrier), step_us * 1e-6, repeat)


@dataclass(frozen=True)
class ContactRendering:
    """What a contact force becomes on the array."""

    amplitudes: np.ndarray
    mask: int
    intensity: float


class ContactRenderer:
    """Maps a contact force vector (N, controller frame) to LRA amplitudes.

    Direction: the actuators aligned with the force vibrate (weights of
    :func:`direction_weights`), so the user feels where the tool is pushed.
    Intensity: 0 below ``threshold_n``, rising with the square root of the
    force above it (vibrotactile magnitude perception grows sub-linearly)
    and saturating at ``saturation_n``, so light touches remain noticeable.
    """

    def __init__(
        self,
        layout: HapticLayout,
        *,
        threshold_n: float = 0.2,
        saturation_n: float = 20.0,
        sharpness: float = 2.0,
        min_amplitude: float = 0.05,
    ) -> None:
        if not 0 <= threshold_n < saturation_n:
            raise ValueError("need 0 <= threshold_n < saturation_n")
        self.layout = layout
        self._dirs = layout.directions
        self._threshold = threshold_n
        self._saturation = saturation_n
        self._sharpness = sharpness
        self._min_amplitude = min_amplitude

    def intensity(self, force_n: float) -> float:
        """Perceived intensity 0..1 of a force magnitude."""
        if force_n <= self._threshold:
            return 0.0
        x = (force_n - self._threshold) / (self._saturation - self._threshold)
        return float(np.sqrt(min(x, 1.0)))

    def render(self, force_vec: Sequence[float]) -> ContactRendering:
        """Amplitudes (0..1 per actuator), the mask of active ones, and the intensity."""
        f = np.asarray(force_vec, dtype=np.float64)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ValueError("force_vec must be a finite 3-vector")
        intensity = self.intensity(float(np.linalg.norm(f)))
        amplitudes = intensity * direction_weights(self._dirs, f, self._sharpness)
        amplitudes[amplitudes < self._min_amplitude] = 0.0
        mask = sum(1 << i for i, a in enumerate(amplitudes) if a > 0.0)
        return ContactRendering(amplitudes, mask, intensity)


@dataclass(frozen=True)
class CommandAck:
    """A command's acknowledgement: device time and host-measured latency."""

    seq: int
    device_time_us: int
    latency_s: float


class LatencyStats:
    """Call-to-ACK latencies of the most recent commands."""

    def __init__(self, capacity: int = 10000) -> None:
        self._values: deque[float] = deque(maxlen=capacity)
        self._lock = threading.Lock()
        self.count = 0

    def add(self, seconds: float) -> None:
        """Record one latency."""
        with self._lock:
            self._values.append(seconds)
            self.count += 1

    def percentile_ms(self, q: float) -> float:
        """The q-th percentile (0..100) in ms (NaN when empty)."""
        with self._lock:
            values = np.fromiter(self._values, dtype=np.float64)
        return float(np.percentile(values, q) * 1e3) if len(values) else float("nan")

    def values_s(self) -> np.ndarray:
        """A copy of the recorded latencies (s)."""
        with self._lock:
            return np.fromiter(self._values, dtype=np.float64)


class HapticController(SessionDriver):
    """A haptic controller on a link opened by URL (context manager: start/close)."""

    def __init__(
        self,
        url: str,
        *,
        request_timeout_s: float = 0.5,
        opener: Callable[[str], SerialLink] = open_device,
        clock: Clock = time.monotonic,
    ) -> None:
        self.url = url
        self.latency = LatencyStats()
        self.stream_acks = 0
        self.stream_errors = 0
        self._clock = clock
        self._info: DeviceInfo | None = None
        self._layout: HapticLayout | None = None
        self._patterns: dict[int, Pattern] = {}
        self._session = DeviceSession(
            url,
            on_message=self._on_message,
            handshake=self._handshake,
            opener=opener,
            clock=clock,
            stall_timeout_s=None,
            request_timeout_s=request_timeout_s,
            name="haptic",
        )

    def close(self) -> None:
        """Stop every actuator (best effort) and release the link."""
        if self._session.state == DeviceState.OK:
            try:
                self.stop()
            except DeviceError:
                log.debug("%s: no ACK to STOP while closing", self.url)
        self._session.close()

    @property
    def layout(self) -> HapticLayout:
        """The actuator array reported by the device."""
        if self._layout is None:
            raise DeviceError("controller not started")
        return self._layout

    def upload_pattern(self, pattern: Pattern) -> CommandAck:
        """Store ``pattern`` in device memory under its id (replacing one with that id).

        Patterns are uploaded again automatically after a reconnect.
        """
        ack = self._command(MsgType.UPLOAD_PATTERN, pattern.encode())
        self._patterns[pattern.pattern_id] = pattern
        return ack

    def play(
        self, pattern_id: int, mask: int = ALL_ACTUATORS, intensity: float = 1.0
    ) -> CommandAck:
        """Play a stored pattern on the actuators of ``mask`` (bit i = actuator i)."""
        return self._command(
            MsgType.PLAY, struct.pack("<BIB", pattern_id, mask & ALL_ACTUATORS, _u8(intensity))
        )

    def play_direction(
        self, pattern_id: int, direction: Sequence[float], intensity: float = 1.0
    ) -> CommandAck:
        """Play a stored pattern toward ``direction``; the device weights its actuators."""
        d = np.asarray(direction, dtype=np.float64)
        norm = np.linalg.norm(d)
        if d.shape != (3,) or not np.isfinite(norm) or norm == 0.0:
            raise ValueError("direction must be a non-zero finite 3-vector")
        q = np.round(d / norm * Q15).astype(int)
        return self._command(
            MsgType.PLAY_DIRECTION, struct.pack("<BhhhB", pattern_id, *q, _u8(intensity))
        )

    def stop(self, mask: int = ALL_ACTUATORS) -> CommandAck:
        """Stop patterns and streamed amplitudes on the actuators of ``mask``."""
        return self._command(MsgType.STOP, struct.pack("<I", mask & ALL_ACTUATORS))

    def stream(self, amplitudes: Sequence[float]) -> int:
        """Set every actuator's amplitude (0..1) now, without waiting for the ACK.

        The ACK is matched on the reader thread and its latency recorded; returns
        the command's sequence number. Meant for ≥ 200 Hz continuous rendering.
        """
        values = np.asarray(amplitudes, dtype=np.float64)
        if values.shape != (len(self.layout),):
            raise ValueError(f"need {len(self.layout)} amplitudes, got {values.shape}")
        body = bytes([len(values)]) + bytes(_u8(a) for a in values)
        return self._session.send(MsgType.STREAM_AMPLITUDES, body, self._on_stream_ack)

    def render_contact(
        self, force_vec: Sequence[float], renderer: ContactRenderer | None = None
    ) -> ContactRendering:
        """Render a contact force on the streaming path; returns what was sent."""
        rendering = (renderer or ContactRenderer(self.layout)).render(force_vec)
        self.stream(rendering.amplitudes)
        return rendering

    # --- internals -------------------------------------------------------------------------

    def _command(self, msg_type: int, body: bytes) -> CommandAck:
        reply = self._session.request(msg_type, body)
        return self._record(reply)

    def _record(self, reply: Reply) -> CommandAck:
        self.latency.add(reply.latency_s)
        return CommandAck(reply.message.seq, reply.message.device_time_us, reply.latency_s)

    def _on_stream_ack(self, msg: Message, sent_at: float, received_at: float) -> None:
        self.stream_acks += 1
        self.latency.add(received_at - sent_at)
        if Ack.from_message(msg).status != Status.OK:
            self.stream_errors += 1

    def _handshake(self, session: DeviceSession) -> None:
        reply = session.request(MsgType.GET_INFO, expect=(MsgType.INFO,), retries=2)
        info = DeviceInfo.decode(reply.message.body)
        if info.kind != DeviceKind.HAPTIC:
            raise DeviceError(f"{self.url}: device is a {info.kind.name.lower()}, not haptic")
        reply = session.request(MsgType.GET_LAYOUT, expect=(MsgType.LAYOUT,), retries=2)
        layout = HapticLayout.decode(reply.message.body)
        if len(layout) != info.channels:
            raise DeviceError(
                f"{self.url}: layout has {len(layout)} actuators, device reports {info.channels}"
            )
        self._info, self._layout = info, layout
        for pattern in self._patterns.values():
            session.request(MsgType.UPLOAD_PATTERN, pattern.encode())
        session.mark_ok()

    def _on_message(self, msg: Message, host_time: float) -> None:
        log.debug("%s: ignoring unsolicited message 0x%02x", self.url, msg.type)


def _u8(value: float) -> int:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"amplitude/intensity {value} outside 0..1")
    return round(value * 255)
