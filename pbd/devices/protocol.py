"""The pbd device protocol (version 1): framing, header and message bodies.

One frame on the wire is ``0x00 COBS(payload) 0x00`` where::

    payload = header | body | crc16   (all little-endian)
    header  = version:u8  type:u8  seq:u32  device_time_us:u64     (14 bytes)
    crc16   = CRC-16/CCITT-FALSE over header|body                  (2 bytes)

The leading delimiter isolates any garbage that preceded the frame, so a
frame that follows noise is never lost with it. ``docs/protocols.md`` is the
normative description; this module is its implementation and the two must
agree byte for byte.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

import numpy as np

from pbd.devices import cobs
from pbd.devices.crc import crc16_ccitt

PROTOCOL_VERSION = 1
HEADER = struct.Struct("<BBIQ")
CRC = struct.Struct("<H")
MIN_PAYLOAD = HEADER.size + CRC.size
MAX_PAYLOAD = 2048
DELIMITER = b"\x00"


class MsgType(IntEnum):
    """Message types; host → device below 0x80, device → host from 0x80."""

    GET_INFO = 0x01
    GET_CALIBRATION = 0x02
    START_STREAM = 0x03
    STOP_STREAM = 0x04
    SET_ILLUMINATION = 0x05
    GET_LAYOUT = 0x06
    UPLOAD_PATTERN = 0x10
    PLAY = 0x11
    PLAY_DIRECTION = 0x12
    STOP = 0x13
    STREAM_AMPLITUDES = 0x14
    ACK = 0x80
    INFO = 0x81
    SAMPLE = 0x82
    CALIBRATION = 0x83
    LAYOUT = 0x84


class Status(IntEnum):
    """Status codes carried by an ACK."""

    OK = 0
    UNKNOWN_COMMAND = 1
    BAD_LENGTH = 2
    BAD_ARGUMENT = 3
    NO_SUCH_PATTERN = 4
    MEMORY_FULL = 5
    NOT_SUPPORTED = 6


class DeviceKind(IntEnum):
    """What an INFO message says the device is."""

    TACTILE = 1
    HAPTIC = 2


class TactileFlag:
    """Bits of a tactile sample's ``flags`` (low byte warnings, high byte faults)."""

    OVER_RANGE = 0x0001
    BUFFER_OVERFLOW = 0x0002
    TRANSDUCER_CHANGED = 0x0004
    ILLUMINATION_FAULT = 0x0100
    TRANSDUCER_ABSENT = 0x0200
    OVERTEMP = 0x0400
    ADC_FAULT = 0x0800
    FAULT_MASK = 0xFF00

    NAMES: ClassVar[dict[int, str]] = {
        OVER_RANGE: "over_range",
        BUFFER_OVERFLOW: "buffer_overflow",
        TRANSDUCER_CHANGED: "transducer_changed",
        ILLUMINATION_FAULT: "illumination_fault",
        TRANSDUCER_ABSENT: "transducer_absent",
        OVERTEMP: "overtemp",
        ADC_FAULT: "adc_fault",
    }

    @classmethod
    def describe(cls, flags: int) -> list[str]:
        """Names of the bits set in ``flags``."""
        return [name for bit, name in cls.NAMES.items() if flags & bit]


class ProtocolError(ValueError):
    """A frame or body that does not follow the protocol."""


@dataclass(frozen=True, slots=True)
class Message:
    """One decoded frame."""

    type: int
    seq: int
    device_time_us: int
    body: bytes
    version: int = PROTOCOL_VERSION


def encode_frame(msg_type: int, seq: int, device_time_us: int, body: bytes = b"") -> bytes:
    """The delimited wire bytes of one message."""
    head = HEADER.pack(PROTOCOL_VERSION, msg_type, seq & 0xFFFFFFFF, device_time_us)
    payload = head + body
    if len(payload) + CRC.size > MAX_PAYLOAD:
        raise ProtocolError(f"body of {len(body)} bytes does not fit in one frame")
    payload += CRC.pack(crc16_ccitt(payload))
    return DELIMITER + cobs.encode(payload) + DELIMITER


def decode_payload(payload: bytes) -> Message:
    """Check length, CRC and version of a COBS-decoded payload."""
    if not MIN_PAYLOAD <= len(payload) <= MAX_PAYLOAD:
        raise ProtocolError(f"frame of {len(payload)} bytes, not {MIN_PAYLOAD}..{MAX_PAYLOAD}")
    (crc,) = CRC.unpack_from(payload, len(payload) - CRC.size)
    if crc != crc16_ccitt(payload[: -CRC.size]):
        raise _CrcMismatch("CRC mismatch")
    version, msg_type, seq, time_us = HEADER.unpack_from(payload)
    if version != PROTOCOL_VERSION:
        raise ProtocolError(f"protocol version {version}, expected {PROTOCOL_VERSION}")
    return Message(msg_type, seq, time_us, payload[HEADER.size : -CRC.size], version)


class _CrcMismatch(ProtocolError):
    pass


@dataclass
class DecoderStats:
    """What the stream decoder saw, for the drivers' statistics."""

    frames: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    resyncs: int = 0
    bytes_in: int = 0
    bytes_discarded: int = 0


