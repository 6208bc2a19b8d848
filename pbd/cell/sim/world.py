"""The simulated world: rigid boxes on a table, carried by the gripper or at rest.

No dynamics engine: an object is either held (rigidly attached to the TCP),
or resting on a support (the table or another object's top face). A released
object drops straight down onto the highest support under its centre; a drop
of more than ``FALL_HEIGHT`` or a tilted release counts as a fall, and an
object with nothing under it falls off the table. An object let go up to
``PRESS_DEPTH`` below a support's top was pressed onto it (it cannot pass through
a solid): it rests on that support. That is enough to judge a
placement, and it is exact, so sim runs are repeatable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Release, Table, TagFaceSpec, TrueObject
from pbd.geometry import Matrix

FALL_HEIGHT = 0.01
"""A release higher than this above the support counts as a fall, m."""
PRESS_DEPTH = 0.005
"""How far below a support's top a held object can be brought and still rest on it, m.

Solids do not pass through each other: an object carried onto a support before its
commanded height is pressed against it, slipping up in the fingers (a parallel grip
holds by friction) or the arm yielding. Measured: the wafer task's tray placed 1.1 mm
below the plate's top (the base's calibration error at ``shop-floor``) fell through the
plate to the table with a 1 mm allowance, a 10 mm "placement error" no real cell shows.
Deeper than this it is a collision, not a placement (the object rests on what is
under it instead)."""
TILT_LIMIT = np.radians(5.0)
"""A release tilted more than this from upright topples, rad."""
FLOOR_Z = -0.75
"""Where objects that leave the table end up (world z, m)."""


@dataclass
class SimObject:
    """One object instance in the simulated world."""

    instance_id: str
    object_type: str
    size: tuple[float, float, float]
    pose: Matrix
    tags: list[TagFaceSpec] = field(default_factory=list)
    tcp_T_object: Matrix | None = None
    resting_on: str | None = "table"
    fell: bool = False

    @property
    def held(self) -> bool:
        return self.tcp_T_object is not None

    def top_z(self) -> float:
        return float(self.pose[2, 3] + self.size[2])

    def contains_xy(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether a world point lies over this object's footprint."""
        local = geometry.invert(self.pose) @ np.array([point[0], point[1], self.pose[2, 3], 1.0])
        return (
            abs(local[0]) <= self.size[0] / 2 + margin
            and abs(local[1]) <= self.size[1] / 2 + margin
        )

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether a world point lies inside this object's box (grown by ``margin``)."""
        local = geometry.invert(self.pose) @ np.append(point, 1.0)
        return (
            abs(local[0]) <= self.size[0] / 2 + margin
            and abs(local[1]) <= self.size[1] / 2 + margin
            and -margin <= local[2] <= self.size[2] + margin
        )


class SimWorld:
    """The objects of the simulated cell and the rules that move them."""

    def __init__(self, table: Table, objects: list[SimObject]) -> None:
        self.table = table
        self.objects = {o.instance_id: o for o in objects}

    def held(self) -> SimObject | None:
        return next((o for o in self.objects.values() if o.held), None)

    def carry(self, world_T_tcp: Matrix) -> None:
        """Move held objects with the TCP."""
        for obj in self.objects.values():
            if obj.tcp_T_object is not None:
                obj.pose = world_T_tcp @ obj.tcp_T_object

    def attach(self, instance_id: str, world_T_tcp: Matrix) -> None:
        obj = self.objects[instance_id]
        obj.tcp_T_object = geometry.invert(world_T_tcp) @ obj.pose
        obj.resting_on = None

    def supports_under(self, obj: SimObject) -> tuple[float, str | None]:
        """Height and name of the highest support under ``obj``'s centre."""
        centre = obj.pose[:3, 3]
        best_z, best = (0.0, "table") if self.table.contains_xy(centre) else (FLOOR_Z, None)
        bottom = obj.pose[2, 3]
        for other in self.objects.values():
            if other is obj or other.held:
                continue
            top = other.top_z()
            if top <= bottom + PRESS_DEPTH and top > best_z and other.contains_xy(centre):
                best_z, best = top, other.instance_id
        return best_z, best

    def release(self, instance_id: str) -> Release:
        """Let go of an object: it drops onto its support, or falls."""
        obj = self.objects[instance_id]
        obj.tcp_T_object = None
        support_z, support = self.supports_under(obj)
        drop = float(obj.pose[2, 3] - support_z)
        z_axis = obj.pose[:3, 2]
        tilt = float(np.arccos(np.clip(z_axis[2], -1.0, 1.0)))
        yaw = float(np.arctan2(obj.pose[1, 0], obj.pose[0, 0]))
        rest = geometry.transform(
            geometry.axis_angle((0, 0, 1), yaw), (obj.pose[0, 3], obj.pose[1, 3], support_z)
        )
        fell = support is None or drop > FALL_HEIGHT or tilt > TILT_LIMIT
        obj.pose, obj.resting_on, obj.fell = rest, support, fell
        return Release(instance_id, rest.copy(), support, drop, fell)

    def truth(self, obj: SimObject) -> TrueObject:
        """What the simulator knows of one object (a copy: callers cannot move it)."""
        return TrueObject(
            obj.instance_id, obj.object_type, obj.size, obj.pose.copy(), obj.held, tuple(obj.tags)
        )

    def covered(self, obj: SimObject) -> bool:
        """Whether something rests on ``obj`` (its top tags are hidden)."""
        return any(o.resting_on == obj.instance_id for o in self.objects.values())
