"""LookAt: point the camera's optical axis at a point or an object.

The camera goes to ``distance`` straight above the target, looking down,
keeping its current heading (the smallest turn of the wrist).
"""

from __future__ import annotations

import numpy as np

from pbd import geometry
from pbd.bt.primitives.base import Phase, Primitive, StepFailure
from pbd.bt.primitives.clearance import transfer_phase
from pbd.bt.primitives.frames import point_to_world
from pbd.cell.interfaces import Cell
from pbd.dsl.steps import LookAt


def camera_pose_looking_at(point: np.ndarray, distance: float, heading: np.ndarray) -> np.ndarray:
    """world_T_camera above ``point`` looking down, x axis as close to ``heading`` as possible."""
    z = np.array([0.0, 0.0, -1.0])
    x = heading - (heading @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return geometry.transform(np.column_stack([x, y, z]), point - distance * z)


VIEW_TURNS = (0.0, np.pi / 2, -np.pi / 2, np.pi)
"""Headings a view from above is tried at, turned from the camera's own about the vertical:
where the hand at one heading would meet an obstacle, another may be free."""


def tcp_pose_viewing(
    cell: Cell, point: np.ndarray, distance: float, turn: float = 0.0
) -> np.ndarray:
    """The TCP pose that puts the camera ``distance`` above ``point``, looking down, with
    its current heading turned ``turn`` rad about the vertical."""
    camera = cell.camera.pose()
    tcp_T_camera = geometry.invert(cell.arm.tcp_pose()) @ camera
    heading = geometry.axis_angle((0.0, 0.0, 1.0), turn) @ camera[:3, 0]
    wanted = camera_pose_looking_at(point, distance, heading)
    return wanted @ geometry.invert(tcp_T_camera)


class LookAtBehaviour(Primitive):
    kind = "LookAt"
    step: LookAt

    def target_point(self) -> np.ndarray:
        step = self.step
        if step.point is not None:
            return point_to_world(self.ctx, step.point)
        estimate = self.ctx.estimate(step.object)
        if estimate is None:
            raise StepFailure(f"object {step.object!r} is not in the scene memory")
        return estimate.pose[:3, 3]

    def plan(self) -> list[Phase]:
        target = tcp_pose_viewing(self.ctx.cell, self.target_point(), self.step.distance)
        return [transfer_phase(self, "turning the camera", lambda: target)]
