"""Keyframe capture: the measured TCP pose, taken against the object it is taught for.

Grasp keyframes (pre-grasp, grasp, post-grasp) are ``object_T_tcp`` against the
object nearest the TCP, latched at the pre-grasp; place keyframes are
``target_T_object`` of the held object against the target under it, latched at
the pre-place. The poses taught against are the averaged recent observations
(:meth:`pbd.teach.scene_view.TeachScene.latched_pose`).
"""

from __future__ import annotations

from pbd import geometry
from pbd.cell.interfaces import Cell
from pbd.geometry import Matrix
from pbd.teach import buttons as B
from pbd.teach.demo import EventLog, TeachError
from pbd.teach.grasp_force import pressure_problem
from pbd.teach.grip import GripWatcher
from pbd.teach.keyframes import Keyframe
from pbd.teach.scene_view import TeachScene


class KeyframeCapture:
    """The keyframes captured so far and the object and target they are taught against."""

    def __init__(self, cell: Cell, scene: TeachScene, grips: GripWatcher, events: EventLog):
        self.cell = cell
        self.scene = scene
        self.grips = grips
        self.events = events
        self.keyframes: dict[str, Keyframe] = {}
        self.grasp_object: str | None = None
        self.grasp_object_pose: Matrix | None = None
        self.place_target: str | None = None
        self.place_target_pose: Matrix | None = None

    def missing(self) -> list[str]:
        """Keyframes still to capture (the grasp ones first), in order."""
        return [k for k in B.KEYFRAMES if k not in self.keyframes]

    def next_keyframe(self) -> str | None:
        missing = self.missing()
        return missing[0] if missing else None

    def capture(self, name: str) -> Keyframe:
        """Capture keyframe ``name`` at the measured TCP pose."""
        now, tcp = self.cell.clock.now(), self.cell.arm.tcp_pose()
        width = float(self.cell.gripper.status().width_m)
        grips = self.grips
        if grips.grip is not None and grips.last_pressure is not None:
            held = grips.objects[grips.grip.instance_id.split("#")[0]]
            measured = max(grips.last_pressure[1], grips.pressure.max if grips.pressure else 0.0)
            if problem := pressure_problem(held, measured, grips.grip.force):
                raise TeachError(f"{name} not captured: {problem}")
        if name in B.GRASP_KEYFRAMES:
            kf = self._grasp_keyframe(name, now, tcp, width)
        else:
            kf = self._place_keyframe(name, now, tcp, width)
        self.keyframes[name] = kf
        p = kf.relative[:3, 3]
        self.events.emit(
            "keyframe",
            f"{name} captured against {kf.instance_id}: "
            f"({p[0] * 1000:.1f}, {p[1] * 1000:.1f}, {p[2] * 1000:.1f}) mm",
        )
        return kf

    def undo(self) -> Keyframe:
        """Forget the keyframe captured last; the object or target it latched is forgotten
        with the last keyframe taught against it. Raises TeachError when there is none."""
        if not self.keyframes:
            raise TeachError("no keyframe to undo")
        last = max(self.keyframes.values(), key=lambda k: k.stamp)
        del self.keyframes[last.name]
        if not any(k in self.keyframes for k in B.GRASP_KEYFRAMES):
            self.grasp_object = self.grasp_object_pose = None
        if not any(k in self.keyframes for k in B.PLACE_KEYFRAMES):
            self.place_target = self.place_target_pose = None
        self.events.emit("undo", f"{last.name} forgotten")
        return last

    def grasp_pose_of(self, instance_id: str) -> Matrix | None:
        """The latched pose of the object being taught, if ``instance_id`` is it."""
        return self.grasp_object_pose if instance_id == self.grasp_object else None

    def _grasp_keyframe(self, name: str, now: float, tcp: Matrix, width: float) -> Keyframe:
        if self.grasp_object is None or (self.grips.grip is None and name == "pre_grasp"):
            est = self.scene.object_in_view()
            if est is None:
                raise TeachError("no object in view to teach: perceive first")
            self.grasp_object = est.instance_id
            self.grasp_object_pose = self.scene.latched_pose(est)
            self.events.emit("object", f"teaching {est.instance_id}")
        assert self.grasp_object_pose is not None
        relative = geometry.invert(self.grasp_object_pose) @ tcp
        return Keyframe(name, relative, tcp, self.grasp_object, now, width)

    def _place_keyframe(self, name: str, now: float, tcp: Matrix, width: float) -> Keyframe:
        held = self.grips.held_object_pose()
        if held is None:
            raise TeachError(f"{name} needs the taught object in the gripper (close first)")
        instance, world_T_obj = held
        if self.place_target is None or name == "pre_place":
            target = self.scene.target_under(instance)
            if target is None:
                raise TeachError("no target under the object: perceive the target first")
            self.place_target = target.instance_id
            self.place_target_pose = self.scene.latched_pose(target)
        assert self.place_target_pose is not None
        relative = geometry.invert(self.place_target_pose) @ world_T_obj
        return Keyframe(name, relative, tcp, self.place_target, now, width)
