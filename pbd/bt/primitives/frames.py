"""Resolving the frames steps are written in into world poses, when a step starts."""

from __future__ import annotations

import numpy as np

from pbd.bt.context import RunContext
from pbd.bt.primitives.base import StepFailure
from pbd.dsl.geometry_types import Point, Pose


def frame_to_world(ctx: RunContext, frame: str) -> np.ndarray:
    """world_T_frame of a named frame: world, base, tcp, flange or an object."""
    arm = ctx.cell.arm
    if frame == "world":
        return np.eye(4)
    if frame == "base":
        return arm.world_T_base
    if frame == "tcp":
        return arm.tcp_pose()
    if frame == "flange":
        return arm.frame_pose(arm.model.flange_frame)
    estimate = ctx.estimate(frame)
    if estimate is None:
        raise StepFailure(f"object {frame!r} is not in the scene memory (Perceive it first)")
    return estimate.pose


def pose_to_world(ctx: RunContext, pose: Pose) -> np.ndarray:
    return frame_to_world(ctx, pose.frame) @ pose.matrix()


def point_to_world(ctx: RunContext, point: Point) -> np.ndarray:
    return (frame_to_world(ctx, point.frame) @ np.append(point.position.array(), 1.0))[:3]
