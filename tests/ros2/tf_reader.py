"""A TF reader on Cyclone DDS: the latest transform of every child frame.

The rclpy wheels have no ``tf2_msgs``, so the frames' content is read here (with
pbd's message types); rclpy checks the names, types and QoS (docs/ros2.md).
"""

from __future__ import annotations

import threading

import numpy as np

from pbd.ros2.msgs import TFMessage, matrix_of_transform
from pbd.ros2.node import Node
from pbd.ros2.qos import tf_static


class TfReader:
    """The latest transform of every child frame on /tf and /tf_static."""

    def __init__(self, node: Node) -> None:
        self.frames: dict[str, tuple[str, np.ndarray]] = {}
        self.static: dict[str, tuple[str, np.ndarray]] = {}
        self._lock = threading.Lock()
        node.subscription("/tf", TFMessage, lambda m: self._take(m, self.frames), qos=None)
        node.subscription(
            "/tf_static", TFMessage, lambda m: self._take(m, self.static), tf_static()
        )

    def _take(self, msg: TFMessage, into: dict) -> None:
        with self._lock:
            for t in msg.transforms:
                into[t.child_frame_id] = (t.header.frame_id, matrix_of_transform(t.transform))

    def snapshot(self) -> dict[str, tuple[str, np.ndarray]]:
        """A copy of the dynamic frames now."""
        with self._lock:
            return dict(self.frames)
