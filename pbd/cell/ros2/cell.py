"""The ROS 2 cell: arm, gripper and camera over topics, on robot time."""

from __future__ import annotations

from pbd.cell.interfaces import Gripper, Table
from pbd.cell.ros2.arm import Ros2Arm, Ros2Clock
from pbd.cell.ros2.camera import Ros2Camera
from pbd.cell.ros2.link import RobotLink
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits
from pbd.ros2.node import Node


class Ros2Cell:
    """A work cell whose robot and camera are ROS 2 nodes (ros2_control, a camera driver)."""

    truth = None
    tactile = None

    def __init__(
        self,
        name: str,
        node: Node,
        link: RobotLink,
        arm: Ros2Arm,
        gripper: Gripper,
        camera: Ros2Camera,
        table: Table,
        safety: SafetyLimits,
    ) -> None:
        self.name = name
        self.node = node
        self.link = link
        self.arm = arm
        self.gripper = gripper
        self.camera = camera
        self.clock = Ros2Clock(link)
        self.table = table
        self.safety = safety
        self._closed = False

    @property
    def robot(self) -> RobotModel:
        return self.arm.model

    def recover(self) -> None:
        """After a state timeout: resume commanding once joint states arrive again."""
        self.link.recover()

    def close(self) -> None:
        """Command zero velocity and leave the ROS graph (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.link.close()
        self.node.close()
