"""The Franka cell: arm and Hand over libfranka, a camera by URL, robot time."""

from __future__ import annotations

from pbd.cell.franka.arm import FrankaArm, FrankaClock
from pbd.cell.franka.camera import SourceCamera
from pbd.cell.franka.gripper import FrankaHand
from pbd.cell.franka.robot_link import RobotLink
from pbd.cell.interfaces import Gripper, Table
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits


class FrankaCell:
    """A work cell on a Franka (or a simulator speaking its protocol)."""

    truth = None
    tactile = None

    def __init__(
        self,
        name: str,
        link: RobotLink,
        arm: FrankaArm,
        gripper: Gripper | FrankaHand,
        camera: SourceCamera,
        clock: FrankaClock,
        table: Table,
        safety: SafetyLimits,
    ) -> None:
        self.name = name
        self.link = link
        self.arm = arm
        self.gripper = gripper
        self.camera = camera
        self.clock = clock
        self.table = table
        self.safety = safety
        self._closed = False

    @property
    def robot(self) -> RobotModel:
        return self.arm.model

    def describe(self) -> dict[str, object]:
        """The robot as it reported itself at connection: mode, errors, versions."""
        from importlib.metadata import version

        info = {k: v for k, v in self.link.info.items() if k != "law_pid"}  # not the robot's
        info["backend"] = "franka"
        info["host"] = self.link.config.host
        info["pylibfranka"] = version("pylibfranka")
        hand = getattr(self.gripper, "info", None)
        info["hand_server_version"] = None if hand is None else hand.get("server_version")
        return info

    def recover(self) -> None:
        """After a fault: libfranka's automatic error recovery, then the arm holds."""
        self.arm.recover()

    def close(self) -> None:
        """End the motion at rest, stop the link and the Hand's processes (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.link.close()
        close = getattr(self.gripper, "close", None)
        if close is not None:
            close()
        self.camera.close()
