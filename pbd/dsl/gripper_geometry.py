"""The gripper's shape in a cell file: the boxes the clearance checks move around.

Its own module so that the cell-file model gains one field, not a block of
classes others edit around. The defaults are a Franka Hand's; they must agree
with ``pbd.cell.clearance.FRANKA_HAND`` (a test holds them together).
"""

from __future__ import annotations

from pydantic import Field

from pbd.dsl.geometry_types import Strict


class BoxSize(Strict):
    """Full extents of a box along the TCP frame's axes, m."""

    x: float = Field(gt=0, le=1.0, description="m")
    y: float = Field(gt=0, le=1.0, description="m")
    z: float = Field(gt=0, le=1.0, description="m")


class GripperGeometrySpec(Strict):
    """The gripper as boxes in the TCP frame (z out of the fingers, fingers closing along y).

    The hand body reaches ``hand.z`` from the flange towards the fingers; each
    finger is ``finger.x`` wide, ``finger.y`` thick outward from its pad and
    ``finger.z`` long, and ends ``finger_tip`` beyond the TCP.
    """

    flange_to_tcp: float = Field(0.1034, gt=0, le=1.0, description="flange to TCP along z, m")
    hand: BoxSize = Field(
        default_factory=lambda: BoxSize(x=0.063, y=0.204, z=0.058), description="hand body, m"
    )
    finger: BoxSize = Field(
        default_factory=lambda: BoxSize(x=0.022, y=0.02, z=0.0545), description="one finger, m"
    )
    finger_tip: float = Field(
        0.0095, ge=-0.2, le=0.2, description="fingertips beyond the TCP along z, m"
    )
