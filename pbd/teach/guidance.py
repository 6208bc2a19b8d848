"""What the teach screen tells the operator about where the hand is, in figures.

A name and a distance say nothing about whether the fingers will close around the
part: the operator needs the part's offset and yaw from the TCP, how high the
fingertips are above the table and the part, and while carrying the same of the
target below; in a cell with obstacles, how close the arm is to the nearest one.
:func:`guidance` computes them from the session (the terminal and the tests read the
same lines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbd.cell.cell_file import gripper_tool, held_body, static_bodies
from pbd.cell.interfaces import TABLE_Z
from pbd.dsl.cell import CellFile
from pbd.geometry import Matrix, invert
from pbd.motion.robot_collision import RobotCollision, robot_collision
from pbd.motion.scene import Body, MotionScene
from pbd.perception.scene_memory import ObjectEstimate


@dataclass(frozen=True)
class Offset:
    """Where something is from the TCP: its position in the TCP's frame (m), the yaw
    between them about the vertical (rad, the nearer of the two symmetric yaws), and
    the height of the TCP above its top face (m)."""

    instance_id: str
    position: np.ndarray
    yaw: float
    above_top: float

    def line(self, label: str, height: str = "above its top") -> str:
        dx, dy, dz = self.position * 1000.0
        return (
            f"{label} dx {dx:+.1f} dy {dy:+.1f} dz {dz:+.1f} mm (TCP frame)  "
            f"yaw {math.degrees(self.yaw):+.1f} deg  {self.above_top * 1000:.0f} mm {height}"
        )


def offset(session, est: ObjectEstimate, world_T_tcp: Matrix, bottom: float = 0.0) -> Offset:
    """``est`` seen from the TCP; ``bottom``: how far below the TCP the hand's lowest
    point is (a held part's bottom), for the height above the top face."""
    pose = session.latched_pose(est)
    tcp_T_object = invert(world_T_tcp) @ pose
    yaw_tcp = math.atan2(world_T_tcp[1, 0], world_T_tcp[0, 0])
    yaw_obj = math.atan2(pose[1, 0], pose[0, 0])
    top = pose[2, 3] + session.objects[est.object_type].dimensions.z
    return Offset(
        est.instance_id,
        tcp_T_object[:3, 3],
        math.remainder(yaw_obj - yaw_tcp, math.pi),
        float(world_T_tcp[2, 3] - bottom - top),
    )


class ObstacleClearance:
    """How close the arm (hand and held part included) is to the cell's obstacles:
    the motion scene of the cell's obstacles alone, rebuilt when the hand takes or
    leaves a part."""

    def __init__(self, collision: RobotCollision, world_T_base: Matrix, obstacles: list[Body]):
        self.collision = collision
        self.world_T_base = world_T_base
        self.obstacles = obstacles
        self._scene: MotionScene | None = None
        self._held: object = ()

    @classmethod
    def of_cell(cls, cell_file: CellFile, cell_dir: Path, robot) -> ObstacleClearance | None:
        """None for a cell without obstacles or without the robot's collision model."""
        obstacles = [b for b in static_bodies(cell_file, cell_dir) if b.kind == "obstacle"]
        if not obstacles or robot.urdf is None:
            return None
        collision = robot_collision(robot, gripper_tool(cell_file))
        return cls(collision, cell_file.robot.base.matrix(), obstacles)

    def __call__(self, session) -> tuple[float, str, str] | None:
        grip = session.grip
        held = None
        if grip is not None:
            est = session.memory.get(grip.instance_id)
            d = session.objects[est.object_type].dimensions
            held = held_body(grip.instance_id, (d.x, d.y, d.z), grip.tcp_T_object)
        if self._scene is None or held != self._held:
            self._scene = MotionScene(self.collision, self.world_T_base, self.obstacles, held=held)
            self._held = held
        return self._scene.clearance(session.cell.arm.state().q)


def guidance(session, clearance: ObstacleClearance | None = None) -> list[str]:
    """The screen's lines on where the hand is (see the module doc); with
    ``clearance``, the nearest obstacle too."""
    tcp = session.cell.arm.tcp_pose()
    lines = [f"fingertips {(tcp[2, 3] - TABLE_Z) * 1000:.0f} mm above the table"]
    nearest = clearance(session) if clearance is not None else None
    if nearest is not None:
        distance, part, obstacle = nearest
        lines.append(f"nearest obstacle: {obstacle} {distance * 1000:.0f} mm from {part}")
    grip = session.grip
    if grip is None:
        est = session.object_in_view()
        if est is not None:
            lines.append(offset(session, est, tcp).line(f"part {est.instance_id}"))
            pre = session.keyframes.get("pre_grasp")
            if (
                pre is not None
                and "grasp" not in session.keyframes
                and session.grasp_object == est.instance_id
            ):
                lines.append(f"  {_off_axis(pre.world_T_tcp, tcp) * 1000:.1f} mm off the "
                             "approach axis of the captured pre-grasp")  # fmt: skip
        return lines
    held = session.memory.get(grip.instance_id)
    target = session.scene.target_under(grip.instance_id)
    if held is not None and target is not None:
        # The held part's bottom below the TCP: its base's height in the TCP's frame.
        bottom = float(tcp[2, 3] - held.pose[2, 3])
        off = offset(session, target, tcp, bottom)
        lines.append(off.line(f"target {target.instance_id}", "below the part"))
    return lines


def _off_axis(pre_grasp: Matrix, tcp: Matrix) -> float:
    """Distance of the TCP from the pre-grasp's approach axis (its z axis), m."""
    axis = pre_grasp[:3, 2]
    d = tcp[:3, 3] - pre_grasp[:3, 3]
    return float(np.linalg.norm(d - (d @ axis) * axis))


def viewer_notes(viewer, clearance: ObstacleClearance | None = None, hz: float = 5.0):
    """A session tick listener keeping the viewer's Teaching panel current (``hz`` of
    cell time): the terminal's figures on where the hand is, and the keyframes missing.
    ``viewer`` needs ``show_notes(title, lines)`` (:class:`pbd.view.server.ViewerServer`)."""
    due = [-math.inf]

    def listener(session) -> None:
        now = session.cell.clock.now()
        if now < due[0]:
            return
        due[0] = now + 1.0 / hz
        missing = session.missing()
        lines = [*guidance(session, clearance),
                 "missing: " + (", ".join(missing) if missing else "none (save)")]  # fmt: skip
        viewer.show_notes("Teaching", lines)

    return listener
