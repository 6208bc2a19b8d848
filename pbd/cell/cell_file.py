"""What every backend and checker reads from a cell file: the robot, its named
configurations, the tag table, the table, the safety limits, and the cell's geometry
as the motion scene's bodies (the table, the obstacles, the gripper).

The one place (besides :mod:`pbd.cell.registry` and each backend's ``build``) that
knows both the cell-file model (``pbd.dsl.cell``) and the cell's own types: the
backends share these helpers from here, not from one another.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.cell.clearance import FRANKA_HAND, TABLE, TABLE_THICKNESS, GripperGeometry
from pbd.cell.interfaces import Table
from pbd.cell.robots import RobotModel, load_robot
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import CellFile, GripperSpec, ObstacleShape
from pbd.dsl.objects import ObjectType
from pbd.motion import shapes
from pbd.motion.robot_collision import FINGER_WIDTH, ToolBody, finger_boxes
from pbd.motion.scene import Body, Held
from pbd.perception.perceive import TagMount, TagTable


def cell_robot(cell: CellFile, base_dir: Path) -> RobotModel:
    """The cell's robot model: its TCP at ``robot.tcp``, its home the cell's ``home``.

    A ``home`` that does not fit the robot is left out here (the model keeps its
    own); :mod:`pbd.bt.joint_checks` reports it with its location.
    """
    spec = cell.robot
    robot = load_robot(
        spec.model,
        base_dir,
        tcp_frame=spec.tcp_frame,
        joints=spec.joints,
        tool_T_tcp=spec.tcp.matrix(),
    )
    home = cell.configurations.get("home")
    if home is not None and fits(robot, home.joints):
        robot.home = np.asarray(home.joints, dtype=float)
    return robot


def fits(robot: RobotModel, joints) -> bool:
    """Whether a joint vector has the robot's joint count and lies within its limits."""
    q = np.asarray(joints, dtype=float)
    return q.shape == (robot.nq,) and robot.within_limits(q)


def cell_configurations(cell: CellFile, robot: RobotModel) -> dict[str, np.ndarray]:
    """The cell's named joint configurations; ``home`` is always one of them."""
    named = {name: np.asarray(c.joints, dtype=float) for name, c in cell.configurations.items()}
    return {"home": robot.home.copy(), **named}


def tag_table(objects: Mapping[str, ObjectType]) -> TagTable:
    """Which tag names which instance of which type, and where it sits on it.

    Instance k of a type carries the k-th id of each tag face; the table is
    built from the types alone, so it serves any cell, real or simulated.
    """
    mounts = []
    for otype in objects.values():
        for k, instance_tag in enumerate(otype.instance_tag_ids):
            instance_id = f"{otype.name}#{instance_tag}"
            size = (otype.dimensions.x, otype.dimensions.y, otype.dimensions.z)
            mounts += [
                TagMount(
                    face.ids[k],
                    face.size,
                    instance_id,
                    otype.name,
                    face.pose.matrix(),
                    face.family,
                    object_size=size,
                )
                for face in otype.tags
                if k < len(face.ids)  # a face with fewer ids is not printed on every instance
            ]
    return TagTable(mounts)


def table_of(cell: CellFile) -> Table:
    """The cell file's table (its top is world z = 0)."""
    t = cell.scene.table
    return Table(t.size_x, t.size_y, t.center_x, t.center_y)


def safety_limits(cell: CellFile) -> SafetyLimits:
    """The cell file's safety block; the default box is the table up to ``max_height``."""
    s, t = cell.safety, table_of(cell)
    if s.workspace_min is not None and s.workspace_max is not None:
        lo, hi = tuple(s.workspace_min.array()), tuple(s.workspace_max.array())
    else:
        lo = (t.center_x - t.size_x / 2, t.center_y - t.size_y / 2, 0.0)
        hi = (t.center_x + t.size_x / 2, t.center_y + t.size_y / 2, s.max_height)
    return SafetyLimits(
        workspace_min=lo,
        workspace_max=hi,
        max_linear_speed=s.max_tcp_speed,
        max_angular_speed=s.max_tcp_angular_speed,
        max_linear_accel=s.max_tcp_accel,
        max_angular_accel=s.max_tcp_angular_accel,
        max_linear_jerk=s.max_tcp_jerk,
    )


def gripper_geometry(spec: GripperSpec) -> GripperGeometry:
    """The gripper's boxes as the cell file gives them (a Franka Hand by default)."""
    g = spec.geometry
    if g is None:
        return FRANKA_HAND
    return GripperGeometry(
        flange_to_tcp=g.flange_to_tcp,
        hand=(g.hand.x, g.hand.y, g.hand.z),
        finger=(g.finger.x, g.finger.y, g.finger.z),
        finger_tip=g.finger_tip,
    )


def gripper_tool(cell: CellFile) -> list[ToolBody]:
    """The gripper as the motion scene's tool bodies (its hand and two fingers)."""
    g = gripper_geometry(cell.gripper)
    return finger_boxes(g.flange_to_tcp, g.hand, g.finger, g.finger_tip, FINGER_WIDTH)


def static_bodies(cell: CellFile, base_dir: Path) -> list[Body]:
    """The table (a slab under z = 0) and the cell's obstacles, as the motion scene's bodies."""
    t = cell.scene.table
    slab = geometry.transform(None, (t.center_x, t.center_y, -TABLE_THICKNESS / 2))
    bodies = [Body(TABLE, shapes.Box((t.size_x, t.size_y, TABLE_THICKNESS)), slab, "table")]
    for obstacle in cell.scene.obstacles:
        shape = obstacle_shape(obstacle.shape, base_dir)
        bodies.append(Body(obstacle.name, shape, obstacle.pose.matrix(), "obstacle"))
    return bodies


def obstacle_shape(shape: ObstacleShape, base_dir: Path) -> shapes.Shape:
    """A cell file's obstacle shape in the motion scene's terms (a mesh's file resolved)."""
    if shape.type == "box":
        return shapes.Box((shape.size.x, shape.size.y, shape.size.z))
    if shape.type == "cylinder":
        return shapes.Cylinder(shape.radius, shape.length)
    scale = (shape.scale.x, shape.scale.y, shape.scale.z)
    return shapes.Mesh((base_dir / shape.file).resolve(), scale)


def object_body(name: str, size: tuple[float, float, float], world_T_object) -> Body:
    """A known object as a box body (its frame at the centre of its bottom face, z up)."""
    centre = np.asarray(world_T_object, dtype=float) @ geometry.transform(
        None, (0.0, 0.0, size[2] / 2)
    )
    return Body(name, shapes.Box(size), centre, "object")


def held_body(name: str, size: tuple[float, float, float], tcp_T_object) -> Held:
    """A held object as the motion scene carries it: its box's centre in the TCP frame
    (the object's frame at the centre of its bottom face, z up)."""
    centre = np.asarray(tcp_T_object, dtype=float) @ geometry.transform(
        None, (0.0, 0.0, size[2] / 2)
    )
    return Held(name, size, centre)
