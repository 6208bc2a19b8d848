"""Firmware emulator of a Robotiq 2F gripper: a Modbus RTU slave with finger physics.

Registers behave as Robotiq documents them. The fingers move at the
requested speed; an object between them (width, stiffness) is squeezed as
a spring until the reaction reaches the requested force, where the fingers
stop and gOBJ reports contact — so the gripper's own force limit is never
exceeded. ``contact_force_n()`` is what the simulated tactile sensor feels.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pbd.devices.modbus import (
    READ_HOLDING,
    READ_INPUT,
    WRITE_MULTIPLE,
    crc_ok,
    request_length,
    with_crc,
)
from pbd.devices.robotiq import (
    INPUT_REGISTERS,
    OBJ_AT_POSITION,
    OBJ_CONTACT_CLOSING,
    OBJ_CONTACT_OPENING,
    OBJ_MOVING,
    OUTPUT_REGISTERS,
    R_ACT,
    R_GTO,
    ROBOTIQ_2F85,
    STA_ACTIVATED,
    STA_ACTIVATING,
    STA_RESET,
    RobotiqModel,
)
from pbd.devices.sim.server import ServedFirmware


@dataclass
class SimObject:
    """An object between the fingers: its width and how hard it pushes back."""

    width_m: float
    stiffness_n_per_m: float = 20000.0
    max_force_n: float | None = None
    peak_force_n: float = 0.0

    @property
    def crushed(self) -> bool:
        """Whether it was ever squeezed past its ``max_force_n``."""
        return self.max_force_n is not None and self.peak_force_n > self.max_force_n


class RobotiqSimulator(ServedFirmware):
    """A simulated Robotiq 2F-85/2F-140 on a pty or TCP (Modbus RTU slave)."""

    def __init__(
        self,
        model: RobotiqModel = ROBOTIQ_2F85,
        *,
        slave_id: int = 9,
        activation_s: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(clock)
        self.model = model
        self.slave_id = slave_id
        self.object: SimObject | None = None
        self.requests = 0
        self.crc_errors = 0
        self._activation_s = activation_s
        self._lock = threading.RLock()
        self._buf = bytearray()
        self._last_rx = 0.0
        self._out = [0] * 6
        self._gsta = STA_RESET
        self._activated_at = 0.0
        self._gobj = OBJ_AT_POSITION
        self._fault = 0
        self._width = model.stroke_m
        self._force = 0.0
        self._t = clock()

    def report(self) -> dict:
        """Counters of the emulated firmware."""
        with self._lock:
            return {
                "kind": "gripper",
                "model": self.model.name,
                "requests": self.requests,
                "crc_errors": self.crc_errors,
            }

    # --- the world -------------------------------------------------------------------------

    def set_object(self, obj: SimObject | None) -> None:
        """Put an object between the fingers (None removes it)."""
        with self._lock:
            self._update(self.clock())
            self.object = obj

    def contact_force_n(self) -> float:
        """Force on the object now (N), 0 without contact."""
        with self._lock:
            self._update(self.clock())
            return self._force

    @property
    def width_m(self) -> float:
        """Finger opening now."""
        with self._lock:
            self._update(self.clock())
            return self._width

    # --- physics ---------------------------------------------------------------------------

    def _update(self, now: float) -> None:
        dt = max(0.0, now - self._t)
        self._t = now
        if self._gsta == STA_ACTIVATING and now - self._activated_at >= self._activation_s:
            self._gsta = STA_ACTIVATED
        if self._gsta != STA_ACTIVATED or not self._out[0] & R_GTO:
            self._squeeze()
            return
        m = self.model
        target = m.count_to_width(self._out[3])
        speed = m.count_to_speed(self._out[4])
        limit = m.count_to_force(self._out[5])
        step = speed * dt
        if (
            self._gobj in (OBJ_CONTACT_CLOSING, OBJ_CONTACT_OPENING, OBJ_AT_POSITION)
            and abs(self._width - target) < 1e-9
        ):
            self._squeeze()
            return
        if target < self._width:
            new = max(target, self._width - step)
            obj = self.object
            if obj is not None and new < obj.width_m:
                stop_at = obj.width_m - limit / obj.stiffness_n_per_m
                if new <= stop_at:
                    self._width = max(stop_at, new)
                    self._gobj = OBJ_CONTACT_CLOSING
                    self._squeeze()
                    return
            self._width = new
        else:
            self._width = min(target, self._width + step)
        self._gobj = OBJ_AT_POSITION if abs(self._width - target) < 1e-9 else OBJ_MOVING
        self._squeeze()

    def _squeeze(self) -> None:
        obj = self.object
        if obj is None or self._width >= obj.width_m:
            self._force = 0.0
            return
        self._force = (obj.width_m - self._width) * obj.stiffness_n_per_m
        if self._gsta == STA_ACTIVATED and self._out[0] & R_GTO:
            # the motor's current limit holds the force at the request (no overshoot)
            self._force = min(self._force, self.model.count_to_force(self._out[5]))
        obj.peak_force_n = max(obj.peak_force_n, self._force)

    # --- registers -------------------------------------------------------------------------

    def input_bytes(self) -> list[int]:
        """The six input bytes now."""
        with self._lock:
            self._update(self.clock())
            gact = self._out[0] & R_ACT
            status = gact | (self._out[0] & R_GTO) | (self._gsta << 4) | (self._gobj << 6)
            current = round(self._force / self.model.newtons_per_amp * 100)
            return [
                status,
                0,
                self._fault,
                self._out[3],
                self.model.width_to_count(self._width),
                min(current, 255),
            ]

    def _write_output(self, first: int, values: list[int]) -> None:
        now = self.clock()
        self._update(now)
        data = list(self._out)
        for i, v in enumerate(values):
            data[2 * (first + i)] = v >> 8
            data[2 * (first + i) + 1] = v & 0xFF
        act_before = self._out[0] & R_ACT
        self._out = data
        if not data[0] & R_ACT:
            self._gsta = STA_RESET
            self._fault = 0
        elif not act_before:
            self._gsta = STA_ACTIVATING
            self._activated_at = now
            self._fault = 0
        if data[0] & R_GTO:
            if not data[0] & R_ACT:
                self._fault = 0x07
            elif self._gsta != STA_ACTIVATED:
                self._fault = 0x05
            else:
                self._fault = 0
                target = self.model.count_to_width(data[3])
                if abs(self._width - target) > 1e-9:
                    self._gobj = OBJ_MOVING

    # --- Modbus RTU slave ------------------------------------------------------------------

    def on_bytes(self, data: bytes, now: float) -> None:
        """Split the stream into requests (resynchronising past bad bytes) and answer."""
        with self._lock:
            if self._buf and now - self._last_rx > 0.005:
                self._buf.clear()
            self._last_rx = now
            self._buf += data
            while True:
                n = request_length(self._buf)
                if n is None or len(self._buf) < max(n, 1):
                    return
                frame = bytes(self._buf[:n]) if n else b""
                if not n or not crc_ok(frame):
                    self.crc_errors += bool(n)
                    del self._buf[0]
                    continue
                del self._buf[:n]
                if frame[0] == self.slave_id:
                    self.requests += 1
                    self.emit(self._answer(frame))

    def _answer(self, frame: bytes) -> bytes:
        fc = frame[1]
        if fc in (READ_HOLDING, READ_INPUT):
            address, count = struct.unpack(">HH", frame[2:6])
            regs = self._read(address, count, fc)
            if regs is None:
                return self._exception(fc, 2)
            body = bytes([2 * count]) + struct.pack(f">{count}H", *regs)
            return with_crc(bytes([self.slave_id, fc]) + body)
        if fc == WRITE_MULTIPLE:
            address, count, nbytes = struct.unpack(">HHB", frame[2:7])
            if nbytes != 2 * count or not 1 <= count <= 3:
                return self._exception(fc, 3)
            if address < OUTPUT_REGISTERS or address + count > OUTPUT_REGISTERS + 3:
                return self._exception(fc, 2)
            values = list(struct.unpack(f">{count}H", frame[7 : 7 + nbytes]))
            self._write_output(address - OUTPUT_REGISTERS, values)
            return with_crc(frame[:6])
        return self._exception(fc, 1)

    def _read(self, address: int, count: int, fc: int) -> list[int] | None:
        if address >= INPUT_REGISTERS and address + count <= INPUT_REGISTERS + 3:
            data, first = self.input_bytes(), address - INPUT_REGISTERS
        elif (
            fc == READ_HOLDING
            and address >= OUTPUT_REGISTERS
            and address + count <= OUTPUT_REGISTERS + 3
        ):
            data, first = self._out, address - OUTPUT_REGISTERS
        else:
            return None
        return [(data[2 * i] << 8) | data[2 * i + 1] for i in range(first, first + count)]

    def _exception(self, fc: int, code: int) -> bytes:
        return with_crc(bytes([self.slave_id, fc | 0x80, code]))
