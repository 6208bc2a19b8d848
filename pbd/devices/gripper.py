"""The one gripper interface every gripper implements.

The engine's Grasp and Place primitives talk to a :class:`Gripper`, whether
it is a Robotiq 2F over Modbus RTU (:mod:`pbd.devices.robotiq`) or the
simulated cell's gripper. Commands do not block: they return once the
gripper accepted them, and the caller polls :meth:`Gripper.status` (a
behaviour tree ticks), or calls :func:`wait_motion`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from pbd.devices.errors import DeviceTimeout


@dataclass(frozen=True)
class GripperStatus:
    """What a gripper reports (SI units; ``fault`` is None when healthy)."""

    width_m: float
    moving: bool
    object_detected: bool
    force_n: float
    fault: str | None = None
    activated: bool = True


@runtime_checkable
class Gripper(Protocol):
    """Parallel gripper commands in SI units."""

    def move(self, width_m: float, speed_mps: float) -> None:
        """Go to an opening width (no object expected)."""

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        """Close toward ``width_m`` and hold an object with at most ``force_n``."""

    def status(self) -> GripperStatus:
        """The current state."""

    def stop(self) -> None:
        """Stop any motion where it is."""


def wait_motion(
    gripper: Gripper,
    timeout_s: float = 5.0,
    poll_s: float = 0.01,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> GripperStatus:
    """Poll until the gripper stops moving; raises :class:`DeviceTimeout` otherwise."""
    deadline = clock() + timeout_s
    while True:
        status = gripper.status()
        if not status.moving:
            return status
        if clock() > deadline:
            raise DeviceTimeout(f"gripper still moving after {timeout_s} s")
        sleep(poll_s)
