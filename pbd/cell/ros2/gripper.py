"""A gripper on two ros2_control forward controllers, as the cell's Gripper.

The finger joints take positions from one forward controller and their
effort limit (the squeeze force) from another, as a position-controlled
gripper with a max-effort command interface offers. A forward position
controller jumps to each commanded position; pbd ramps the command at the
requested speed instead, one step per joint state, so the fingers travel at
the speed a step asked for. The finger joints' measured positions give the
width, their efforts the grip: fingers stopped short of a closing command,
pressing with at least ``contact_effort``, hold something.
"""

from __future__ import annotations

import threading

import numpy as np

from pbd.cell.interfaces import GripperLimits, GripperStatus
from pbd.cell.ros2.link import JointSample

MOVING_SPEED = 1e-4
"""Finger speed (m/s) above which the fingers count as travelling."""
CLOSED_ON_NOTHING = 0.5e-3
"""Fingers stopped this close (m) to a closing command's width met nothing."""


class Ros2Gripper:
    """Width commands ramped onto the finger joints; status from their joint states."""

    def __init__(self, limits: GripperLimits, contact_effort: float, first: JointSample) -> None:
        self.limits = limits
        self.contact_effort = contact_effort
        self._n = len(first.fingers_q)
        self._lock = threading.Lock()
        self._sample = first
        self._command = self._width(first)
        self._target = self._command
        self._speed = limits.max_speed
        self._closing = False
        self._effort = 0.0
        self._effort_sent: float | None = None
        self.fault: str | None = None

    @staticmethod
    def _width(sample: JointSample) -> float:
        return float(np.sum(sample.fingers_q))

    # -- the driver interface -------------------------------------------------------
    def _go(self, width_m: float, speed_mps: float, force_n: float | None) -> None:
        lim = self.limits
        with self._lock:
            measured = self._width(self._sample)
            self._target = float(np.clip(width_m, 0.0, lim.max_width))
            self._speed = float(np.clip(speed_mps, 1e-3, lim.max_speed))
            # start the ramp where the fingers are, not where an old command left it
            opening = self._target > self._command
            self._command = (
                max(self._command, measured) if opening else min(self._command, measured)
            )
            self._closing = force_n is not None
            self._effort = 0.0 if force_n is None else float(np.clip(force_n, 0.0, lim.max_force))

    def move(self, width_m: float, speed_mps: float) -> None:
        """Open or close to a width without squeezing (releases what it holds)."""
        self._go(width_m, speed_mps, None)

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        """Close toward ``width_m`` (0: until contact) and squeeze with ``force_n``."""
        self._go(width_m, speed_mps, force_n)

    def stop(self) -> None:
        with self._lock:
            self._target = self._command = self._width(self._sample)

    def status(self) -> GripperStatus:
        with self._lock:
            s, command, target, closing = self._sample, self._command, self._target, self._closing
        width = self._width(s)
        effort = float(np.max(np.abs(s.fingers_effort))) if self._n else 0.0
        travelling = bool(np.any(np.abs(s.fingers_dq) > MOVING_SPEED))
        held = (
            closing
            and not travelling
            and effort >= self.contact_effort
            and width > target + CLOSED_ON_NOTHING
        )
        moving = not held and (travelling or abs(command - target) > 1e-9)
        return GripperStatus(width, moving, held, effort if held else 0.0, fault=self.fault)

    # -- one control period (the link's thread) -----------------------------------------
    def step(self, sample: JointSample, dt: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Finger positions for this period (the command one ramp step nearer its
        target), and their effort limit when it changed."""
        with self._lock:
            self._sample = sample
            step = self._speed * dt
            self._command += float(np.clip(self._target - self._command, -step, step))
            effort = None
            if self._effort != self._effort_sent:
                self._effort_sent = self._effort
                effort = np.full(self._n, self._effort)
            return np.full(self._n, self._command / self._n), effort
