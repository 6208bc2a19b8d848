"""The scene one motion is checked in: the robot and its tool, the world, the held object.

Built per motion from what the caller knows then (validate: the cell file's scene
poses; the run: the scene memory's), it answers one question fast: at joint
configuration ``q``, what (if anything) touches what it must not, and how deep.

Which pairs are checked:

- every moving part of the robot (links, the tool's hand and fingers) against
  every body of the world (the table, the static obstacles, the known objects);
  the base link stands still and is not;
- the robot's own pairs the collision model keeps (:mod:`.robot_collision`);
- the held object against the world, and against the links that do not ride on
  the wrist's last joint (the hand holding it touches it by design).

What the rules allow (the same rules as the hand's clearance, :mod:`pbd.cell.clearance`):
the parts on the last joint may touch the object being grasped; the held object
may rest on its support; the tool and the held object may touch the table and
the objects within :data:`TOUCH` (poses of objects are estimates, frames are taught
by hand). Static obstacles allow nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from pbd.geometry import Matrix
from pbd.motion.robot_collision import FINGER_WIDTH, RobotCollision
from pbd.motion.shapes import Box, Shape, coal_geometry

TOUCH = 0.002
"""How far the tool and a held object may press into the table or an object, m."""

BodyKind = Literal["table", "obstacle", "object"]


@dataclass(frozen=True)
class Body:
    """Something of the world: ``pose`` is world_T_shape (a box's or cylinder's centre)."""

    name: str
    shape: Shape
    pose: Matrix
    kind: BodyKind = "obstacle"


@dataclass(frozen=True)
class Held:
    """The object in the hand: its box (``size``) and where its centre sits, tcp_T_centre."""

    name: str
    size: tuple[float, float, float]
    tcp_T_centre: Matrix


@dataclass(frozen=True)
class Contact:
    """Two bodies that overlap: ``part`` of the robot (or the held object) and ``body``."""

    part: str
    body: str
    depth: float
    """How far they overlap, m (> 0)."""

    def describe(self) -> str:
        """``the arm's panda_link4 would be 12.0 mm inside wall``."""
        return f"{self.part} would be {self.depth * 1000:.1f} mm inside {self.body}"


