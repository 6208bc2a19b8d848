"""Assistive keys: the keyboard drives the TCP to where teaching happens, in one press.

Jogging a TCP across a cell one step at a time is most of a keyboard demonstration's
presses (111 for one object, measured). What the operator demonstrates is the grasp
and the place; the travel between them is not taught, so it can be done for them:

* ``above`` — over the object in view at its pre-grasp (the type's, else
  ``APPROACH_M`` above its top, TCP pointing down along the object's yaw); while
  holding, straight up to that height over where it was grasped (the post-grasp);
* ``target`` — while carrying, over the target the held part goes on, at its
  pre-place (the held type's place on it, else ``APPROACH_M`` above both); after
  the release, straight up to that height (the post-place);
* ``down`` — from above a part, down to grasp it: the type's grasp, else the fingers
  closing at half its height; while carrying, down onto the target: the held type's
  place on it, else resting on its top (``REST_CLEARANCE_M`` above). The operator
  adjusts by jogging before capturing; the capture is what is taught;
* ``yaw`` — turned in place about the vertical to the yaw of the object in view
  (or the target, while carrying), the nearer of the two symmetric yaws;
* ``home`` — back to the pose the session started at (the view it began with).

The goal goes to the keyboard's virtual controller through the clutch's inverse
(:meth:`~pbd.teach.teleop.Teleoperator.input_for`), so the robot moves there under the
same limits as when jogged; :meth:`Assist.watch` says ``arrived`` when it is there.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from pbd import geometry
from pbd.geometry import Matrix
from pbd.perception.scene_memory import ObjectEstimate
from pbd.teach.demo import EventLog, TeachError

APPROACH_M = 0.08
"""Height of the TCP above a part's top (or a target's, plus the held part) where no
taught approach gives one, m."""
ARRIVED_M, ARRIVED_RAD = 0.001, 0.01
REST_CLEARANCE_M = 0.001
"""Gap left under a held part set down on a target with no taught place, m."""
ASSISTS = ("above", "down", "target", "yaw", "home")
DOWN = geometry.axis_angle((1.0, 0.0, 0.0), math.pi)


@runtime_checkable
class Steerable(Protocol):
    """An input source an assist can move (the keyboard)."""

    def go_to(self, pose: np.ndarray) -> None: ...


class Assist:
    """Goals for the assistive keys, and the watch for their arrival."""

    def __init__(self, session, events: EventLog) -> None:
        self.session = session
        self.events = events
        self.start = np.array(session.cell.arm.tcp_pose(), dtype=float)
        self.goal: Matrix | None = None
        self._grasped_at: Matrix | None = None  # the TCP when the fingers closed
        self._held: str | None = None
        self._release: tuple[Matrix, float] | None = None  # the TCP at release, the rise
        self._last: tuple[str, Matrix] | None = None  # the last assist and its goal
        self._last_target: str | None = None
        self._rank_from: np.ndarray | None = None
        self._what = ""

    def go(self, kind: str) -> Matrix:
        """Send the TCP toward the ``kind`` goal; returns it (TeachError when there is
        none, or the input cannot be steered, or the clutch is released)."""
        source = self.session.source
        if not isinstance(source, Steerable):
            raise TeachError("assists move the keyboard's controller: not with this input")
        if not self.session.teleop.engaged:
            raise TeachError("engage the clutch (space) first: an assist moves like a jog")
        goal, what = self._goal(kind)
        source.go_to(self.session.teleop.input_for(goal))
        self.goal = goal
        self._what = what
        self._last = (kind, goal)
        self.events.emit("assist", f"going {what}")
        return goal

    def watch(self) -> None:
        """After a tick: the grasp and release the assists start from, and arrivals."""
        grip = self.session.grip
        held = grip.instance_id if grip is not None else None
        if held != self._held:
            tcp = np.array(self.session.cell.arm.tcp_pose(), dtype=float)
            if self._held is not None:
                self._release = (tcp, self._place_rise(self._held))
            self._grasped_at = tcp if held is not None else None
            self._held = held
        if self.goal is None:
            return
        tcp = self.session.cell.arm.tcp_pose()
        if (
            np.linalg.norm(tcp[:3, 3] - self.goal[:3, 3]) <= ARRIVED_M
            and geometry.rotation_angle(tcp[:3, :3], self.goal[:3, :3]) <= ARRIVED_RAD
        ):
            self.goal = None
            self.events.emit("arrived", self._what)

    # ------------------------------------------------------------------ goals
    def _goal(self, kind: str) -> tuple[Matrix, str]:
        s = self.session
        tcp = s.cell.arm.tcp_pose()
        held = s.grip.instance_id if s.grip is not None else None
        if kind == "home":
            return self.start.copy(), "back to where the session started"
        if kind == "above":
            if held is not None and self._grasped_at is not None:
                return self._up_to(tcp, self._pre_grasp_height()), f"up with {held}"
            obj = self._object()
            return self._pre_grasp(obj), f"above {obj.instance_id} (pre-grasp)"
        if kind == "target":
            if held is None:
                if self._release is None:
                    raise TeachError("nothing held, nothing released: no target to go to")
                released_at, rise = self._release
                return self._up_to(tcp, released_at[2, 3] + rise), "up from the release"
            target = self._target(held, again=self._at_goal("target"))
            goal = self._pre_place(held, target)
            return goal, f"above {target.instance_id} with {held} (pre-place)"
        if kind == "down":
            if held is not None:
                target = self._target(held)
                return self._place(held, target), f"down onto {target.instance_id} (place)"
            obj = self._object()
            return self._grasp(obj), f"down to grasp {obj.instance_id}"
        if kind == "yaw":
            est = self._target(held) if held is not None else self._object()
            goal = np.array(tcp, dtype=float)
            goal[:3, :3] = _yawed(tcp[:3, :3], _yaw(est.pose))
            return goal, f"turned to {est.instance_id}'s yaw"
        raise ValueError(f"unknown assist {kind!r} (one of {', '.join(ASSISTS)})")

    def _object(self) -> ObjectEstimate:
        est = self.session.object_in_view()
        if est is None:
            raise TeachError("no object in view: nothing to go above (press p to look)")
        return est

    def _at_goal(self, kind: str) -> bool:
        """Whether the TCP is where the last ``kind`` assist took it."""
        if self._last is None or self._last[0] != kind:
            return False
        tcp, goal = self.session.cell.arm.tcp_pose(), self._last[1]
        return bool(np.linalg.norm(tcp[:3, 3] - goal[:3, 3]) <= 2 * ARRIVED_M)

    def _target(self, held: str, again: bool = False) -> ObjectEstimate:
        """What the held part goes on: the nearest known object its type is placed on,
        else the nearest known object; ``again`` (pressed over a target already), the
        next after it, nearest first (so repeated presses visit every candidate)."""
        s = self.session
        held_type = s.memory.get(held).object_type
        place_on = s.objects[held_type].place_on
        known = [
            e for e in s.memory.instances()
            if not e.held and e.instance_id != held and e.object_type in s.objects
        ]  # fmt: skip
        preferred = [e for e in known if e.object_type in place_on] or known
        if not preferred:
            raise TeachError("no target known: look at it first (p)")
        if not again or self._rank_from is None:
            self._rank_from = np.array(s.memory.get(held).pose[:3, 3])
        at = self._rank_from  # one ranking for a round of presses
        ranked = sorted(preferred, key=lambda e: float(np.linalg.norm((e.pose[:3, 3] - at)[:2])))
        if again and self._last_target in [e.instance_id for e in ranked]:
            k = [e.instance_id for e in ranked].index(self._last_target)
            ranked = ranked[k + 1 :] + ranked[: k + 1]
        self._last_target = ranked[0].instance_id
        return ranked[0]

    def _pre_grasp(self, obj: ObjectEstimate) -> Matrix:
        otype = self.session.objects[obj.object_type]
        pose = self.session.latched_pose(obj)
        if otype.grasp is not None:
            return pose @ otype.grasp.pre_grasp.matrix()
        goal = np.eye(4)
        goal[:3, :3] = _yawed(DOWN, _yaw(pose))
        goal[:3, 3] = pose[:3, 3] + (0.0, 0.0, otype.dimensions.z + APPROACH_M)
        return goal

    def _grasp(self, obj: ObjectEstimate) -> Matrix:
        otype = self.session.objects[obj.object_type]
        pose = self.session.latched_pose(obj)
        if otype.grasp is not None:
            return pose @ otype.grasp.grasp.matrix()
        goal = self._pre_grasp(obj)
        goal[2, 3] = pose[2, 3] + otype.dimensions.z / 2.0
        return goal

    def _place(self, held: str, target: ObjectEstimate) -> Matrix:
        return self._placing(held, target, "place")

    def _place_rise(self, released: str) -> float:
        """How far above the release its type's place on what it went onto retreats."""
        s = self.session
        est = s.memory.get(released)
        otype = s.objects.get(est.object_type) if est is not None else None
        for place in otype.place_on.values() if otype is not None else ():
            return abs(place.pre_place.matrix()[2, 3] - place.place.matrix()[2, 3])
        return APPROACH_M

    def _pre_grasp_height(self) -> float:
        obj = self.session.grip
        assert obj is not None and self._grasped_at is not None
        est = self.session.memory.get(obj.instance_id)
        otype = self.session.objects[est.object_type]
        if otype.grasp is not None:
            rise = otype.grasp.pre_grasp.matrix()[2, 3] - otype.grasp.grasp.matrix()[2, 3]
            return self._grasped_at[2, 3] + abs(rise)
        return self._grasped_at[2, 3] + APPROACH_M

    def _pre_place(self, held: str, target: ObjectEstimate) -> Matrix:
        return self._placing(held, target, "pre_place")

    def _placing(self, held: str, target: ObjectEstimate, keyframe: str) -> Matrix:
        """The TCP at the held type's ``keyframe`` (pre_place or place) on ``target``;
        without a taught place on it, ``APPROACH_M`` above both (pre_place) or resting on
        its top (place), turned to its yaw."""
        s = self.session
        grip = s.grip
        assert grip is not None
        held_type = s.objects[s.memory.get(held).object_type]
        place = held_type.place_on.get(target.object_type)
        object_T_tcp = geometry.invert(grip.tcp_T_object)
        if place is not None:
            return target.pose @ getattr(place, keyframe).matrix() @ object_T_tcp
        top = s.objects[target.object_type].dimensions.z
        above = APPROACH_M if keyframe == "pre_place" else REST_CLEARANCE_M
        object_goal = np.eye(4)
        object_goal[:3, :3] = _yawed(s.memory.get(held).pose[:3, :3], _yaw(target.pose))
        object_goal[:3, 3] = target.pose[:3, 3] + (0.0, 0.0, top + above)
        return object_goal @ object_T_tcp

    @staticmethod
    def _up_to(tcp: Matrix, z: float) -> Matrix:
        goal = np.array(tcp, dtype=float)
        goal[2, 3] = z
        return goal


def _yaw(pose: Matrix) -> float:
    return math.atan2(pose[1, 0], pose[0, 0])


def _yawed(rotation: np.ndarray, yaw: float) -> np.ndarray:
    """``rotation`` turned about the vertical so that its x axis points along ``yaw``
    or against it, whichever is the smaller turn (a parallel gripper is symmetric)."""
    now = math.atan2(rotation[1, 0], rotation[0, 0])
    turn = math.remainder(yaw - now, math.pi)
    return geometry.axis_angle((0.0, 0.0, 1.0), turn) @ rotation
