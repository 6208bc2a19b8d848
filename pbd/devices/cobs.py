"""Consistent Overhead Byte Stuffing (COBS).

COBS removes every 0x00 from a payload at a cost of at most one byte in 254,
so 0x00 can delimit frames: a receiver that lost sync (garbage, a truncated
frame, a reconnect) is back in step at the very next delimiter.
"""

from __future__ import annotations


class CobsError(ValueError):
    """The bytes between two delimiters are not a valid COBS encoding."""


def encode(data: bytes) -> bytes:
    """Canonical COBS encoding of ``data`` (contains no 0x00)."""
    out = bytearray()
    parts = bytes(data).split(b"\x00")
    last_index = len(parts) - 1
    for index, part in enumerate(parts):
        while len(part) >= 254:
            out.append(0xFF)
            out += part[:254]
            part = part[254:]
            if not part and index == last_index:
                return bytes(out)
        out.append(len(part) + 1)
        out += part
    return bytes(out)


def decode(encoded: bytes) -> bytes:
    """Inverse of :func:`encode`; raises :class:`CobsError` on malformed input."""
    out = bytearray()
    i = 0
    n = len(encoded)
    while i < n:
        code = encoded[i]
        if code == 0:
            raise CobsError("0x00 inside a COBS frame")
        end = i + code
        if end > n:
            raise CobsError("COBS block runs past the end of the frame (truncated)")
        block = encoded[i + 1 : end]
        if 0 in block:
            raise CobsError("0x00 inside a COBS block")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