class MotionScene:
    """Collision queries of the robot, its tool and a held object against the world."""

    def __init__(
        self,
        collision: RobotCollision,
        world_T_base: Matrix,
        bodies: Sequence[Body],
        *,
        width: float = FINGER_WIDTH,
        held: Held | None = None,
        grasping: str | None = None,
        support: str | None = None,
    ) -> None:
        """``width``: the fingers' opening; ``grasping``: the object between them;
        ``support``: what the held object may rest on (a body's name)."""
        self.collision = collision
        self.robot = collision.robot
        self.world_T_base = np.asarray(world_T_base, dtype=float)
        self.bodies = list(bodies)
        geometry = collision.geometry.copy()
        self.shapes: dict[int, Shape] = dict(collision.shapes)
        """The shape of every body that is not one of the robot's links, by geometry index."""
        self._labels: list[str] = [
            _part_label(n, collision, i) for i, n in enumerate(collision.names)
        ]
        _open_fingers(geometry, collision, width)
        base_T_world = pin.SE3(np.linalg.inv(self.world_T_base))
        world_ids = []
        for body in self.bodies:
            obj = pin.GeometryObject(
                f"world:{body.name}",
                0,
                0,
                base_T_world * pin.SE3(body.pose),
                coal_geometry(body.shape),
            )
            world_ids.append(geometry.addGeometryObject(obj))
            self.shapes[world_ids[-1]] = body.shape
            self._labels.append(_body_label(body))
        held_id = None
        self.held = held
        if held is not None:
            tcp_id = self.robot.model.getFrameId(self.robot.tcp_frame)
            tcp = self.robot.model.frames[tcp_id]
            obj = pin.GeometryObject(
                f"held:{held.name}",
                tcp.parentJoint,
                tcp_id,
                tcp.placement * pin.SE3(np.asarray(held.tcp_T_centre, dtype=float)),
                coal_geometry(Box(held.size)),
            )
            held_id = geometry.addGeometryObject(obj)
            self.shapes[held_id] = Box(held.size)
            self._labels.append(held.name)
        tolerances: list[float] = []
        for i in range(len(collision.names)):
            if not collision.moving[i]:
                continue
            tool = i in collision.tool.values()
            for w, body in zip(world_ids, self.bodies, strict=True):
                if body.name == grasping and collision.on_last_joint[i]:
                    continue
                geometry.addCollisionPair(pin.CollisionPair(i, w))
                tolerances.append(TOUCH if tool and body.kind != "obstacle" else 0.0)
        for a, b in collision.self_pairs:
            geometry.addCollisionPair(pin.CollisionPair(a, b))
            tolerances.append(0.0)
        if held_id is not None:
            for w, body in zip(world_ids, self.bodies, strict=True):
                if body.name in (support, held.name):
                    continue
                geometry.addCollisionPair(pin.CollisionPair(held_id, w))
                tolerances.append(TOUCH if body.kind != "obstacle" else 0.0)
            for i in range(len(collision.names)):
                if collision.moving[i] and not collision.on_last_joint[i]:
                    geometry.addCollisionPair(pin.CollisionPair(i, held_id))
                    tolerances.append(0.0)
        self.geometry = geometry
        self._held_id = held_id
        self._obstacle_pairs = [
            k
            for k, pair in enumerate(geometry.collisionPairs)
            if pair.second in world_ids
            and self.bodies[world_ids.index(pair.second)].kind == "obstacle"
        ]
        self.derived: dict[object, object] = {}
        """What a planner builds from this scene once and reuses (its own copy of it)."""
        self._data = self.robot.model.createData()
        self._geometry_data = pin.GeometryData(geometry)
        for request, tolerance in zip(
            self._geometry_data.collisionRequests, tolerances, strict=True
        ):
            request.security_margin = -tolerance
        self._tolerances = tolerances
        self._broadphase = pin.TreeBroadPhaseManager_DynamicAABBTreeCollisionManager(
            self.robot.model, geometry, self._geometry_data
        )
        """A bounding-volume tree over the bodies: the yes/no test skips the pairs whose
        boxes are apart (9 µs a configuration against 27 µs for every pair, 10 boxes)."""

    # -- queries -----------------------------------------------------------------------
    def contact(self, q: np.ndarray) -> Contact | None:
        """The deepest forbidden contact at ``q``, or None when every checked pair is clear."""
        model, data, gd = self.robot.model, self._data, self._geometry_data
        pin.updateGeometryPlacements(model, data, self.geometry, gd, np.asarray(q, dtype=float))
        if not pin.computeCollisions(self.geometry, gd, True):
            return None
        pin.computeCollisions(self.geometry, gd, False)
        worst: Contact | None = None
        for k, result in enumerate(gd.collisionResults):
            if not result.isCollision():
                continue
            pair = self.geometry.collisionPairs[k]
            depth = -pin.computeDistance(self.geometry, gd, k).min_distance - self._tolerances[k]
            found = Contact(self._labels[pair.first], self._labels[pair.second], max(depth, 0.0))
            if worst is None or found.depth > worst.depth:
                worst = found
        return worst

    def clearance(self, q: np.ndarray) -> tuple[float, str, str] | None:
        """The smallest distance at ``q`` between the arm (hand and held object included)
        and an obstacle, with the two parts' names; None without obstacles. Distances
        between convex hulls, so a few millimetres short of the meshes'."""
        if not self._obstacle_pairs:
            return None
        model, data, gd = self.robot.model, self._data, self._geometry_data
        pin.updateGeometryPlacements(model, data, self.geometry, gd, np.asarray(q, dtype=float))
        best: tuple[float, str, str] | None = None
        for k in self._obstacle_pairs:
            distance = pin.computeDistance(self.geometry, gd, k).min_distance
            if best is None or distance < best[0]:
                pair = self.geometry.collisionPairs[k]
                best = (float(distance), self._labels[pair.first], self._labels[pair.second])
        return best

    def held_contact(self, q: np.ndarray) -> str | None:
        """The world body (table or object) the held object touches at ``q``, if any."""
        if self._held_id is None:
            return None
        model, data, gd = self.robot.model, self._data, self._geometry_data
        pin.updateGeometryPlacements(model, data, self.geometry, gd, np.asarray(q, dtype=float))
        pin.computeCollisions(self.geometry, gd, False)
        for k, result in enumerate(gd.collisionResults):
            pair = self.geometry.collisionPairs[k]
            if result.isCollision() and pair.first == self._held_id:
                body = self.geometry.geometryObjects[pair.second].name
                if body.startswith("world:"):
                    return body.removeprefix("world:")
        return None

    def collides(self, q: np.ndarray) -> bool:
        """Whether anything forbidden touches at ``q`` (the planner's fast test)."""
        q = np.asarray(q, dtype=float)
        return bool(pin.computeCollisions(self.robot.model, self._data, self._broadphase, q, True))

    def first_colliding(self, path: Sequence[np.ndarray]) -> int | None:
        """The index of the first configuration of ``path`` in contact (the fast test):
        every 8th configuration first (a blocked path is found at a fraction of the
        cost), then the ones between, before the first found."""
        coarse = next((i for i in range(0, len(path), 8) if self.collides(path[i])), None)
        end = len(path) if coarse is None else coarse
        first = next((i for i in range(end) if i % 8 and self.collides(path[i])), None)
        return first if first is not None else coarse

    def deepest_from(self, path: Sequence[np.ndarray], first: int, looks: int = 8) -> Contact:
        """The deepest contact of the stretch of contacts starting at ``path[first]``
        (looked at in about ``looks`` places along it: a message's figure, not a proof)."""
        deepest = self.contact(path[first])
        assert deepest is not None
        every = max(1, (len(path) - first) // looks)
        for q in path[first + every :: every]:
            found = self.contact(q) if self.collides(q) else None
            if found is None:
                break
            if found.depth > deepest.depth:
                deepest = found
        return deepest

    def first_contact(self, path: Sequence[np.ndarray]) -> tuple[int, Contact] | None:
        """Where ``path`` first runs into something: the index of its first configuration
        in contact, and the deepest contact of that stretch of contacts."""
        first = self.first_colliding(path)
        return None if first is None else (first, self.deepest_from(path, first))


def _part_label(name: str, collision: RobotCollision, index: int) -> str:
    if index in collision.tool.values():
        return "the gripper" if name == "hand" else f"the gripper's {name}"
    return f"the arm's {name}"


def _body_label(body: Body) -> str:
    return "the table" if body.kind == "table" else body.name


def _open_fingers(geometry: pin.GeometryModel, collision: RobotCollision, width: float) -> None:
    """Move the tool's finger bodies from the sampled opening to ``width``."""
    shift = (width - FINGER_WIDTH) / 2
    for name, index in collision.tool.items():
        if not name.startswith("finger"):
            continue
        sign = 1.0 if name.endswith("+y") else -1.0
        obj = geometry.geometryObjects[index]
        tcp = collision.robot.model.frames[obj.parentFrame].placement
        offset = pin.SE3(np.eye(3), np.array([0.0, sign * shift, 0.0]))
        obj.placement = tcp * offset * tcp.inverse() * obj.placement
