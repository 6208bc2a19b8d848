"""CRC-16 checksums of the two wire protocols.

* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection) guards every
  frame of the pbd tactile/haptic protocol; ``binascii.crc_hqx`` computes it in C,
  which matters at 1 kHz.
* CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF) guards Modbus RTU frames
  (the Robotiq gripper); frames are a few bytes, so a table in Python is enough.
"""

from __future__ import annotations

import binascii


def crc16_ccitt(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value of b"123456789" is 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def _modbus_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_MODBUS_TABLE = _modbus_table()


def crc16_modbus(data: bytes) -> int:
    """CRC-16/MODBUS of ``data``; sent low byte first (check value 0x4B37)."""
    crc = 0xFFFF
    for byte in data:
        crc = (crc >> 8) ^ _MODBUS_TABLE[(crc ^ byte) & 0xFF]
    return crc
