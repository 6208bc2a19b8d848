"""Recording a demonstration (or a run) as a rosbag2 MCAP file that ROS 2 tools open.

Streams (topic: type, rate), every one CDR with a ROS 2 ``.msg`` schema and
its QoS (:mod:`pbd.teach.ros2_msgs`):

- ``/joint_states``: ``sensor_msgs/msg/JointState``, every tick;
- ``/tcp_pose``: ``geometry_msgs/msg/PoseStamped`` (frame ``world``), every tick;
- ``/tf``: ``tf2_msgs/msg/TFMessage``: world -> ``tcp`` every tick, world ->
  ``camera_optical`` with each image, world -> ``TYPE#TAG`` of each detection;
- ``/tf_static``: ``tf2_msgs/msg/TFMessage``, once: world -> ``base`` (the robot's base);
- ``/gripper/joint_states``: ``sensor_msgs/msg/JointState`` (``finger_opening``:
  position m, effort N), ``gripper_hz``;
- ``/tactile/pressure``: ``sensor_msgs/msg/FluidPressure`` (Pa), every reading
  the session takes (from a close until its pressure window ends);
- ``/detections``: ``vision_msgs/msg/Detection3DArray`` (class = object type,
  id = instance, box = the type's dimensions), at each perception cycle;
- ``/camera/image/compressed`` + ``/camera/camera_info``:
  ``sensor_msgs/msg/CompressedImage`` (JPEG) + ``sensor_msgs/msg/CameraInfo``,
  each frame perception took; from a camera with depth, also ``/camera/depth/points``:
  ``sensor_msgs/msg/PointCloud2`` in the world (x, y, z, intensity float32), every
  4th pixel;
- ``/teach/keyframes``: ``pbd_msgs/msg/Keyframe``, when captured;
- ``/teach/events`` (``/task/events`` for a run): ``pbd_msgs/msg/Event``.

The files the recording is of (cell file, object library, task) are MCAP
attachments, and the ``pbd`` metadata record says what was recorded. Log
times are the wall time of the start plus the cell's time. The file is
kill -9 safe (:mod:`pbd.teach.rosbag`).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from pbd import geometry
from pbd.perception.depth import frame_cloud
from pbd.teach import ros2_msgs as M
from pbd.teach.rosbag import Rosbag2Writer

log = logging.getLogger(__name__)
FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32

JPEG_QUALITY = 85
WORLD, TCP, CAMERA, BASE = "world", "tcp", "camera_optical", "base"


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def _quat(m) -> dict:
    x, y, z, w = geometry.matrix_to_quat(np.asarray(m)[:3, :3])
    return {"x": x, "y": y, "z": z, "w": w}


def _point(m) -> dict:
    return {"x": float(m[0, 3]), "y": float(m[1, 3]), "z": float(m[2, 3])}


def _pose(m) -> dict:
    return {"position": _point(m), "orientation": _quat(m)}


class Recorder:
    """Writes one recording; attach it to a session, or call the ``write_*`` methods.

    ``epoch_ns`` is the wall time the cell's time 0 maps to (log times are
    ``epoch_ns + cell seconds``); ``wall`` paces the flushes. ``files`` are
    attached (the cell file, the object library...).
    """

    def __init__(
        self,
        path: Path,
        *,
        metadata: dict[str, str] | None = None,
        files: Iterable[Path] = (),
        flush_every: float = 0.5,
        gripper_hz: float = 20.0,
        camera_hz: float | None = None,
        epoch_ns: int | None = None,
        wall: Callable[[], float] = time.monotonic,
        library: str = "pbd-teach",
    ) -> None:
        self.path = path
        self.bag = Rosbag2Writer(path, library=library, flush_every=flush_every, wall=wall)
        self.gripper_period = 1.0 / gripper_hz
        if camera_hz is not None and camera_hz < 0:
            raise ValueError(f"camera_hz must be 0 (no frames) or positive, got {camera_hz}")
        self.camera_hz = camera_hz
        """Camera frames recorded per second (None: every frame the session takes, 5 Hz;
        0: none, the detections and the camera's pose still are)."""
        self._next_camera = 0.0
        self.epoch_ns = time.time_ns() if epoch_ns is None else epoch_ns
        self._next_gripper = 0.0
        self._seen_frame: object = None
        if metadata:
            self.bag.metadata("pbd", dict(metadata))
        for f in files:
            media = "application/json" if f.suffix == ".json" else "application/octet-stream"
            self.bag.attach(f.name, media, f.read_bytes(), self.epoch_ns)

    @property
    def counts(self) -> dict[str, int]:
        return self.bag.counts

    @property
    def closed(self) -> bool:
        return self.bag.closed

    # ------------------------------------------------------------------ plumbing
    def _ns(self, t: float) -> int:
        return self.epoch_ns + round(t * 1e9)

    def _header(self, t: float, frame: str) -> dict:
        return {"stamp": _stamp(self._ns(t)), "frame_id": frame}

    def _write(
        self, topic: str, msgdef: tuple[str, str], t: float, msg: dict, qos: str = M.STREAM_QOS
    ) -> None:
        self.bag.write(topic, msgdef, qos, self._ns(t), msg)

    def _transform(self, t: float, parent: str, child: str, m) -> dict:
        return {
            "header": self._header(t, parent),
            "child_frame_id": child,
            "transform": {"translation": _point(m), "rotation": _quat(m)},
        }

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (survives kill -9)."""
        self.bag.flush()

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        self.bag.close()

    # ------------------------------------------------------------------ streams
    def write_joints(self, t: float, names: list[str], q, qdot) -> None:
        self._write(
            "/joint_states",
            M.JOINT_STATE,
            t,
            {
                "header": self._header(t, ""),
                "name": names,
                "position": [float(v) for v in q],
                "velocity": [float(v) for v in qdot],
                "effort": [],
            },
        )

    def write_tcp(self, t: float, world_T_tcp) -> None:
        """The TCP as a pose (``/tcp_pose``) and as a frame (``/tf``: world -> tcp)."""
        self._write(
            "/tcp_pose",
            M.POSE_STAMPED,
            t,
            {"header": self._header(t, WORLD), "pose": _pose(world_T_tcp)},
        )
        self.write_tf(t, [(WORLD, TCP, world_T_tcp)])

    def write_tf(
        self, t: float, frames: list[tuple[str, str, Any]], *, static: bool = False
    ) -> None:
        """Frames (parent, child, parent_T_child) on ``/tf`` or ``/tf_static``."""
        msg = {"transforms": [self._transform(t, p, c, m) for p, c, m in frames]}
        if static:
            self._write("/tf_static", M.TF_MESSAGE, t, msg, M.LATCHED_QOS)
        else:
            self._write("/tf", M.TF_MESSAGE, t, msg)

    def write_gripper(self, t: float, width: float, force: float) -> None:
        self._write(
            "/gripper/joint_states",
            M.JOINT_STATE,
            t,
            {
                "header": self._header(t, ""),
                "name": ["finger_opening"],
                "position": [float(width)],
                "velocity": [],
                "effort": [float(force)],
            },
        )

    def write_pressure(self, t: float, pascal: float) -> None:
        self._write(
            "/tactile/pressure",
            M.FLUID_PRESSURE,
            t,
            {
                "header": self._header(t, "tactile"),
                "fluid_pressure": float(pascal),
                "variance": 0.0,
            },
        )

    def write_detections(
        self, t: float, observations, sizes: dict[str, tuple[float, float, float]]
    ) -> None:
        """What perception saw: ``/detections`` and each instance's frame on ``/tf``."""
        detections = []
        for o in observations:
            sx, sy, sz = sizes.get(o.object_type, (0.0, 0.0, 0.0))
            centre = o.pose @ geometry.transform(None, (0.0, 0.0, sz / 2.0))
            detections.append(
                {
                    "header": self._header(o.stamp, WORLD),
                    "results": [
                        {
                            "hypothesis": {"class_id": o.object_type, "score": 1.0},
                            "pose": {"pose": _pose(o.pose), "covariance": [0.0] * 36},
                        }
                    ],
                    "bbox": {"center": _pose(centre), "size": {"x": sx, "y": sy, "z": sz}},
                    "id": o.instance_id,
                }
            )
        self._write(
            "/detections",
            M.DETECTION3D_ARRAY,
            t,
            {"header": self._header(t, WORLD), "detections": detections},
        )
        if observations:
            self.write_tf(t, [(WORLD, o.instance_id, o.pose) for o in observations])

    def write_points(self, frame, model) -> None:
        """A depth frame's points in the world (x, y, z and the grey as intensity,
        float32): ``/camera/depth/points``, a ``sensor_msgs/PointCloud2``."""
        cloud = frame_cloud(frame, model)
        if cloud is None:
            return
        data = np.column_stack((cloud.points, cloud.grey)).astype("<f4")
        fields = [
            {"name": name, "offset": 4 * k, "datatype": FLOAT32, "count": 1}
            for k, name in enumerate(("x", "y", "z", "intensity"))
        ]
        self._write(
            "/camera/depth/points",
            M.POINT_CLOUD2,
            frame.stamp,
            {
                "header": self._header(frame.stamp, WORLD),
                "height": 1,
                "width": len(data),
                "fields": fields,
                "is_bigendian": False,
                "point_step": 16,
                "row_step": 16 * len(data),
                "data": data.tobytes(),
                "is_dense": True,
            },
        )

    def write_camera(self, frame, model) -> None:
        """One camera frame: JPEG image, its intrinsics, and where the camera was."""
        t = frame.stamp
        ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            log.warning("camera frame at %.3f s could not be encoded", t)
            return
        header = self._header(t, CAMERA)
        self._write(
            "/camera/image/compressed",
            M.COMPRESSED_IMAGE,
            t,
            {"header": header, "format": "jpeg", "data": jpeg.tobytes()},
        )
        k = [model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0]
        d = [float(v) for v in model.distortion]
        self._write(
            "/camera/camera_info",
            M.CAMERA_INFO,
            t,
            {
                "header": header,
                "height": model.height,
                "width": model.width,
                "distortion_model": "plumb_bob" if len(d) in (0, 5) else "rational_polynomial",
                "d": d or [0.0] * 5,
                "k": k,
                "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "p": [
                    model.fx,
                    0.0,
                    model.cx,
                    0.0,
                    0.0,
                    model.fy,
                    model.cy,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                    0.0,
                ],
                "binning_x": 0,
                "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
            },
        )
        self.write_tf(t, [(WORLD, CAMERA, frame.world_T_camera)])

    def write_keyframe(self, kf, frame: str) -> None:
        self._write(
            "/teach/keyframes",
            M.KEYFRAME,
            kf.stamp,
            {
                "header": self._header(kf.stamp, WORLD),
                "name": kf.name,
                "instance": kf.instance_id,
                "relative_frame": frame,
                "relative": _pose(kf.relative),
                "world_t_tcp": _pose(kf.world_T_tcp),
                "gripper_width": float(kf.gripper_width),
            },
        )

    def write_event(
        self,
        t: float,
        kind: str,
        message: str,
        *,
        topic: str = "/teach/events",
        step: str = "",
        label: str = "",
        values: dict[str, Any] | None = None,
    ) -> None:
        self._write(
            topic,
            M.EVENT,
            t,
            {
                "header": self._header(t, ""),
                "kind": kind,
                "step": step,
                "label": label,
                "message": message,
                "values": [
                    {"key": str(k), "value": json.dumps(v, default=str)}
                    for k, v in (values or {}).items()
                ],
            },
        )

    # ------------------------------------------------------------------ cell hooks
    def sample_cell(self, cell, names: list[str], perception=None) -> None:
        """The streams every tick: joints, TCP, the gripper at its rate, new camera frames."""
        t = cell.clock.now()
        state = cell.arm.state()
        self.write_joints(t, names, state.q, state.dq)
        self.write_tcp(t, cell.arm.tcp_pose())
        if t >= self._next_gripper:
            self._next_gripper = t + self.gripper_period
            status = cell.gripper.status()
            self.write_gripper(t, status.width_m, status.force_n)
        frame = getattr(perception, "last_frame", None)
        if frame is not None and frame is not self._seen_frame:
            self._seen_frame = frame
            if self.camera_hz is None or (self.camera_hz > 0 and t >= self._next_camera):
                self._next_camera = t + (1.0 / self.camera_hz if self.camera_hz else 0.0)
                self.write_camera(frame, cell.camera.model)
                self.write_points(frame, cell.camera.model)

    def write_base(self, cell) -> None:
        """``/tf_static``: where the robot's base is in the world."""
        arm = cell.arm
        world_T_base = arm.tcp_pose() @ geometry.invert(arm.model.fk(arm.state().q))
        self.write_tf(cell.clock.now(), [(WORLD, BASE, world_T_base)], static=True)

    def attach(self, session) -> None:
        """Record a :class:`~pbd.teach.session.TeachSession` from now on."""
        names = list(session.cell.arm.model.joint_names)
        sizes = {
            n: (o.dimensions.x, o.dimensions.y, o.dimensions.z) for n, o in session.objects.items()
        }
        keyframes_seen: dict[str, object] = {}
        seen = {"detections": None}
        self.write_base(session.cell)

        def on_tick(s) -> None:
            t = s.cell.clock.now()
            self.sample_cell(s.cell, names, s.eyes)
            if s.last_pressure is not None and s.last_pressure[0] == t:
                self.write_pressure(t, s.last_pressure[1])
            if s.last_perceived is not seen["detections"]:
                seen["detections"] = s.last_perceived
                self.write_detections(t, s.last_perceived, sizes)
            for name, kf in s.keyframes.items():
                if keyframes_seen.get(name) is not kf:
                    keyframes_seen[name] = kf
                    self.write_keyframe(kf, "object" if "grasp" in name else "target")

        session.tick_listeners.append(on_tick)
        session.listeners.append(lambda ev: self.write_event(ev.time, ev.kind, ev.message))


