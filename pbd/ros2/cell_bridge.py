"""What a run and a teach session both publish on ROS 2 (the table is in docs/ros2.md).

- ``/joint_states`` (sensor_msgs/JointState): the arm; not on the ``ros2`` backend,
  whose robot's joint_state_broadcaster publishes it already;
- ``/tf`` (tf2_msgs/TFMessage): the robot's links (and its flange and TCP frames) from
  its base link, every object instance the scene memory holds (``world`` -> the
  instance id), and the taught frames of the current step (``world`` ->
  ``taught/<name>``);
- ``/tf_static`` (latched): ``world`` -> the robot's base link, the camera mount's
  frame -> ``camera_optical_frame``, ``world`` -> ``obstacle/<name>`` for each static
  obstacle;
- ``/pbd/obstacles`` (visualization_msgs/MarkerArray, latched): the static obstacles
  as RViz and Foxglove draw them (a cube, a cylinder, a mesh by ``file://`` URI);
- ``/pbd/objects`` (std_msgs/String, JSON, latched): the instances with confidence,
  held, lost and last seen, whenever that changes;
- ``/pbd/events`` (std_msgs/String, JSON): what the run or the session tells.

:class:`CellBridge` reads the cell and the scene memory through duck-typed objects
(``pbd.cell.interfaces.Cell``, ``pbd.perception.scene_memory.SceneMemory``), so this
package stays free of the cell package, the task language and the tree. Stamps are
the ROS clock of this machine (wall time), as ROS tools expect.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from pbd.geometry import Matrix
from pbd.motion.shapes import Box, Cylinder
from pbd.ros2 import qos
from pbd.ros2.msgs import (
    ColorRGBA,
    Header,
    JointState,
    Marker,
    MarkerArray,
    PointCloud2,
    PointField,
    String,
    Vector3,
    pose_of_matrix,
    time_of,
)
from pbd.ros2.node import Node
from pbd.ros2.tf import (
    CAMERA_FRAME,
    OBSTACLE_PREFIX,
    TAUGHT_PREFIX,
    WORLD,
    Stamp,
    TfBroadcaster,
    Throttle,
    stamped,
)

if TYPE_CHECKING:
    from pbd.motion.scene import Body

Cloud = tuple[float, np.ndarray, np.ndarray]
"""A depth frame's points: (stamp, world points (N, 3), grey (N,))."""
CLOUD_PERIOD_S = 0.5
"""Seconds between point clouds published (a 640x480 cloud at stride 4 is 300 kB)."""
FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32
OBSTACLE_NS = "obstacles"
"""The markers' namespace on ``/pbd/obstacles`` (an RViz Marker display lists it)."""
OBSTACLE_COLOR = ColorRGBA(0.59, 0.62, 0.67, 0.45)
"""The viewer's obstacle colour (``pbd.view.scene.OBSTACLE_RGB``), see-through alike."""


class _Estimate(Protocol):
    instance_id: str
    object_type: str
    pose: np.ndarray
    confidence: float
    last_seen: float
    held: bool
    lost: bool


def obstacle_markers(obstacles: Sequence[Body], t: float) -> MarkerArray:
    """The obstacles as one marker each, in ``world``, after a DELETEALL (a latched array
    replaces what an earlier run showed, even with fewer obstacles).

    Scales are RViz's: a cube's full lengths, a cylinder's diameter twice and its length,
    a mesh's per-axis scale. A mesh is named by a ``file://`` URI: RViz and Foxglove on
    this machine (or one sharing the path) load it.
    """
    header = Header(time_of(t), WORLD)
    markers = [Marker(header=header, ns=OBSTACLE_NS, action=Marker.DELETEALL)]
    for i, body in enumerate(obstacles):
        shape = body.shape
        marker = Marker(header=header, ns=OBSTACLE_NS, id=i, action=Marker.ADD,
                        pose=pose_of_matrix(np.asarray(body.pose, dtype=float)),
                        color=OBSTACLE_COLOR, text=body.name)  # fmt: skip
        if isinstance(shape, Box):
            marker.type, marker.scale = Marker.CUBE, Vector3(*map(float, shape.size))
        elif isinstance(shape, Cylinder):
            d = 2.0 * float(shape.radius)
            marker.type, marker.scale = Marker.CYLINDER, Vector3(d, d, float(shape.length))
        else:
            marker.type, marker.scale = Marker.MESH_RESOURCE, Vector3(*map(float, shape.scale))
            marker.mesh_resource = Path(shape.path).resolve().as_uri()
        markers.append(marker)
    return MarkerArray(markers)


def json_safe(value: Any) -> Any:
    """``value`` as JSON can hold it: dataclasses as objects, arrays as lists, NaN as null."""
    if is_dataclass(value) and not isinstance(value, type):
        return json_safe(asdict(value))
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


