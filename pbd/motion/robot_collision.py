"""The robot's collision model: its URDF's collision geometry, the tool, and what may touch.

Built once per robot and tool (cached): every ``<collision>`` of the URDF on the
control model's links (meshes as convex hulls, :mod:`.shapes`), plus the tool's
bodies (a gripper's hand and fingers) fixed to the TCP. Which of the robot's own
pairs are never checked is computed as MoveIt's setup assistant does: pairs
on the same or adjacent joints, and pairs that collide in every sampled
configuration or in none of them (:data:`SAMPLES` uniform configurations within
the joint limits, seeded, so the list is the same on every run).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from pbd.control.robot import RobotModel
from pbd.geometry import Matrix
from pbd.motion.shapes import Box, Shape, coal_geometry

SAMPLES = 2000
"""Configurations sampled for the self-collision list (MoveIt's assistant: 10 000 on
its full model; here a pair's hull test is ~1 µs and 2 000 lists the same pairs on the
shipped arms as 20 000, measured)."""
ALWAYS = 0.95
"""A pair in collision in at least this share of the samples is always in contact (a
joint's housing overlapping its neighbour's): never checked."""
FINGER_WIDTH = 0.04
"""Opening the tool's fingers have while the self-collision list is sampled, m."""


@dataclass(frozen=True)
class ToolBody:
    """A body of the tool, fixed in the TCP frame (a finger is placed again per opening)."""

    name: str
    shape: Shape
    tcp_T_body: Matrix = field(default_factory=lambda: np.eye(4))


@dataclass
class RobotCollision:
    """The robot's and its tool's collision objects on the control model, and which of
    their own pairs are checked."""

    robot: RobotModel
    geometry: pin.GeometryModel
    names: list[str]
    """A person's name for each geometry object (its link, or the tool body's name)."""
    moving: list[bool]
    """Whether each object moves with a joint (the base link does not)."""
    on_last_joint: list[bool]
    """Whether each object rides on the wrist's last joint (the hand, the tool)."""
    tool: dict[str, int]
    """Geometry index of each tool body by name."""
    shapes: dict[int, Shape]
    """The shape of each tool body, by geometry index (the robot's own come from its URDF)."""
    self_pairs: list[tuple[int, int]]
    """The robot's own pairs that are checked."""


def robot_collision(robot: RobotModel, tool: Sequence[ToolBody] = ()) -> RobotCollision:
    """The collision model of ``robot`` carrying ``tool`` (cached per URDF and tool)."""
    if robot.urdf is None:
        raise ValueError(f"robot {robot.name!r} was not loaded from a URDF: no collision model")
    tool = tuple(tool)
    key = (
        str(robot.urdf),
        robot.tcp_frame,
        tuple(robot.joint_names),
        robot.model.frames[robot.model.getFrameId(robot.tcp_frame)].placement.homogeneous.tobytes(),
        robot.q_min.tobytes(),
        robot.q_max.tobytes(),
        tuple((b.name, b.shape, np.asarray(b.tcp_T_body, dtype=float).tobytes()) for b in tool),
    )
    found = _BUILT.get(key)
    if found is None:
        found = _BUILT[key] = _build(robot, tool)
    return found


_BUILT: dict[tuple, RobotCollision] = {}
"""Built models by what they are made of (the self-collision sampling takes ~0.1 s)."""


def _build(robot: RobotModel, tool: tuple[ToolBody, ...]) -> RobotCollision:
    model = robot.model
    urdf = robot.urdf
    assert urdf is not None
    geometry = pin.buildGeomFromUrdf(
        model, str(urdf), pin.COLLISION, package_dirs=[str(urdf.parent)]
    )
    names = []
    for obj in geometry.geometryObjects:
        if isinstance(obj.geometry, coal.BVHModelBase):  # a mesh: checked as its hull
            obj.geometry.buildConvexRepresentation(False)
            obj.geometry = obj.geometry.convex
        names.append(model.frames[obj.parentFrame].name)
    tcp_id = model.getFrameId(robot.tcp_frame)
    tcp = model.frames[tcp_id]
    tool_index, shapes = {}, {}
    for body in tool:
        placement = tcp.placement * pin.SE3(np.asarray(body.tcp_T_body, dtype=float))
        obj = pin.GeometryObject(
            f"tool:{body.name}", tcp.parentJoint, tcp_id, placement, coal_geometry(body.shape)
        )
        tool_index[body.name] = geometry.addGeometryObject(obj)
        shapes[tool_index[body.name]] = body.shape
        names.append(body.name)
    last = model.njoints - 1
    joints = [obj.parentJoint for obj in geometry.geometryObjects]
    moving = [j > 0 for j in joints]
    on_last = [j == last for j in joints]
    pairs = _checked_self_pairs(robot, geometry, joints, tool_index)
    return RobotCollision(robot, geometry, names, moving, on_last, tool_index, shapes, pairs)


def _checked_self_pairs(
    robot: RobotModel,
    geometry: pin.GeometryModel,
    joints: list[int],
    tool_index: dict[str, int],
) -> list[tuple[int, int]]:
    model = robot.model
    parents = list(model.parents)
    candidates = [
        (a, b)
        for a in range(len(joints))
        for b in range(a + 1, len(joints))
        if joints[a] != joints[b]
        and parents[joints[a]] != joints[b]
        and parents[joints[b]] != joints[a]
    ]
    if not candidates:
        return []
    probe = pin.GeometryModel()
    for obj in geometry.geometryObjects:
        probe.addGeometryObject(obj.copy())
    for a, b in candidates:
        probe.addCollisionPair(pin.CollisionPair(a, b))
    data, probe_data = model.createData(), pin.GeometryData(probe)
    rng = np.random.default_rng(0)
    hits = np.zeros(len(candidates), dtype=int)
    for _ in range(SAMPLES):
        q = rng.uniform(robot.q_min, robot.q_max)
        pin.updateGeometryPlacements(model, data, probe, probe_data, q)
        pin.computeCollisions(probe, probe_data, False)
        hits += [r.isCollision() for r in probe_data.collisionResults]
    share = hits / SAMPLES
    return [pair for pair, s in zip(candidates, share, strict=True) if 0 < s < ALWAYS]


def finger_boxes(
    flange_to_tcp: float,
    hand: tuple[float, float, float],
    finger: tuple[float, float, float],
    finger_tip: float,
    width: float,
) -> list[ToolBody]:
    """A parallel gripper's hand and two fingers (``width`` apart) in the TCP frame: z out
    of the fingers, the fingers closing along y (as :mod:`pbd.cell.clearance` draws it)."""
    hand_centre = np.eye(4)
    hand_centre[2, 3] = -flange_to_tcp + hand[2] / 2
    bodies = [ToolBody("hand", Box(hand), hand_centre)]
    for side, sign in (("finger+y", 1.0), ("finger-y", -1.0)):
        centre = np.eye(4)
        centre[1, 3] = sign * (width / 2 + finger[1] / 2)
        centre[2, 3] = finger_tip - finger[2] / 2
        bodies.append(ToolBody(side, Box(finger), centre))
    return bodies
