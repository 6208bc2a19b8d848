"""The simulated parallel gripper: width, speed and force, contact with the world.

It implements the cell's :class:`~pbd.cell.interfaces.Gripper`: the real
gripper drivers' interface (``move``, ``grasp``, ``status``, ``stop``) with its
declared limits. Fingers close until they reach the commanded width or meet
an object between them; on contact the squeezing force ramps up to the
commanded force at ``force_rate`` (a real gripper's force controller does not
step), which is what lets a tactile check stop it before a fragile part is
over-squeezed.
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import GripperLimits, GripperStatus, Release
from pbd.cell.sim.world import SimObject, SimWorld
from pbd.geometry import Matrix


def width_across_fingers(obj: SimObject, world_T_tcp: Matrix) -> float:
    """Extent of the object's box along the TCP's y axis (the closing axis)."""
    axis = (geometry.invert(obj.pose) @ world_T_tcp)[:3, 1]
    half = np.array(obj.size) / 2.0
    return float(2.0 * np.abs(axis) @ half)


class SimGripper:
    """A parallel gripper whose fingers meet the objects of a :class:`SimWorld`."""

    def __init__(
        self,
        world: SimWorld,
        limits: GripperLimits,
        *,
        force_rate: float = 100.0,
        force_scale: float = 1.0,
        speed_scale: float = 1.0,
    ) -> None:
        """``force_scale``, ``speed_scale``: what the fingers really do per unit commanded
        (a gripper off its calibration; 1 in a nominal simulation)."""
        self.world = world
        self.limits = limits
        self.force_rate = force_rate
        self.force_scale = force_scale
        self.speed_scale = speed_scale
        self.width = limits.max_width
        self._target = limits.max_width
        self._speed = limits.max_speed
        self._force_goal = 0.0
        self.force = 0.0
        self.contact: str | None = None
        self._contact_width = 0.0
        """Width across the fingers of the held object: constant while it rides on the TCP."""

    # -- the driver interface -----------------------------------------------------
    def move(self, width_m: float, speed_mps: float | None = None) -> None:
        """Open or close to a width without squeezing (releases what it holds)."""
        lim = self.limits
        self._target = min(max(float(width_m), 0.0), lim.max_width)
        self._speed = min(speed_mps or lim.max_speed, lim.max_speed) * self.speed_scale
        self._force_goal = 0.0

    def grasp(self, width_m: float, speed_mps: float, force_n: float) -> None:
        """Close towards ``width_m``; squeeze with ``force_n`` on contact."""
        self.move(width_m, speed_mps)
        self._force_goal = min(force_n, self.limits.max_force) * self.force_scale

    def stop(self) -> None:
        self._target = self.width
        self._force_goal = self.force

    def status(self) -> GripperStatus:
        moving = abs(self.width - self._target) > 1e-6 and not (
            self.contact is not None and self._target < self.width
        )
        return GripperStatus(self.width, moving, self.contact is not None, self.force)

    # -- simulation ---------------------------------------------------------------
    def moving(self) -> bool:
        """Whether the fingers are travelling or the squeezing force is changing."""
        return self.squeezing() or (self.contact is None and abs(self.width - self._target) > 1e-6)

    def squeezing(self) -> bool:
        """Whether the fingers are in contact and the force is still rising."""
        return self.contact is not None and self.force < self._force_goal

    def squeeze_force(self) -> float:
        """Force on the finger pads, N (what the tactile sensor feels)."""
        return self.force if self.contact else 0.0

    def step(self, dt: float, world_T_tcp: Matrix) -> Release | None:
        """Advance the fingers by ``dt``; return what was released, if anything."""
        released = None
        if self.contact is not None:
            obj = self.world.objects[self.contact]
            held = obj.held
            grip_width = self._contact_width if held else width_across_fingers(obj, world_T_tcp)
            if self._target > grip_width + 5e-4:
                released = self.world.release(self.contact)
                self.contact, self.force = None, 0.0
            else:
                step = self.force_rate * dt
                self.force += min(max(self._force_goal - self.force, -step), step)
                return None
        delta = self._target - self.width
        if delta == 0.0:
            return released
        step = self._speed * dt
        self.width += min(max(delta, -step), step)
        if delta < 0.0 and self._force_goal > 0.0:
            obj = self._object_between_fingers(world_T_tcp)
            if obj is not None:
                grip_width = width_across_fingers(obj, world_T_tcp)
                if self.width <= grip_width:
                    self.width = self._contact_width = grip_width
                    self.contact = obj.instance_id
                    self.world.attach(obj.instance_id, world_T_tcp)
        return released

    def _object_between_fingers(self, world_T_tcp: Matrix) -> SimObject | None:
        tcp = world_T_tcp[:3, 3]
        for obj in self.world.objects.values():
            if not obj.held and obj.contains(tcp, margin=0.002):
                return obj
        return None