class CellBridge:
    """Publishes a cell, its scene memory and the taught frames; :meth:`update` once a tick."""

    def __init__(
        self,
        node: Node,
        cell: Any,
        memory: Any,
        *,
        joint_states: bool = True,
        stamp: Stamp = time.time,
        obstacles: Sequence[Body] = (),
        cloud: Callable[[], Cloud | None] | None = None,
    ) -> None:
        """``obstacles``: the static bodies of the cell's scene model (``pose`` in world),
        published once as static frames and markers: they never move. Only bodies of
        kind ``obstacle`` are (the table and the objects are not obstacles here).
        ``cloud``: the latest depth frame's points, ``(stamp, points (N, 3) in world,
        grey (N,))``, published on ``/pbd/camera/points`` when a new one comes (at most
        every ``CLOUD_PERIOD_S``)."""
        obstacles = [b for b in obstacles if b.kind == "obstacle"]
        self.node = node
        self.cell = cell
        self.memory = memory
        self.stamp = stamp
        self.robot = cell.robot
        self.tf = TfBroadcaster(node)
        self._joints = node.publisher("/joint_states", JointState) if joint_states else None
        self._objects = node.publisher("/pbd/objects", String, qos.latched())
        self._events = node.publisher("/pbd/events", String, qos.default(100))
        self._obstacles = node.publisher("/pbd/obstacles", MarkerArray, qos.latched())
        self._last_objects = ""
        self._throttle = Throttle()
        links = self.robot.link_poses(self.robot.home)
        self.base_link = next(iter(links))
        self.model_frames = [
            f for f in dict.fromkeys((self.robot.flange_frame, self.robot.tcp_frame))
            if f not in links
        ]  # fmt: skip
        """The robot model's frames that are no URDF link (``tool``, ``tcp`` on a built-in
        robot): the camera hangs from the flange frame, and the TCP is what is taught."""
        t = stamp()
        mount = cell.camera.mount
        self.tf.send_static(
            [
                stamped(WORLD, self.base_link, cell.arm.world_T_base, t),
                stamped(mount.frame, CAMERA_FRAME, mount.frame_T_camera, t),
                *(stamped(WORLD, OBSTACLE_PREFIX + b.name, b.pose, t) for b in obstacles),
            ]
        )
        self._obstacles.publish(obstacle_markers(obstacles, t))
        self._cloud = cloud
        self._points = node.publisher("/pbd/camera/points", PointCloud2) if cloud else None
        self._last_cloud = -math.inf

    # -- events -------------------------------------------------------------------------
    def event_subscribers(self) -> int:
        """Subscriptions matched with ``/pbd/events`` so far (events published before a
        reader matches are not kept for it: the topic is not latched)."""
        return self._events.subscribers()

    def publish_event(self, event: Any) -> None:
        """One event on ``/pbd/events``, as JSON (see :func:`json_safe`)."""
        self._events.publish(String(json.dumps(json_safe(event))))

    # -- per tick -----------------------------------------------------------------------
    def update(self, taught: Mapping[str, Matrix] | None = None) -> None:
        """Joint states, TF (links, objects, ``taught`` frames in world), and the objects
        when they changed."""
        t = self.stamp()
        state = self.cell.arm.state()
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
        links.update({f: self.robot.frame_pose(state.q, f) for f in self.model_frames})
        base = self.base_link
        frames = [stamped(base, n, m, t) for n, m in links.items() if n != base]
        estimates: list[_Estimate] = list(self.memory.instances())
        due = self._throttle.due
        frames += [
            stamped(WORLD, e.instance_id, e.pose, t)
            for e in estimates
            if not e.lost and due(e.instance_id, e.pose, t)
        ]
        named = {TAUGHT_PREFIX + name: pose for name, pose in (taught or {}).items()}
        frames += [stamped(WORLD, f, pose, t) for f, pose in named.items() if due(f, pose, t)]
        self.tf.send(frames)
        self._publish_objects(estimates)
        self._publish_cloud()

    def _publish_cloud(self) -> None:
        latest = self._cloud() if self._cloud is not None else None
        if latest is None or self._points is None or latest[0] < self._last_cloud + CLOUD_PERIOD_S:
            return
        stamp, points, grey = latest
        self._last_cloud = stamp
        data = np.column_stack((points, grey)).astype("<f4")
        names = ("x", "y", "z", "intensity")
        fields = [PointField(n, 4 * k, FLOAT32, 1) for k, n in enumerate(names)]
        header = Header(time_of(stamp), WORLD)
        message = PointCloud2(header, 1, len(data), fields, False, 16, 16 * len(data))
        message.data, message.is_dense = data.tobytes(), True
        self._points.publish(message)

    def _publish_objects(self, estimates: list[_Estimate]) -> None:
        objects = json.dumps(
            [
                {
                    "instance": e.instance_id,
                    "type": e.object_type,
                    "frame": e.instance_id,
                    "confidence": float(e.confidence),
                    "held": bool(e.held),
                    "lost": bool(e.lost),
                    "last_seen": json_safe(float(e.last_seen)),
                }
                for e in estimates
            ]
        )
        if objects != self._last_objects:
            self._last_objects = objects
            self._objects.publish(String(objects))
