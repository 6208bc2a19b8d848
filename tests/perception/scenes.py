"""Scene helpers for the perception tests: tagged boxes and a camera looking down."""

from __future__ import annotations

import numpy as np

from pbd.geometry import axis_angle, transform
from pbd.perception import SimObject, TagFace, TagMount

TAG = 0.04
BOX = (0.05, 0.05, 0.03)
TOP = transform(None, (0.0, 0.0, BOX[2]))  # object_T_tag of a tag on the box's top face


def look_down(x: float, y: float, height: float, tilt_axis=(1.0, 0.0, 0.0), tilt=0.0):
    """Camera pose ``height`` above (x, y), optical axis pointing down (optionally tilted)."""
    return transform(axis_angle(tilt_axis, tilt) @ axis_angle([1.0, 0.0, 0.0], np.pi),
                     (x, y, height))


def box(tag_id: int, x: float, y: float, yaw: float = 0.0) -> SimObject:
    return SimObject(BOX, transform(axis_angle([0, 0, 1], yaw), (x, y, 0.0)),
                     [TagFace(tag_id, TAG, TOP)])


def mount(tag_id: int, instance: str, object_type: str = "tray") -> TagMount:
    return TagMount(tag_id, TAG, instance, object_type, TOP)
