"""Poses as they are written in files: explicit frame, metres, named quaternion.

A bare ``[x, y, z, w]`` array is ambiguous (some tools write ``w`` first), so
quaternions have named fields and must be unit within a tolerance: a typo in
a quaternion is caught, never silently normalised away.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from pbd import geometry

QUATERNION_TOLERANCE = 1e-3
"""Largest accepted deviation of a quaternion's norm from 1."""

FRAME_PATTERN = r"^(\$[A-Za-z_][A-Za-z0-9_]*|[A-Za-z_][A-Za-z0-9_\-]*(#[0-9]+)?)$"


class Strict(BaseModel):
    """Base of every file model: unknown fields are errors, not silently dropped.

    Strict types too, as the JSON Schema says: ``"0.5"`` or ``true`` is not a number.
    """

    model_config = ConfigDict(extra="forbid", populate_by_name=True, strict=True)


class Vector3(Strict):
    """A position or offset in metres."""

    x: float = Field(description="metres")
    y: float = Field(description="metres")
    z: float = Field(description="metres")

    def array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])


class Quaternion(Strict):
    """A unit quaternion with named fields (Hamilton convention, REP-103)."""

    x: float
    y: float
    z: float
    w: float

    @model_validator(mode="after")
    def _unit(self) -> Quaternion:
        norm = math.hypot(self.x, self.y, self.z, self.w)  # no overflow on huge inputs
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise ValueError(
                f"quaternion must be unit length within {QUATERNION_TOLERANCE}; "
                f"found norm {norm:.6g}"
            )
        return self

    def matrix(self) -> np.ndarray:
        return geometry.quat_to_matrix(self.x, self.y, self.z, self.w)


IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


class Point(Strict):
    """A position in a named frame (``world``, ``base``, ``tcp`` or an object)."""

    frame: str = Field(pattern=FRAME_PATTERN, description="frame the position is written in")
    position: Vector3


class Pose(Strict):
    """A 6D pose in a named frame: position in metres, orientation as a unit quaternion."""

    frame: str = Field(
        pattern=FRAME_PATTERN,
        description=(
            "frame the pose is written in: world, base, tcp, an object reference, or "
            "'object' / 'target' inside taught primitive parameters"
        ),
    )
    position: Vector3
    orientation: Quaternion

    def matrix(self) -> np.ndarray:
        """``frame_T_pose`` as a 4x4 homogeneous matrix."""
        return geometry.transform(self.orientation.matrix(), self.position.array())

    @classmethod
    def from_matrix(cls, frame: str, pose: np.ndarray) -> Pose:
        """The file form of a 4x4 pose (used by the recorder and the frame editor)."""
        x, y, z, w = geometry.matrix_to_quat(pose[:3, :3])
        p = pose[:3, 3]
        return cls(
            frame=frame,
            position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=Quaternion(x=x, y=y, z=z, w=w),
        )
