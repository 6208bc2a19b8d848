"""The digital twin as the XR page draws it: one scene message, then state messages.

The page is a three.js client, not viser's, so the twin goes out as plain JSON: a
``scene`` message once per connection (what never moves: the table, the robot's
URDF primitives, the obstacles, the objects' boxes) and a ``state`` message per
refresh (what moves: link poses, objects, the taught frames, the running step's
targets, the planned path, the registration). Poses are 4x4 matrices as 16
numbers, column-major (three's ``Matrix4.fromArray``), in the world frame; the
page parents everything under ``input_T_world`` (the inverse of the cell's
registration of the headset's tracking frame), so the twin lies on the real cell.

The same sources as the desktop view (:mod:`pbd.view.scene`): link poses from the
controller's own kinematics, the fingers slid by half the gripper's opening, the
frames at the scene memory's poses when a memory is given. Point clouds go as
binary messages (:func:`encode_cloud`): JSON would be five times larger.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pbd import geometry
from pbd.cell.interfaces import Cell, TrajectoryGoal
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.motion.scene import Body
from pbd.motion.shapes import Box, Cylinder
from pbd.perception.depth import frame_cloud
from pbd.view.scene import Instance, Memory, frame_table, grasp_frames, type_color
from pbd.view.urdf_shapes import finger_axes, load_link_shapes

CLOUD_MAGIC = b"PBDC"
_CLOUD_HEADER = struct.Struct("<4sI")
"""``"PBDC"``, point count n (little-endian); then n*3 float32 (x y z, world) and n uint8 grey."""


def flat(pose: Matrix) -> list[float]:
    """A 4x4 pose as 16 numbers, column-major, rounded to 10 µm / 1e-5."""
    return np.round(np.asarray(pose, dtype=float).T.reshape(-1), 5).tolist()


def encode_cloud(points: np.ndarray, grey: np.ndarray) -> bytes:
    """One point cloud as the page's binary message (see :data:`_CLOUD_HEADER`)."""
    xyz = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    shade = np.ascontiguousarray(grey, dtype=np.uint8).reshape(-1)
    if len(shade) != len(xyz):
        raise ValueError(f"{len(xyz)} points but {len(shade)} grey values")
    return _CLOUD_HEADER.pack(CLOUD_MAGIC, len(xyz)) + xyz.tobytes() + shade.tobytes()


class XrTwin:
    """Builds the page's messages for one cell (call from the thread that owns the cell)."""

    def __init__(
        self,
        cell: Cell,
        *,
        objects: Mapping[str, ObjectType],
        urdf: Path | None = None,
        obstacles: Sequence[Body] = (),
    ) -> None:
        self.cell = cell
        self.objects = dict(objects)
        self._table = frame_table(self.objects)
        self._shapes = load_link_shapes(urdf) if urdf is not None else []
        joints = cell.arm.model.joint_names
        self._fingers = finger_axes(urdf, joints) if urdf is not None else {}
        self._obstacles = [b for b in obstacles if b.kind == "obstacle"]

    def scene_message(self) -> dict[str, Any]:
        """What never moves, sent once per connection."""
        table = self.cell.table
        links = self.cell.arm.model.link_poses(self.cell.arm.state().q)
        shapes = [
            {"link": s.link, "kind": s.kind, "size": list(s.size), "pose": flat(s.link_T_shape),
             "color": list(s.color)}
            for s in self._shapes if s.link in links
        ]  # fmt: skip
        return {
            "type": "scene",
            "table": {
                "size": [table.size_x, table.size_y, 0.02],
                "center": [table.center_x, table.center_y, -0.01],
            },
            "links": sorted(links),
            "shapes": shapes,
            "obstacles": [o for o in map(_obstacle, self._obstacles) if o is not None],
            "types": {name: _type_entry(name, t) for name, t in self.objects.items()},
        }

    def state_message(
        self,
        *,
        memory: Memory | None = None,
        world_T_input: Matrix | None = None,
        targets: Mapping[str, Matrix] | None = None,
        path: Iterable[Sequence[float]] = (),
        feedback: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """What moves: the robot, the objects (the memory's belief, else the simulator's),
        their taught frames, ``targets`` (the running step's goal poses by name), ``path``
        (the planned TCP positions) and ``feedback`` (the session's menu and contact)."""
        arm = self.cell.arm
        half = self.cell.gripper.status().width_m / 2.0
        links = {}
        for link, pose in arm.model.link_poses(arm.state().q).items():
            world = arm.world_T_base @ pose
            axis = self._fingers.get(link)
            if axis is not None:
                world = world @ geometry.transform(translation=axis * half)
            links[link] = flat(world)
        believed = self._believed(memory)
        register = np.eye(4) if world_T_input is None else np.asarray(world_T_input)
        return {
            "type": "state",
            "t": round(self.cell.clock.now(), 4),
            "input_T_world": flat(geometry.invert(register)),
            "links": links,
            "tcp": flat(arm.tcp_pose()),
            "objects": {
                i.instance_id: {"type": i.object_type, "pose": flat(i.pose)} for i in believed
            },
            "frames": {k: flat(v) for k, v in grasp_frames(believed, self._table).items()},
            "targets": {k: flat(v) for k, v in (targets or {}).items()},
            "path": [[round(float(c), 5) for c in p[:3]] for p in path],
            "feedback": dict(feedback or {}),
        }

    def cloud_message(self, frame: Any) -> bytes | None:
        """The binary cloud of a camera frame with depth (None without depth)."""
        cloud = frame_cloud(frame, self.cell.camera.model)
        return None if cloud is None else encode_cloud(cloud.points, cloud.grey)

    def _believed(self, memory: Memory | None) -> list[Instance]:
        if memory is not None:
            return [Instance(e.instance_id, e.object_type, e.pose) for e in memory.instances()]
        truth = self.cell.truth
        objects = truth.objects() if truth is not None else []
        return [Instance(o.instance_id, o.object_type, o.pose) for o in objects]


PATH_POINTS = 64
"""TCP positions a planned path is drawn through."""


def planned_path(cell: Cell) -> list[list[float]]:
    """The TCP's positions (world) along the trajectory the arm follows now, from its
    start to its end; none when the arm's goal is not a trajectory."""
    goal = cell.arm.goal
    if not isinstance(goal, TrajectoryGoal):
        return []
    arm, trajectory = cell.arm, goal.trajectory
    times = np.linspace(0.0, trajectory.duration, PATH_POINTS)
    return [
        (arm.world_T_base @ arm.model.fk(trajectory.sample(float(t))[0]))[:3, 3].tolist()
        for t in times
    ]


def _type_entry(name: str, otype: ObjectType) -> dict[str, Any]:
    d = otype.dimensions
    return {"size": [d.x, d.y, d.z], "color": [c / 255 for c in type_color(name)]}


def _obstacle(body: Body) -> dict[str, Any] | None:
    """A box or cylinder obstacle at its centre (meshes are left to the desktop view)."""
    shape = body.shape
    if isinstance(shape, Box):
        return {"name": body.name, "kind": "box", "size": list(shape.size),
                "pose": flat(body.pose)}  # fmt: skip
    if isinstance(shape, Cylinder):
        return {"name": body.name, "kind": "cylinder", "size": [shape.radius, shape.length],
                "pose": flat(body.pose)}  # fmt: skip
    return None
