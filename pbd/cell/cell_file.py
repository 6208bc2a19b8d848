"""What every backend and checker reads from a cell file: the robot, its named
configurations, the tag table, the table and the safety limits.

The one place (besides :mod:`pbd.cell.registry` and each backend's ``build``) that
knows both the cell-file model (``pbd.dsl.cell``) and the cell's own types: the
backends share these helpers from here, not from one another.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pbd.cell.interfaces import Table
from pbd.cell.robots import RobotModel, load_robot
from pbd.control.safety import SafetyLimits
from pbd.dsl.cell import CellFile
from pbd.dsl.objects import ObjectType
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
    )
