"""The ``ros2`` backend built from a cell file: its ``ros2`` block names topics and controllers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd.cell.cell_file import cell_robot, safety_limits, table_of
from pbd.cell.errors import CellError
from pbd.cell.interfaces import CameraMount, GripperLimits
from pbd.cell.registry import Backend
from pbd.cell.ros2.arm import Ros2Arm
from pbd.cell.ros2.camera import Ros2Camera
from pbd.cell.ros2.cell import Ros2Cell
from pbd.cell.ros2.gripper import Ros2Gripper
from pbd.cell.ros2.link import Commands, JointSample, LinkTopics, RobotLink
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
from pbd.perception.camera import CameraModel
from pbd.ros2.node import Node


def link_topics(cell: CellFile, arm_joints: list[str]) -> LinkTopics:
    r = cell.ros2
    assert r is not None  # the cell file's validator requires the block
    return LinkTopics(
        joint_states=r.joint_states,
        arm_commands=f"/{r.controller}/commands",
        gripper_commands=f"/{r.gripper.controller}/commands",
        gripper_effort_commands=f"/{r.gripper.effort_controller}/commands",
        arm_joints=tuple(r.joints or arm_joints),
        finger_joints=tuple(r.gripper.joints),
        state_timeout_s=r.state_timeout_ms / 1000.0,
        lockstep=r.lockstep,
    )


def build_ros2_cell(cell: CellFile, objects: dict[str, ObjectType], base_dir: Path) -> Ros2Cell:
    """Join the ROS graph and wait for the robot's first joint state; CellError if none."""
    r = cell.ros2
    assert r is not None
    if cell.camera.depth:
        raise CellError("camera.depth: the ros2 backend reads no depth topic (realsense:// on "
                        "the franka backend and the simulated camera deliver depth)")  # fmt: skip
    robot = cell_robot(cell, base_dir)
    topics = link_topics(cell, robot.joint_names)
    if len(topics.arm_joints) != robot.nq:
        raise CellError(
            f"ros2.joints names {len(topics.arm_joints)} joints; {robot.name} has {robot.nq}"
        )
    period = 1.0 / r.control_rate_hz
    parts: dict[str, Ros2Arm | Ros2Gripper] = {}

    def control(sample: JointSample) -> Commands:
        arm, gripper = parts.get("arm"), parts.get("gripper")
        if not isinstance(arm, Ros2Arm) or not isinstance(gripper, Ros2Gripper):
            return Commands(np.zeros(robot.nq))  # not connected yet: stand still
        fingers, effort = gripper.step(sample, period)
        return Commands(arm.step(sample), fingers, effort)

    try:
        node = Node(r.node_name, domain_id=r.domain_id)
    except Exception as exc:  # the binding raises its own DDSException
        raise CellError(
            f"cannot join ROS 2 domain {r.domain_id or 'ROS_DOMAIN_ID'}: {exc}"
        ) from exc
    try:
        link = RobotLink(node, topics, control)
        first = link.connect(r.connect_timeout_s)
        if not robot.within_limits(first.q, tol=1e-3):
            raise CellError(
                f"the robot reports joints {np.round(first.q, 3).tolist()} outside "
                f"{robot.name}'s limits: is cell.robot the robot on {topics.joint_states}?"
            )
        # the control law runs on DDS's thread: a model of its own (Pinocchio's data is
        # not shared across threads); the public one serves the engine's thread
        arm = Ros2Arm(
            robot, cell_robot(cell, base_dir), cell.robot.base.matrix(), safety_limits(cell),
            link, period,
        )  # fmt: skip
        g = cell.gripper
        limits = GripperLimits(g.max_width, g.max_speed, g.max_force)
        gripper = Ros2Gripper(limits, r.gripper.contact_effort, first)
        c = cell.camera
        camera = Ros2Camera(
            node,
            r.camera.image,
            r.camera.camera_info,
            CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion)),
            CameraMount(robot.flange_frame, c.mount.matrix()),
            lambda frame, stamp: arm.world_T_base @ robot.frame_pose(link.q_at(stamp), frame),
            link.to_cell_time,
            link.now,
            link.wait_until,
            period,
        )
    except BaseException:
        node.close()
        raise
    parts["arm"], parts["gripper"] = arm, gripper
    del objects  # a real cell's scene is what its camera sees
    return Ros2Cell(
        cell.name, node, link, arm, gripper, camera, table_of(cell), safety_limits(cell)
    )


BACKEND = Backend(build=build_ros2_cell)
"""The ``ros2`` backend's entry point (``pbd.backends``)."""
