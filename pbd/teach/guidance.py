"""What the teach screen tells the operator about where the hand is, in figures.

A name and a distance say nothing about whether the fingers will close around the
part: the operator needs the part's offset and yaw from the TCP, how high the
fingertips are above the table and the part, and while carrying the same of the
target below. :func:`guidance` computes them from the session (pure: the terminal
and the tests read the same lines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pbd.cell.interfaces import TABLE_Z
from pbd.geometry import Matrix, invert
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


def guidance(session) -> list[str]:
    """The screen's lines on where the hand is (see the module doc)."""
    tcp = session.cell.arm.tcp_pose()
    lines = [f"fingertips {(tcp[2, 3] - TABLE_Z) * 1000:.0f} mm above the table"]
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
