"""What the link and control-law processes need to connect and control (picklable)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbd.cell.franka.limits import LIMITS, JointLimits
from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits


@dataclass(frozen=True)
class LinkConfig:
    """The robot's address and limits, the cell's model, the control law's settings."""

    host: str
    realtime: str = "enforce"
    robot: str = "fr3"
    """Which published limits apply (:data:`~pbd.cell.franka.limits.LIMITS`)."""
    model: str = "panda"
    tcp_frame: str | None = None
    joints: tuple[str, ...] | None = None
    tool_T_tcp: tuple[float, ...] | None = None
    """The cell's TCP on the tool frame (row-major 4x4), as ``cell_robot`` loads it."""
    model_dir: str = "."
    world_T_base: tuple[float, ...] = tuple(np.eye(4).ravel())
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    margin: tuple[float, float, float] = (0.9, 0.5, 0.5)
    """Fractions of the published velocity, acceleration and jerk the filter uses."""
    deadline_s: float = 0.02
    """Longest robot time between two commands before the link faults (missed deadline)."""
    load_mass: float | None = None
    load_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    load_inertia: tuple[float, ...] = (0.0,) * 9
    torque_thresholds: tuple[float, ...] | None = None
    force_thresholds: tuple[float, ...] | None = None

    def command_limits(self) -> JointLimits:
        """What the command filter keeps to: the published limits times the margins."""
        return LIMITS[self.robot].scaled(*self.margin)

    def robot_model(self) -> RobotModel:
        """The cell's robot model, loaded as ``cell_robot`` loads it."""
        from pbd.cell.robots import load_robot

        return load_robot(
            self.model,
            Path(self.model_dir),
            tcp_frame=self.tcp_frame,
            joints=None if self.joints is None else list(self.joints),
            tool_T_tcp=None if self.tool_T_tcp is None else np.reshape(self.tool_T_tcp, (4, 4)),
        )
