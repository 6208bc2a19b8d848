"""The demonstration grasp: close on an object, watch the squeeze settle, read the
pressure range, release.

A small state machine stepped once per session tick (:meth:`GripWatcher.watch`):

- **closing**: the fingers move in (:meth:`GripWatcher.close`); contact makes a
  grip (the object is attached to the TCP in the scene memory and a grasp action
  is demonstrated), stopping without contact is a miss;
- **squeezing**: the gripper's force rises until it stops rising (settled);
- **reading**: the tactile pressures of ``pressure_window`` seconds give the
  taught pressure range (:class:`~pbd.teach.keyframes.PressureStats`);
- **holding**, until :meth:`GripWatcher.open` releases (a place action).

The grasp force is chosen in one place, :meth:`GripWatcher.force_for`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Cell
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate
from pbd.teach.demo import DemoAction, EventLog, TeachError, TeachOptions
from pbd.teach.keyframes import PressureStats
from pbd.teach.scene_view import TeachScene

DEFAULT_FORCE_N = 10.0
"""The grasp force for an object with no taught grasp and no ``--force``, N."""


@dataclass
class Grip:
    """The demonstration grasp in progress."""

    instance_id: str
    tcp_T_object: Matrix
    force: float
    settled_at: float | None = None
    last_force: float = -1.0
    pressures: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class Closing:
    """Fingers closing on an object, not yet in contact."""

    instance_id: str
    world_T_object: Matrix
    force: float


class GripWatcher:
    """The gripper side of a demonstration: close, grip, pressure range, release."""

    def __init__(
        self,
        cell: Cell,
        scene: TeachScene,
        objects: dict[str, ObjectType],
        options: TeachOptions,
        events: EventLog,
        actions: list[DemoAction],
    ) -> None:
        self.cell = cell
        self.scene = scene
        self.objects = objects
        self.options = options
        self.events = events
        self.actions = actions
        self.closing: Closing | None = None
        self.grip: Grip | None = None
        self.last_grip: tuple[str, Matrix] | None = None
        """(instance, tcp_T_object) of the grip last released (post-place is taught with it)."""
        self.pressure: PressureStats | None = None
        self.release_width: float | None = None
        self.last_pressure: tuple[float, float] | None = None
        """(cell time, Pa) of the latest tactile reading taken."""

    def force_for(self, type_name: str) -> float:
        """The force the demonstration grasp closes with, N: the operator's, else the
        object's taught force, else :data:`DEFAULT_FORCE_N`."""
        if self.options.force is not None:
            return self.options.force
        grasp = self.objects[type_name].grasp
        return grasp.gripper.force if grasp is not None else DEFAULT_FORCE_N

    def close(self, pose_of: Callable[[ObjectEstimate], Matrix]) -> None:
        """Close on the object nearest the fingers: the demonstration grasp.

        ``pose_of``: where the object is believed to be (the pose its keyframes are
        taught against), for the grip's ``tcp_T_object`` at contact.
        """
        if self.grip is not None:
            raise TeachError(f"already holding {self.grip.instance_id}")
        est = self.scene.object_in_view()
        if est is None:
            raise TeachError("no object known near the gripper: perceive first")
        otype = self.objects[est.object_type]
        force = self.force_for(est.object_type)
        if otype.fragility is not None:
            self._watch_pressure(otype.fragility.max_contact_pressure)
        self.cell.gripper.grasp(0.0, self.options.closing_speed, force)
        self.closing = Closing(est.instance_id, pose_of(est), force)
        self.events.emit("close", f"closing on {est.instance_id} with {force:g} N")

    def open(self, width: float, grasp_width: float | None) -> None:
        """Open to ``width``: releases what is held (``grasp_width``: the grasp
        keyframe's opening; a different width is taught as the release width)."""
        self.cell.gripper.move(width, self.cell.gripper.limits.max_speed)
        self.closing = None
        grip = self.grip
        if grip is None:
            self.events.emit("open", f"gripper opening to {width * 1000:.0f} mm")
            return
        world_T_obj = self.cell.arm.tcp_pose() @ grip.tcp_T_object
        self.scene.memory.detach(grip.instance_id, world_T_obj, self.cell.clock.now())
        self.last_grip = (grip.instance_id, grip.tcp_T_object)
        target = self.scene.target_under(grip.instance_id)
        on = target.instance_id if target is not None else ""
        self.actions.append(DemoAction("place", grip.instance_id, on))
        self.release_width = None if grasp_width is None or width == grasp_width else width
        self.grip = None
        self._watch_pressure(None)
        self.events.emit("open", f"released {grip.instance_id}" + (f" on {on}" if on else ""))

    def held_object_pose(self) -> tuple[str, Matrix] | None:
        """The object in the gripper, as if still held after an open (post-place)."""
        held = (self.grip.instance_id, self.grip.tcp_T_object) if self.grip else self.last_grip
        if held is None:
            return None
        return held[0], self.cell.arm.tcp_pose() @ held[1]

    def read_tactile(self, now: float) -> None:
        """Take a tactile reading while a squeeze is watched (the sensor streams then)."""
        tactile = self.cell.tactile
        if (self.closing or self.grip) and tactile is not None and tactile.limit is not None:
            self.last_pressure = (now, tactile.pressure())

    def watch(self, now: float) -> None:
        """Contact -> a grip; once the squeeze settles, read the pressure window."""
        if self.closing is not None and self.grip is None:
            self._watch_closing()
            return
        grip = self.grip
        if grip is None or (self.pressure is not None and grip.settled_at is not None):
            return
        if grip.settled_at is None:
            force = self.cell.gripper.status().force_n
            if force == grip.last_force:  # the squeeze stopped rising
                grip.settled_at = now
            grip.last_force = force
            return
        if self.last_pressure is None or self.last_pressure[0] != now:
            return
        grip.pressures.append(self.last_pressure[1])
        if now - grip.settled_at >= self.options.pressure_window:
            self._read_range(grip)

    def _watch_closing(self) -> None:
        status = self.cell.gripper.status()
        closing = self.closing
        assert closing is not None
        if status.object_detected:
            tcp_T_object = geometry.invert(self.cell.arm.tcp_pose()) @ closing.world_T_object
            self.grip = Grip(closing.instance_id, tcp_T_object, closing.force)
            self.scene.memory.attach(closing.instance_id, tcp_T_object)
            self.closing = None
            self.actions.append(DemoAction("grasp", closing.instance_id))
            self.events.emit("contact", f"fingers closed on {closing.instance_id}")
        elif not status.moving:
            self.closing = None
            self._watch_pressure(None)
            self.events.emit("refused", f"close: the fingers missed {closing.instance_id}")

    def _read_range(self, grip: Grip) -> None:
        p = np.array(grip.pressures)
        self.pressure = PressureStats(len(p), float(p.min()), float(p.max()), float(p.mean()))
        # The squeeze is settled: stop watching at the sensor's rate (the
        # force no longer rises; re-armed by the next close).
        self._watch_pressure(None)
        self.events.emit(
            "pressure",
            f"holding at {self.pressure.mean / 1000:.1f} kPa "
            f"({self.pressure.min / 1000:.1f}-{self.pressure.max / 1000:.1f} kPa, "
            f"{len(p)} readings)",
        )

    def _watch_pressure(self, max_pa: float | None) -> None:
        if self.cell.tactile is not None:
            self.cell.tactile.watch(max_pa)
