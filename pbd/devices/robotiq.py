"""Robotiq 2F-85 / 2F-140 adaptive grippers over Modbus RTU.

Register map as Robotiq documents it (slave 9, 115200 8N1): the robot
writes three *output* registers at 0x03E8 — action request (rACT, rGTO,
rATR, rARD), position request (0 open … 255 closed), speed, force — and
reads three *input* registers at 0x07D0 — gripper status (gACT, gGTO, gSTA,
gOBJ), fault (gFLT, kFLT), position request echo, position, motor current
(×10 mA). Byte *k* of the map is the high byte of register k/2 for even k.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from pbd.devices.errors import DeviceError, DeviceTimeout
from pbd.devices.gripper import GripperStatus
from pbd.devices.link import SerialLink, open_device
from pbd.devices.modbus import ModbusRtuClient

OUTPUT_REGISTERS = 0x03E8
INPUT_REGISTERS = 0x07D0

# action request bits
R_ACT = 0x01
R_GTO = 0x08
R_ATR = 0x10
R_ARD = 0x20

# gSTA (status bits 4-5)
STA_RESET = 0
STA_ACTIVATING = 1
STA_ACTIVATED = 3

# gOBJ (status bits 6-7)
OBJ_MOVING = 0
OBJ_CONTACT_OPENING = 1
OBJ_CONTACT_CLOSING = 2
OBJ_AT_POSITION = 3

FAULTS = {
    0x05: "action delayed: activation must be completed first",
    0x07: "the activation bit must be set before an action",
    0x08: "maximum operating temperature exceeded",
    0x09: "no communication for at least 1 s",
    0x0A: "under minimum operating voltage",
    0x0B: "automatic release in progress",
    0x0C: "internal fault",
    0x0D: "activation fault",
    0x0E: "overcurrent",
    0x0F: "automatic release completed",
}


@dataclass(frozen=True)
class RobotiqModel:
    """Ranges of one gripper model; counts 0..255 map linearly onto them.

    ``newtons_per_amp`` turns the reported motor current into a grip force
    estimate (Robotiq reports current, not force; calibrate it per unit).
    """

    name: str
    stroke_m: float
    speed_min_mps: float
    speed_max_mps: float
    force_min_n: float
    force_max_n: float
    newtons_per_amp: float

    def width_to_count(self, width_m: float) -> int:
        """Position request of an opening width (0 = fully open)."""
        frac = min(max(width_m / self.stroke_m, 0.0), 1.0)
        return round((1.0 - frac) * 255)

    def count_to_width(self, count: int) -> float:
        """Opening width of a position count."""
        return self.stroke_m * (1.0 - count / 255)

    def speed_to_count(self, speed_mps: float) -> int:
        """Speed request (clamped to the model's range)."""
        return _scale(speed_mps, self.speed_min_mps, self.speed_max_mps)

    def count_to_speed(self, count: int) -> float:
        """Finger speed of a speed count."""
        return self.speed_min_mps + (self.speed_max_mps - self.speed_min_mps) * count / 255

    def force_to_count(self, force_n: float) -> int:
        """Force request (clamped to the model's range)."""
        return _scale(force_n, self.force_min_n, self.force_max_n)

    def count_to_force(self, count: int) -> float:
        """Grip force limit of a force count."""
        return self.force_min_n + (self.force_max_n - self.force_min_n) * count / 255


def _scale(value: float, lo: float, hi: float) -> int:
    return round(min(max((value - lo) / (hi - lo), 0.0), 1.0) * 255)


ROBOTIQ_2F85 = RobotiqModel("2F-85", 0.085, 0.020, 0.150, 20.0, 235.0, 300.0)
ROBOTIQ_2F140 = RobotiqModel("2F-140", 0.140, 0.030, 0.250, 10.0, 125.0, 160.0)
MODELS = {m.name: m for m in (ROBOTIQ_2F85, ROBOTIQ_2F140)}


@dataclass(frozen=True)
class RobotiqRegisters:
    """The six input bytes, decoded."""

    activated: bool
    go_to: bool
    gsta: int
    gobj: int
    fault: int
    controller_fault: int
    position_echo: int
    position: int
    current_ma: int

    @classmethod
    def from_registers(cls, regs: list[int]) -> RobotiqRegisters:
        """Decode the three registers read at 0x07D0."""
        b = [
            regs[0] >> 8,
            regs[0] & 0xFF,
            regs[1] >> 8,
            regs[1] & 0xFF,
            regs[2] >> 8,
            regs[2] & 0xFF,
        ]
        return cls(
            bool(b[0] & 0x01),
            bool(b[0] & 0x08),
            (b[0] >> 4) & 0x3,
            (b[0] >> 6) & 0x3,
            b[2] & 0x0F,
            b[2] >> 4,
            b[3],
            b[4],
            b[5] * 10,
        )


class RobotiqGripper:
    """A Robotiq 2F gripper implementing :class:`pbd.devices.gripper.Gripper`."""

    def __init__(
        self,
        link: SerialLink,
        model: RobotiqModel = ROBOTIQ_2F85,
        *,
        slave_id: int = 9,
        move_force_n: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.model = model
        self.modbus = ModbusRtuClient(link, slave_id, clock=clock)
        self._move_force = model.force_min_n if move_force_n is None else move_force_n
        self._requested: int | None = None
        self._clock = clock
        self._sleep = sleep

    @classmethod
    def open(
        cls,
        url: str,
        model: RobotiqModel | str = ROBOTIQ_2F85,
        *,
        activate: bool = True,
        baudrate: int = 115200,
        **kwargs,
    ) -> RobotiqGripper:
        """Open ``url`` (RS-485 adapter, ``socket://`` bridge or simulator) and activate."""
        if isinstance(model, str):
            if model not in MODELS:
                raise ValueError(f"unknown Robotiq model {model!r}; known: {sorted(MODELS)}")
            model = MODELS[model]
        gripper = cls(open_device(url, baudrate=baudrate), model, **kwargs)
        if activate:
            try:
                gripper.activate()
            except DeviceError:
                gripper.close()
                raise
        return gripper

    def close(self) -> None:
        """Release the link (the gripper keeps its state)."""
        self.modbus.link.close()

    def __enter__(self) -> RobotiqGripper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def activate(self, timeout_s: float = 5.0) -> None:
        """Reset then activate (rACT 0 → 1) and wait until gSTA reports activation done."""
        self._write(0, 0, 0, 0)
        self._write(R_ACT, 0, 0, 0)
        deadline = self._clock() + timeout_s
        while True:
            regs = self.registers()
            if regs.gsta == STA_ACTIVATED:
                return
            if regs.fault in (0x0D, 0x0C):
                raise DeviceError(f"Robotiq activation failed: {FAULTS[regs.fault]}")
            if self._clock() > deadline:
                raise DeviceTimeout(f"Robotiq not activated after {timeout_s} s")
            self._sleep(0.01)

    def move(self, width_m: float, speed_mps: float) -> None:
        """Go to ``width_m`` with the (low) move force."""
        self._go(width_m, speed_mps, self._move_force)

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        """Close toward ``width_m``; the gripper stops on contact at ``force_n``."""
        self._go(width_m, speed_mps, force_n)

    def stop(self) -> None:
        """Clear rGTO: the fingers stop where they are."""
        self._write(R_ACT, self._requested or 0, 0, 0)

    def registers(self) -> RobotiqRegisters:
        """Read and decode the input registers."""
        return RobotiqRegisters.from_registers(
            self.modbus.read_holding_registers(INPUT_REGISTERS, 3)
        )

    def status(self) -> GripperStatus:
        """Width, motion, object detection, force estimate and fault."""
        r = self.registers()
        pending = self._requested is not None and r.position_echo != self._requested
        moving = r.go_to and (pending or r.gobj == OBJ_MOVING)
        fault = None
        if r.fault:
            fault = FAULTS.get(r.fault, f"fault 0x{r.fault:02x}")
        return GripperStatus(
            width_m=self.model.count_to_width(r.position),
            moving=moving,
            object_detected=r.gobj in (OBJ_CONTACT_OPENING, OBJ_CONTACT_CLOSING),
            force_n=r.current_ma * 1e-3 * self.model.newtons_per_amp,
            fault=fault,
            activated=r.gsta == STA_ACTIVATED,
        )

    def _go(self, width_m: float, speed_mps: float, force_n: float) -> None:
        if width_m < 0 or speed_mps <= 0 or force_n <= 0:
            raise ValueError("width must be ≥ 0, speed and force > 0")
        m = self.model
        position = m.width_to_count(width_m)
        self._write(R_ACT | R_GTO, position, m.speed_to_count(speed_mps), m.force_to_count(force_n))
        self._requested = position

    def _write(self, action: int, position: int, speed: int, force: int) -> None:
        self.modbus.write_registers(OUTPUT_REGISTERS, [action << 8, position, (speed << 8) | force])
