"""Loading a cell's robot and asking it where it can reach."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd import geometry
from pbd.control.reach import IKResult, solve_ik
from pbd.control.robot import RobotModel, builtin_names

__all__ = ["RobotModel", "load_robot", "reach"]


def load_robot(
    model: str,
    base_dir: Path,
    *,
    tcp_frame: str | None = None,
    joints: list[str] | None = None,
    home: list[float] | None = None,
    tool_T_tcp: np.ndarray | None = None,
) -> RobotModel:
    """A built-in robot by name, or a URDF by path (relative to ``base_dir``).

    A built-in's TCP is ``tool_T_tcp`` in its tool frame; a URDF's is ``tcp_frame``.
    """
    if model in builtin_names():
        return RobotModel.builtin(model, tool_T_tcp=tool_T_tcp, home=home)
    if not tcp_frame:
        raise ValueError(f"robot {model!r}: a URDF needs 'tcp_frame'")
    return RobotModel.from_urdf((base_dir / model).resolve(), tcp_frame, joints=joints, home=home)


def reach(robot: RobotModel, world_T_base: np.ndarray, world_T_tcp: np.ndarray) -> IKResult:
    """An IK solution (within the joint limits) for a world TCP pose, or the best miss."""
    return solve_ik(robot, geometry.invert(world_T_base) @ world_T_tcp)
