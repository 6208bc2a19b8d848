"""Bounds of the grasp and place frame rules, with their documented defaults.

A file may override any of them in its ``frame_rules`` block (a gripper with
longer fingers allows a longer standoff, a bigger gripper a wider opening).
"""

from __future__ import annotations

from pydantic import Field

from pbd.dsl.geometry_types import Strict


class FrameRules(Strict):
    """Tolerances the compiler checks taught frames against."""

    standoff_min: float = Field(0.01, ge=0, description="pre-grasp/pre-place standoff min, m")
    standoff_max: float = Field(0.30, gt=0, description="pre-grasp/pre-place standoff max, m")
    axis_tolerance: float = Field(
        0.002, gt=0, description="largest distance of a pre-pose from the approach axis, m"
    )
    orientation_tolerance: float = Field(
        0.035, gt=0, description="largest rotation between a pre-pose and its pose, rad"
    )
    retreat_min: float = Field(0.01, ge=0, description="smallest post-grasp/post-place retreat, m")
    width_clearance: float = Field(
        0.002, ge=0, description="opening width beyond the object's width, m"
    )
    gripper_max_width: float = Field(0.08, gt=0, description="largest finger opening, m")