class FrameDecoder:
    """Turns an arbitrary byte stream into messages, counting every error.

    Every chunk between two delimiters that is not a valid frame is discarded
    and counted once as a resync, and additionally as a CRC error (it
    COBS-decoded but its checksum is wrong) or a framing error (bad COBS, too
    short, too long, wrong version). Chunks longer than ``MAX_PAYLOAD`` are
    dropped while still arriving, so noise cannot grow the buffer.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overlong = False
        self.stats = DecoderStats()

    def feed(self, data: bytes) -> list[Message]:
        """Decode every complete frame in ``data`` (plus what was buffered)."""
        self.stats.bytes_in += len(data)
        out: list[Message] = []
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._append(data[start:])
                return out
            self._append(data[start:end])
            start = end + 1
            chunk, overlong = bytes(self._buf), self._overlong
            self._buf.clear()
            self._overlong = False
            if overlong:
                self._reject(chunk, crc=False)
            elif chunk:
                msg = self._decode(chunk)
                if msg is not None:
                    out.append(msg)

    def _append(self, part: bytes) -> None:
        if self._overlong:
            self.stats.bytes_discarded += len(part)
            return
        self._buf += part
        if len(self._buf) > 2 * MAX_PAYLOAD:
            self.stats.bytes_discarded += len(self._buf)
            self._buf.clear()
            self._overlong = True

    def _decode(self, chunk: bytes) -> Message | None:
        try:
            msg = decode_payload(cobs.decode(chunk))
        except _CrcMismatch:
            self._reject(chunk, crc=True)
            return None
        except (cobs.CobsError, ProtocolError):
            self._reject(chunk, crc=False)
            return None
        self.stats.frames += 1
        return msg

    def _reject(self, chunk: bytes, *, crc: bool) -> None:
        self.stats.resyncs += 1
        self.stats.bytes_discarded += len(chunk)
        if crc:
            self.stats.crc_errors += 1
        else:
            self.stats.framing_errors += 1


# --- message bodies -------------------------------------------------------------------------


def pack_str(text: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > 255:
        raise ProtocolError("string longer than 255 bytes")
    return bytes([len(raw)]) + raw


def unpack_str(body: bytes, offset: int) -> tuple[str, int]:
    if offset >= len(body):
        raise ProtocolError("string runs past the end of the body")
    n = body[offset]
    end = offset + 1 + n
    if end > len(body):
        raise ProtocolError("string runs past the end of the body")
    return body[offset + 1 : end].decode("utf-8", errors="replace"), end


@dataclass(frozen=True)
class DeviceInfo:
    """Identity of a device: what INFO carries."""

    kind: DeviceKind
    model: str
    serial: str
    firmware: str
    transducer_serial: str
    channels: int
    protocol_version: int = PROTOCOL_VERSION

    def encode(self) -> bytes:
        """INFO body."""
        return (
            struct.pack("<BB", self.protocol_version, int(self.kind))
            + b"".join(
                pack_str(s)
                for s in (self.model, self.serial, self.firmware, self.transducer_serial)
            )
            + struct.pack("<H", self.channels)
        )

    @classmethod
    def decode(cls, body: bytes) -> DeviceInfo:
        """Parse an INFO body."""
        if len(body) < 2:
            raise ProtocolError("INFO body too short")
        version, kind = struct.unpack_from("<BB", body)
        offset = 2
        fields = []
        for _ in range(4):
            text, offset = unpack_str(body, offset)
            fields.append(text)
        if offset + 2 != len(body):
            raise ProtocolError("INFO body has the wrong length")
        (channels,) = struct.unpack_from("<H", body, offset)
        try:
            device_kind = DeviceKind(kind)
        except ValueError as exc:
            raise ProtocolError(f"unknown device kind {kind}") from exc
        return cls(device_kind, *fields, channels=channels, protocol_version=version)


@dataclass(frozen=True)
class Ack:
    """Decoded ACK body plus its header fields."""

    acked_type: int
    status: Status
    seq: int
    device_time_us: int

    @staticmethod
    def encode_body(acked_type: int, status: Status) -> bytes:
        """ACK body."""
        return struct.pack("<BB", acked_type, int(status))

    @classmethod
    def from_message(cls, msg: Message) -> Ack:
        """Parse an ACK message."""
        if len(msg.body) != 2:
            raise ProtocolError("ACK body must be 2 bytes")
        acked, status = struct.unpack("<BB", msg.body)
        try:
            code = Status(status)
        except ValueError as exc:
            raise ProtocolError(f"unknown ACK status {status}") from exc
        return cls(acked, code, msg.seq, msg.device_time_us)


SAMPLE_HEAD = struct.Struct("<HHH")


def encode_sample(flags: int, illumination: float, counts: np.ndarray) -> bytes:
    """SAMPLE body: flags, illumination in 1/1000, channel count, u16 counts."""
    level = round(min(max(illumination, 0.0), 1.0) * 1000)
    return SAMPLE_HEAD.pack(flags, level, len(counts)) + counts.astype("<u2").tobytes()


def decode_sample(body: bytes) -> tuple[int, float, np.ndarray]:
    """Parse a SAMPLE body into (flags, illumination 0..1, counts)."""
    if len(body) < SAMPLE_HEAD.size:
        raise ProtocolError("SAMPLE body too short")
    flags, level, n = SAMPLE_HEAD.unpack_from(body)
    if len(body) != SAMPLE_HEAD.size + 2 * n:
        raise ProtocolError("SAMPLE body length does not match its channel count")
    counts = np.frombuffer(body, dtype="<u2", count=n, offset=SAMPLE_HEAD.size)
    return flags, level / 1000.0, counts
