"""A handheld controller or headset as ROS 2 topics: the teach input source ``ros2:NS``.

``NS/pose`` (``geometry_msgs/PoseStamped``) is the controller's pose in its
tracking frame; ``NS/joy`` (``sensor_msgs/Joy``) its buttons: button 0 is the
clutch (held = engaged), buttons 1.. are :data:`JOY_BUTTONS` in order, and a
press is a rising edge (0 -> 1), reported once. :meth:`HandheldSource.read` has
the shape of every teach source (``pbd.teach.sources.TeleopSource``): the newest
pose since the last read (None when none arrived, so the input timeout holds the
arm), the buttons pressed since, the clutch, the pose's stamp.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from pbd.geometry import Matrix
from pbd.ros2 import qos
from pbd.ros2.msgs import Joy, PoseStamped, matrix_of_pose, seconds
from pbd.ros2.node import Node

JOY_BUTTONS = ("keyframe", "close", "open", "perceive", "save", "register_point")
"""Joy buttons 1.. in the teach vocabulary (``pbd.teach.buttons``); button 0 is the clutch."""


@dataclass(frozen=True)
class HandheldSample:
    """One reading (the fields of ``pbd.teach.sources.TeleopSample``)."""

    pose: Matrix
    buttons: frozenset[str]
    engaged: bool
    stamp: float


class HandheldSource:
    """Teleoperation input from ``NS/pose`` and ``NS/joy``."""

    def __init__(self, node: Node, namespace: str) -> None:
        ns = namespace.rstrip("/") or "/"
        self.pose_topic = f"{ns}/pose"
        self.joy_topic = f"{ns}/joy"
        self._lock = threading.Lock()
        self._pose: tuple[Matrix, float] | None = None
        self._pressed: set[str] = set()
        self._held: list[int] = []
        self._engaged = False
        self.dropped = 0
        """Messages refused (an unnormalised quaternion)."""
        node.subscription(self.pose_topic, PoseStamped, self._on_pose, qos.sensor_data(10))
        node.subscription(self.joy_topic, Joy, self._on_joy, qos.default(50))

    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            pose = matrix_of_pose(msg.pose)
        except ValueError:
            self.dropped += 1
            return
        with self._lock:
            self._pose = (pose, seconds(msg.header.stamp))

    def _on_joy(self, msg: Joy) -> None:
        buttons = [int(b) for b in msg.buttons]
        with self._lock:
            self._engaged = bool(buttons[:1] and buttons[0])
            for i, name in enumerate(JOY_BUTTONS, start=1):
                now = i < len(buttons) and buttons[i] != 0
                before = i < len(self._held) and self._held[i] != 0
                if now and not before:
                    self._pressed.add(name)
            self._held = buttons

    def read(self) -> HandheldSample | None:
        with self._lock:
            latest, self._pose = self._pose, None
            if latest is None:
                return None
            buttons, self._pressed = frozenset(self._pressed), set()
            engaged = self._engaged
        return HandheldSample(latest[0], buttons, engaged, latest[1])
