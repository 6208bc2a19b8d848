"""Common firmware of the simulated pbd-protocol devices (tactile, haptic).

It decodes host commands with the same :class:`FrameDecoder` the drivers
use, dispatches them to ``handle_<name>`` methods, answers with the echoed
sequence number and a device timestamp, and can corrupt or truncate the
frames it sends so the drivers' error paths are exercised on real bytes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from pbd.devices import cobs
from pbd.devices.crc import crc16_ccitt
from pbd.devices.protocol import (
    CRC,
    DELIMITER,
    HEADER,
    PROTOCOL_VERSION,
    Ack,
    FrameDecoder,
    Message,
    MsgType,
    ProtocolError,
    Status,
)
from pbd.devices.sim.server import ServedFirmware


class PbdFirmware(ServedFirmware):
    """Base of a simulated device speaking the pbd protocol."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(clock)
        self.decoder = FrameDecoder()
        self.commands = 0
        self.lock = threading.RLock()
        self._corrupt = 0
        self._truncate = 0

    # --- fault injection -------------------------------------------------------------------

    def corrupt_next(self, frames: int = 1) -> None:
        """Flip one payload bit in each of the next ``frames`` stream frames (CRC error)."""
        with self.lock:
            self._corrupt += frames

    def truncate_next(self, frames: int = 1) -> None:
        """Cut each of the next ``frames`` stream frames in half (truncated frame)."""
        with self.lock:
            self._truncate += frames

    # --- firmware --------------------------------------------------------------------------

    def device_time_us(self, at: float | None = None) -> int:
        """The device's microsecond clock (the simulator's clock, in µs)."""
        return round((self.clock() if at is None else at) * 1e6)

    def on_bytes(self, data: bytes, now: float) -> None:
        """Decode and handle host commands."""
        with self.lock:
            for msg in self.decoder.feed(data):
                self.commands += 1
                handler = getattr(self, f"handle_{_name(msg.type)}", None)
                if handler is None:
                    self.ack(msg, Status.UNKNOWN_COMMAND)
                    continue
                try:
                    handler(msg, now)
                except ProtocolError:
                    self.ack(msg, Status.BAD_LENGTH)

    # --- sending ---------------------------------------------------------------------------

    def ack(self, msg: Message, status: Status = Status.OK) -> None:
        """Acknowledge ``msg`` with its sequence number and the device time."""
        self.send(MsgType.ACK, msg.seq, Ack.encode_body(msg.type, status))

    def send(
        self,
        msg_type: int,
        seq: int,
        body: bytes,
        *,
        at: float | None = None,
        droppable: bool = False,
    ) -> bool:
        """Frame and queue one message; False if the transmit buffer dropped it."""
        payload = (
            HEADER.pack(PROTOCOL_VERSION, msg_type, seq & 0xFFFFFFFF, self.device_time_us(at))
            + body
        )
        payload += CRC.pack(crc16_ccitt(payload))
        if droppable and self._corrupt:
            self._corrupt -= 1
            index = HEADER.size + len(body) // 2
            payload = payload[:index] + bytes([payload[index] ^ 0x10]) + payload[index + 1 :]
        frame = DELIMITER + cobs.encode(payload) + DELIMITER
        if droppable and self._truncate:
            self._truncate -= 1
            frame = frame[: len(frame) // 2] + DELIMITER
        return self.emit(frame, droppable)


def _name(msg_type: int) -> str:
    try:
        return MsgType(msg_type).name.lower()
    except ValueError:
        return "unknown"
