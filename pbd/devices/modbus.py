"""Modbus RTU: frames, a client (master) and a frame splitter for slaves.

Only what the Robotiq grippers use: read holding registers (0x03), read
input registers (0x04) and write multiple registers (0x10). Frames are
``address | function | data | CRC-16/MODBUS (low byte first)``; registers are
big-endian 16-bit words.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

from pbd.devices.crc import crc16_modbus
from pbd.devices.errors import DeviceError, DeviceTimeout
from pbd.devices.link import SerialLink

READ_HOLDING = 0x03
READ_INPUT = 0x04
WRITE_MULTIPLE = 0x10

EXCEPTION_NAMES = {
    1: "illegal function",
    2: "illegal data address",
    3: "illegal data value",
    4: "slave device failure",
    6: "slave device busy",
}


class ModbusException(DeviceError):
    """The slave answered with a Modbus exception response."""

    def __init__(self, function: int, code: int) -> None:
        self.function = function
        self.code = code
        name = EXCEPTION_NAMES.get(code, "unknown exception")
        super().__init__(f"Modbus exception {code} ({name}) to function 0x{function:02x}")


def with_crc(frame: bytes) -> bytes:
    """``frame`` followed by its CRC, low byte first."""
    return frame + struct.pack("<H", crc16_modbus(frame))


def crc_ok(frame: bytes) -> bool:
    """Whether the last two bytes of ``frame`` are the CRC of the rest."""
    return len(frame) >= 4 and struct.unpack("<H", frame[-2:])[0] == crc16_modbus(frame[:-2])


def request_length(buf: bytes | bytearray) -> int | None:
    """Length of the request starting ``buf`` (0 if unknowable, None if more bytes needed)."""
    if len(buf) < 2:
        return None
    fc = buf[1]
    if fc in (READ_HOLDING, READ_INPUT, 0x06):
        return 8
    if fc == WRITE_MULTIPLE:
        return None if len(buf) < 7 else 9 + buf[6]
    return 0


@dataclass
class ModbusStats:
    """Counters of a Modbus client."""

    requests: int = 0
    timeouts: int = 0
    crc_errors: int = 0
    exceptions: int = 0
    retries: int = 0


class ModbusRtuClient:
    """A Modbus RTU master on a :class:`SerialLink`, with timeouts and retries."""

    def __init__(
        self,
        link: SerialLink,
        slave_id: int = 9,
        *,
        timeout_s: float = 0.3,
        retries: int = 2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not 1 <= slave_id <= 247:
            raise ValueError("Modbus slave id must be 1..247")
        self.link = link
        self.slave_id = slave_id
        self.stats = ModbusStats()
        self._timeout = timeout_s
        self._retries = retries
        self._clock = clock

    def read_holding_registers(self, address: int, count: int) -> list[int]:
        """Function 0x03."""
        return self._read(READ_HOLDING, address, count)

    def read_input_registers(self, address: int, count: int) -> list[int]:
        """Function 0x04."""
        return self._read(READ_INPUT, address, count)

    def write_registers(self, address: int, values: list[int]) -> None:
        """Function 0x10; the slave echoes address and count."""
        if not 1 <= len(values) <= 123:
            raise ValueError("write 1..123 registers at once")
        body = struct.pack(">HHB", address, len(values), 2 * len(values))
        body += struct.pack(f">{len(values)}H", *values)
        reply = self._transact(WRITE_MULTIPLE, body, 8)
        if struct.unpack(">HH", reply[2:6]) != (address, len(values)):
            raise DeviceError("Modbus write echo does not match the request")

    def _read(self, function: int, address: int, count: int) -> list[int]:
        if not 1 <= count <= 125:
            raise ValueError("read 1..125 registers at once")
        reply = self._transact(function, struct.pack(">HH", address, count), 5 + 2 * count)
        if reply[2] != 2 * count:
            raise DeviceError("Modbus read reply has the wrong byte count")
        return list(struct.unpack(f">{count}H", reply[3 : 3 + 2 * count]))

    def _transact(self, function: int, body: bytes, reply_len: int) -> bytes:
        frame = with_crc(bytes([self.slave_id, function]) + body)
        last_error: DeviceError | None = None
        for attempt in range(self._retries + 1):
            if attempt:
                self.stats.retries += 1
            self.stats.requests += 1
            self.link.reset_input()
            self.link.write(frame)
            try:
                return self._receive(function, reply_len)
            except ModbusException:
                self.stats.exceptions += 1
                raise
            except DeviceTimeout as exc:
                self.stats.timeouts += 1
                last_error = exc
            except _BadCrc as exc:
                self.stats.crc_errors += 1
                last_error = exc
        raise last_error

    def _receive(self, function: int, reply_len: int) -> bytes:
        buf = bytearray()
        deadline = self._clock() + self._timeout
        while True:
            if len(buf) >= 5 and buf[1] == function | 0x80:
                head = bytes(buf[:5])
                if not crc_ok(head):
                    raise _BadCrc("Modbus exception reply with a bad CRC")
                raise ModbusException(function, head[2])
            if len(buf) >= reply_len:
                reply = bytes(buf[:reply_len])
                if not crc_ok(reply) or reply[0] != self.slave_id or reply[1] != function:
                    raise _BadCrc("Modbus reply with a bad CRC or header")
                return reply
            left = deadline - self._clock()
            if left <= 0:
                raise DeviceTimeout(
                    f"{self.link.url}: no Modbus reply from slave {self.slave_id} "
                    f"in {self._timeout * 1e3:.0f} ms"
                )
            buf += self.link.read_some(left)


class _BadCrc(DeviceError):
    pass
