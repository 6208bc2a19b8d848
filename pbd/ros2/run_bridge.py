"""A run as ROS 2 topics: joint states, TF, the scene memory, events and the tree.

``pbd run --ros2`` publishes (the table with QoS and frames is in docs/ros2.md):

- ``/joint_states`` (sensor_msgs/JointState): the arm; not on the ``ros2`` backend,
  whose robot's joint_state_broadcaster publishes it already;
- ``/tf`` (tf2_msgs/TFMessage): the robot's links from its base link, and every
  object instance the scene memory holds (``world`` -> the instance id);
- ``/tf_static`` (latched): ``world`` -> the robot's base link, the camera mount's
  frame -> ``camera_optical_frame``;
- ``/pbd/objects`` (std_msgs/String, JSON, latched): the instances with confidence,
  held, lost and last seen, whenever that changes;
- ``/pbd/events`` (std_msgs/String, JSON): every run event;
- ``/pbd/tree`` (std_msgs/String, latched): the tree with each node's status.

The bridge knows the run only through :class:`RunView` (the engine satisfies it), so
this package stays free of the task language and the tree. Stamps are the ROS clock
of this machine (wall time), as ROS tools expect.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, is_dataclass
from typing import Any, Protocol

import numpy as np

from pbd.geometry import Matrix
from pbd.ros2 import qos
from pbd.ros2.msgs import (
    Header,
    JointState,
    String,
    TFMessage,
    TransformStamped,
    time_of,
    transform_of_matrix,
)
from pbd.ros2.node import Node

WORLD = "world"
OBJECT_REFRESH_S = 1.0
"""An object frame that did not move is republished this often (s of the ROS clock)."""
CAMERA_FRAME = "camera_optical_frame"

Stamp = Callable[[], float]


class _Estimate(Protocol):
    instance_id: str
    object_type: str
    pose: np.ndarray
    confidence: float
    last_seen: float
    held: bool
    lost: bool


class RunView(Protocol):
    """What the bridge reads of a run (``pbd.bt.engine.Engine`` has all of it)."""

    cell: Any
    memory: Any

    def subscribe(self, listener: Callable[[Any], None]) -> None: ...

    def ascii_tree(self) -> str: ...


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


def _json_safe(value: Any) -> Any:
    if is_dataclass(value) and not isinstance(value, type):
        return _json_safe(asdict(value))
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


class RunBridge:
    """Publishes one run; call :meth:`update` after each tick (the CLI does)."""

    def __init__(
        self,
        node: Node,
        run: RunView,
        *,
        joint_states: bool = True,
        stamp: Stamp = time.time,
    ) -> None:
        self.node = node
        self.run = run
        self.stamp = stamp
        cell = run.cell
        self.robot = cell.robot
        self.tf = TfBroadcaster(node)
        self._joints = node.publisher("/joint_states", JointState) if joint_states else None
        self._objects = node.publisher("/pbd/objects", String, qos.latched())
        self._events = node.publisher("/pbd/events", String, qos.default(100))
        self._tree = node.publisher("/pbd/tree", String, qos.latched())
        self._last_tree = ""
        self._last_objects = ""
        self._sent: dict[str, tuple[float, Matrix]] = {}
        links = self.robot.link_poses(self.robot.home)
        self.base_link = next(iter(links))
        t = stamp()
        mount = cell.camera.mount
        self.tf.send_static(
            [
                stamped(WORLD, self.base_link, cell.arm.world_T_base, t),
                stamped(mount.frame, CAMERA_FRAME, mount.frame_T_camera, t),
            ]
        )
        run.subscribe(self._on_event)

    def _object_due(self, instance_id: str, pose: Matrix, t: float) -> bool:
        """Whether an object's frame goes out this tick: it moved, or a second passed
        (tf2 buffers keep 10 s; serialising unchanged frames costs ~0.2 ms each)."""
        last = self._sent.get(instance_id)
        if last is not None and t - last[0] < OBJECT_REFRESH_S and np.array_equal(last[1], pose):
            return False
        self._sent[instance_id] = (t, pose.copy())
        return True

    # -- events -------------------------------------------------------------------------
    def event_subscribers(self) -> int:
        """Subscriptions matched with ``/pbd/events`` so far (events published before a
        reader matches are not kept for it: the topic is not latched)."""
        return self._events.subscribers()

    def _on_event(self, event: Any) -> None:
        self._events.publish(String(json.dumps(_json_safe(event))))

    # -- per tick -----------------------------------------------------------------------
    def update(self) -> None:
        """Joint states, TF, the objects (when changed) and the tree (when changed)."""
        t = self.stamp()
        state = self.run.cell.arm.state()
        if self._joints is not None:
            self._joints.publish(
                JointState(
                    Header(time_of(t), ""),
                    list(self.robot.joint_names),
                    [float(v) for v in state.q],
                    [float(v) for v in state.dq],
                    [],
                )
            )
        links = self.robot.link_poses(state.q)
        base = self.base_link
        frames = [stamped(base, n, m, t) for n, m in links.items() if n != base]
        estimates: list[_Estimate] = list(self.run.memory.instances())
        frames += [
            stamped(WORLD, e.instance_id, e.pose, t)
            for e in estimates
            if not e.lost and self._object_due(e.instance_id, e.pose, t)
        ]
        self.tf.send(frames)
        objects = json.dumps(
            [
                {
                    "instance": e.instance_id,
                    "type": e.object_type,
                    "frame": e.instance_id,
                    "confidence": float(e.confidence),
                    "held": bool(e.held),
                    "lost": bool(e.lost),
                    "last_seen": _json_safe(float(e.last_seen)),
                }
                for e in estimates
            ]
        )
        if objects != self._last_objects:
            self._last_objects = objects
            self._objects.publish(String(objects))
        tree = self.run.ascii_tree()
        if tree != self._last_tree:
            self._last_tree = tree
            self._tree.publish(String(tree))