# ---------------------------------------------------------------------- reading back
@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    log_time_ns: int
    schema: str
    data: Any
    """Decoded: a ROS 2 message object (attribute access)."""


@dataclass
class Recording:
    """What a recording holds; ``complete`` is False for a file cut short (e.g. kill -9)."""

    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False
    error: str = ""

    def topics(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self.messages:
            out[m.topic] = out.get(m.topic, 0) + 1
        return out

    def on(self, topic: str) -> list[RecordedMessage]:
        return [m for m in self.messages if m.topic == topic]

    def duration(self) -> float:
        if not self.messages:
            return 0.0
        times = [m.log_time_ns for m in self.messages]
        return (max(times) - min(times)) * 1e-9


def iter_records(path: Path) -> Iterator[object]:
    """Records in file order; stops (raising nothing) where a torn file ends."""
    with path.open("rb") as f:
        reader = StreamReader(f, record_size_limit=1 << 28)
        yield from reader.records


def read_recording(path: Path) -> Recording:
    """Decode every message of a (possibly cut short) recording.

    A file whose writer was killed ends with a footer without a summary:
    it reads whole, and ``complete`` is False.
    """
    rec = Recording()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    factory = DecoderFactory()
    try:
        for record in iter_records(path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas[channel.schema_id]
                decoder = factory.decoder_for(channel.message_encoding, schema)
                data = decoder(record.data) if decoder else record.data
                rec.messages.append(
                    RecordedMessage(channel.topic, record.log_time, schema.name, data)
                )
            elif isinstance(record, Metadata):
                rec.metadata.update(record.metadata)
            elif isinstance(record, Attachment):
                rec.attachments[record.name] = record.data
            elif isinstance(record, Footer):
                rec.complete = record.summary_start != 0
    except (McapError, EOFError, ValueError, KeyError) as exc:
        rec.error = f"{type(exc).__name__}: {exc}"
    return rec
