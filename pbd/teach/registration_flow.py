"""Registering the controller to the table: touch three marks, one button press each.

The controller's position (in its own frame) at each press is a point; at the
third, :func:`pbd.teach.registration.register` fits the input frame to the
table's marks, the teleoperator switches to it (re-latching the clutch, so the
arm does not jump) and ``on_registered`` gets the result.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd.cell.interfaces import Table
from pbd.teach.demo import EventLog, TeachError
from pbd.teach.registration import Registration, RegistrationError, register, table_marks
from pbd.teach.sources import TeleopSample
from pbd.teach.teleop import Teleoperator

MARK_NAMES = ("origin (front-left corner)", "x axis (front-right)", "xy plane (back-left)")


class RegistrationFlow:
    """The points touched so far and what registering does."""

    def __init__(
        self,
        table: Table,
        teleop: Teleoperator,
        events: EventLog,
        on_registered: Callable[[Registration], None],
    ) -> None:
        self.table = table
        self.teleop = teleop
        self.events = events
        self.on_registered = on_registered
        self.points: list[np.ndarray] = []

    def marks(self) -> tuple[np.ndarray, ...]:
        """World positions of the marks to touch: the table's front-left, front-right,
        back-left."""
        return table_marks(self.table)

    def take(self, sample: TeleopSample | None) -> Registration | None:
        """Take the controller's position as the next mark; register at three."""
        if sample is None:
            raise TeachError("no controller pose yet")
        self.points.append(sample.pose[:3, 3].copy())
        n = len(self.points)
        self.events.emit("register", f"point {n}/3 taken: {MARK_NAMES[n - 1]}")
        if n < 3:
            return None
        points, self.points = self.points, []
        try:
            reg = register(points, self.marks())
        except RegistrationError as exc:
            raise TeachError(f"registration failed: {exc}; touch the three marks again") from None
        self.teleop.world_T_input = reg.world_T_input
        self.teleop.clutch.release()  # re-latch in the new frame: no jump
        self.events.emit(
            "registered",
            f"controller registered to the table: residual {reg.residual_rms * 1000:.1f} mm RMS, "
            f"{reg.residual_max * 1000:.1f} mm max",
        )
        self.on_registered(reg)
        return reg
