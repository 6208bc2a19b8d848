"""Serial ports on this machine, with the USB identity that tells devices apart."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from serial.tools import list_ports


@dataclass(frozen=True)
class PortInfo:
    """One serial port; USB fields are None for non-USB ports."""

    device: str
    description: str
    serial_number: str | None
    manufacturer: str | None
    vid: int | None
    pid: int | None
    location: str | None

    def as_dict(self) -> dict:
        """JSON-ready form (vid/pid as 4-digit hex strings)."""
        d = asdict(self)
        d["vid"] = None if self.vid is None else f"{self.vid:04x}"
        d["pid"] = None if self.pid is None else f"{self.pid:04x}"
        return d


def list_serial_ports() -> list[PortInfo]:
    """Every serial port pyserial finds, sorted by device path."""
    ports = [
        PortInfo(p.device, p.description, p.serial_number, p.manufacturer, p.vid, p.pid, p.location)
        for p in list_ports.comports()
    ]
    return sorted(ports, key=lambda p: p.device)
