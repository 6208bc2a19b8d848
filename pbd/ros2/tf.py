"""TF for ROS 2: ``/tf`` and ``/tf_static`` with tf2's QoS, and pbd's frame names.

Frames (REP-103, docs/ros2.md): ``world`` is the cell's world frame; the robot's
links keep their URDF names; ``camera_optical_frame`` hangs from the camera mount's
frame; every object instance is a frame named by its instance id
(``wafer_tray#1``); the taught frames of the current step are ``taught/<name>``;
each static obstacle of the cell is ``obstacle/<name>`` (static, in ``world``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from pbd.geometry import Matrix
from pbd.ros2 import qos
from pbd.ros2.msgs import Header, TFMessage, TransformStamped, time_of, transform_of_matrix
from pbd.ros2.node import Node

WORLD = "world"
CAMERA_FRAME = "camera_optical_frame"
TAUGHT_PREFIX = "taught/"
"""Child frame ids of the taught frames: ``taught/pre_grasp``, ``taught/object``, ..."""
OBSTACLE_PREFIX = "obstacle/"
"""Child frame ids of the static obstacles: ``obstacle/wall``; the frame is the shape's
pose (a box's or a cylinder's centre, a mesh's origin), as MoveIt's collision objects."""
REFRESH_S = 1.0
"""A frame that did not move is republished this often (s of the ROS clock)."""

Stamp = Callable[[], float]


def stamped(parent: str, child: str, m: Matrix, t: float) -> TransformStamped:
    return TransformStamped(Header(time_of(t), parent), child, transform_of_matrix(m))


class TfBroadcaster:
    """``/tf`` and ``/tf_static`` with tf2's QoS."""

    def __init__(self, node: Node) -> None:
        self._tf = node.publisher("/tf", TFMessage, qos.tf())
        self._static = node.publisher("/tf_static", TFMessage, qos.tf_static())
        self._latched: dict[str, TransformStamped] = {}

    def send(self, transforms: Iterable[TransformStamped]) -> None:
        batch = list(transforms)
        if batch:
            self._tf.publish(TFMessage(batch))

    def send_static(self, transforms: Iterable[TransformStamped]) -> None:
        """Static frames: one latched message holds them all (late joiners get every one)."""
        for t in transforms:
            self._latched[t.child_frame_id] = t
        self._static.publish(TFMessage(list(self._latched.values())))

    def subscribers(self) -> int:
        """Subscriptions matched with ``/tf`` so far (what goes out before, they miss)."""
        return self._tf.subscribers()


class Throttle:
    """Which frames go out this tick: those that moved, and the others once a
    :data:`REFRESH_S` (tf2 buffers keep 10 s; serialising an unchanged frame costs
    ~0.2 ms)."""

    def __init__(self) -> None:
        self._sent: dict[str, tuple[float, Matrix]] = {}

    def due(self, frame: str, pose: Matrix, t: float) -> bool:
        last = self._sent.get(frame)
        if last is not None and t - last[0] < REFRESH_S and np.array_equal(last[1], pose):
            return False
        self._sent[frame] = (t, pose.copy())
        return True
