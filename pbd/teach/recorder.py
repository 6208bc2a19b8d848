"""Recording a demonstration to MCAP: every stream at its own rate, crash-safe.

Streams (topic: type, encoding, rate):

- ``/joint_states``: ``sensor_msgs/msg/JointState`` (CDR), every tick;
- ``/tcp_pose``: ``geometry_msgs/msg/PoseStamped`` (CDR, frame ``world``), every tick;
- ``/gripper/joint_states``: ``sensor_msgs/msg/JointState`` (CDR; the finger
  opening as position in m, the squeeze as effort in N), ``gripper_hz``;
- ``/tactile/pressure``: ``sensor_msgs/msg/FluidPressure`` (CDR, Pa), every
  reading the session takes (from a close until its pressure window ends);
- ``/detections``: ``tf2_msgs/msg/TFMessage`` (CDR; world -> ``TYPE#TAG``),
  at each perception cycle;
- ``/teach/keyframes`` and ``/teach/events``: JSON (``jsonschema``
  encoding), when they happen.

ROS 2 types wherever ROS 2 has one, so ``ros2 bag`` tooling and Foxglove
(3D panel from ``/tcp_pose`` and ``/detections``, plots of joint states and
pressure) read the file as is; keyframes and operator events have no ROS 2
type and are JSON with a JSON Schema, which Foxglove shows in its raw
message and log panels.

Crash safety: the writer closes its chunk and flushes to the OS every
``flush_every`` seconds of wall time (0.5 s), so after ``kill -9`` the file
holds every chunk but the one being filled. Such a file has no summary
section; :func:`read_recording` reads it sequentially and stops cleanly at
the torn end (``mcap recover`` from the mcap CLI rewrites it with an index).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from pbd import geometry
from pbd.teach import ros2_msgs

log = logging.getLogger(__name__)

KEYFRAME_SCHEMA = {
    "title": "pbd.Keyframe",
    "type": "object",
    "properties": {
        "name": {"type": "string"},
        "instance": {"type": "string", "description": "object (grasp) or target (place)"},
        "frame": {"type": "string", "description": "'object' or 'target'"},
        "relative": {"type": "array", "items": {"type": "number"}, "description": "4x4 row-major"},
        "world_T_tcp": {"type": "array", "items": {"type": "number"}},
        "gripper_width": {"type": "number"},
        "stamp": {"type": "number"},
    },
}
EVENT_SCHEMA = {
    "title": "pbd.OperatorEvent",
    "type": "object",
    "properties": {
        "time": {"type": "number"},
        "kind": {"type": "string"},
        "message": {"type": "string"},
    },
}


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def _quat(m) -> dict:
    x, y, z, w = geometry.matrix_to_quat(m[:3, :3])
    return {"x": x, "y": y, "z": z, "w": w}


def _point(m) -> dict:
    return {"x": float(m[0, 3]), "y": float(m[1, 3]), "z": float(m[2, 3])}


class Recorder:
    """Writes one MCAP file; attach it to a session, or call the ``write_*`` methods.

    ``epoch_ns`` is the wall time the cell's time 0 maps to (log times are
    ``epoch_ns + cell seconds``); ``wall`` paces the flushes.
    """

    def __init__(
        self,
        path: Path,
        *,
        metadata: dict[str, str] | None = None,
        flush_every: float = 0.5,
        gripper_hz: float = 20.0,
        epoch_ns: int | None = None,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = path
        self._file: IO[bytes] = path.open("wb")
        self.writer = Writer(self._file, compression=CompressionType.LZ4)
        self.writer.start(profile="ros2", library="pbd-teach")
        self.flush_every = flush_every
        self.gripper_period = 1.0 / gripper_hz
        self.epoch_ns = time.time_ns() if epoch_ns is None else epoch_ns
        self._wall = wall
        self._last_flush = wall()
        self._next_gripper = 0.0
        self._encoders: dict[int, Callable[[Any], bytes]] = {}
        self._channels: dict[str, tuple[int, int, str]] = {}
        self._schemas: dict[str, int] = {}
        self._seen_detections: object = None
        self.counts: dict[str, int] = {}
        self.closed = False
        if metadata:
            self.writer.add_metadata("pbd", dict(metadata))

    # ------------------------------------------------------------------ plumbing
    def _ros_channel(self, topic: str, msgdef: tuple[str, str]) -> int:
        if topic not in self._channels:
            name, text = msgdef
            if name not in self._schemas:
                sid = self.writer.register_schema(name, "ros2msg", text.encode())
                self._schemas[name] = sid
                self._encoders[sid] = serialize_dynamic(name, text)[name]
            sid = self._schemas[name]
            cid = self.writer.register_channel(topic, "cdr", sid)
            self._channels[topic] = (cid, sid, "cdr")
        return self._channels[topic][0]

    def _json_channel(self, topic: str, schema: dict) -> int:
        if topic not in self._channels:
            sid = self.writer.register_schema(
                schema["title"], "jsonschema", json.dumps(schema).encode()
            )
            cid = self.writer.register_channel(topic, "json", sid)
            self._channels[topic] = (cid, sid, "json")
        return self._channels[topic][0]

    def _write(self, topic: str, t: float, data: bytes, cid: int) -> None:
        t_ns = self.epoch_ns + round(t * 1e9)
        n = self.counts.get(topic, 0)
        self.writer.add_message(cid, log_time=t_ns, publish_time=t_ns, data=data, sequence=n)
        self.counts[topic] = n + 1
        if self._wall() - self._last_flush >= self.flush_every:
            self.flush()

    def _ros(self, topic: str, msgdef: tuple[str, str], t: float, msg: dict) -> None:
        cid = self._ros_channel(topic, msgdef)
        sid = self._channels[topic][1]
        self._write(topic, t, self._encoders[sid](msg), cid)

    def _json(self, topic: str, schema: dict, t: float, msg: dict) -> None:
        cid = self._json_channel(topic, schema)
        self._write(topic, t, json.dumps(msg).encode(), cid)

    def _header(self, t: float, frame: str) -> dict:
        return {"stamp": _stamp(self.epoch_ns + round(t * 1e9)), "frame_id": frame}

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (survives kill -9)."""
        self.writer.flush()
        self._last_flush = self._wall()

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if not self.closed:
            self.closed = True
            self.writer.finish()
            self._file.close()

    # ------------------------------------------------------------------ streams
    def write_joints(self, t: float, names: list[str], q, qdot) -> None:
        self._ros(
            "/joint_states",
            ros2_msgs.JOINT_STATE,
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
        self._ros(
            "/tcp_pose",
            ros2_msgs.POSE_STAMPED,
            t,
            {
                "header": self._header(t, "world"),
                "pose": {"position": _point(world_T_tcp), "orientation": _quat(world_T_tcp)},
            },
        )

    def write_gripper(self, t: float, width: float, force: float) -> None:
        self._ros(
            "/gripper/joint_states",
            ros2_msgs.JOINT_STATE,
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
        self._ros(
            "/tactile/pressure",
            ros2_msgs.FLUID_PRESSURE,
            t,
            {
                "header": self._header(t, "tactile"),
                "fluid_pressure": float(pascal),
                "variance": 0.0,
            },
        )

    def write_detections(self, t: float, observations) -> None:
        transforms = [
            {
                "header": self._header(o.stamp, "world"),
                "child_frame_id": o.instance_id,
                "transform": {"translation": _point(o.pose), "rotation": _quat(o.pose)},
            }
            for o in observations
        ]
        self._ros("/detections", ros2_msgs.TF_MESSAGE, t, {"transforms": transforms})

    def write_keyframe(self, kf, frame: str) -> None:
        self._json(
            "/teach/keyframes",
            KEYFRAME_SCHEMA,
            kf.stamp,
            {
                "name": kf.name,
                "instance": kf.instance_id,
                "frame": frame,
                "relative": [float(v) for v in kf.relative.ravel()],
                "world_T_tcp": [float(v) for v in kf.world_T_tcp.ravel()],
                "gripper_width": kf.gripper_width,
                "stamp": kf.stamp,
            },
        )

    def write_event(self, t: float, kind: str, message: str) -> None:
        self._json("/teach/events", EVENT_SCHEMA, t, {"time": t, "kind": kind, "message": message})

    # ------------------------------------------------------------------ session hook
    def attach(self, session) -> None:
        """Record a :class:`~pbd.teach.session.TeachSession` from now on."""
        names = list(session.cell.arm.model.joint_names)
        keyframes_seen: dict[str, object] = {}

        def on_tick(s) -> None:
            cell = s.cell
            t = cell.clock.now()
            state = cell.arm.state()
            self.write_joints(t, names, state.q, state.dq)
            self.write_tcp(t, cell.arm.tcp_pose())
            if t >= self._next_gripper:
                self._next_gripper = t + self.gripper_period
                status = cell.gripper.status()
                self.write_gripper(t, status.width_m, status.force_n)
            if s.last_pressure is not None and s.last_pressure[0] == t:
                self.write_pressure(t, s.last_pressure[1])
            if s.last_perceived is not self._seen_detections:
                self._seen_detections = s.last_perceived
                self.write_detections(t, s.last_perceived)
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
    """Decoded: a ROS 2 message object (attribute access) or a JSON value."""


@dataclass
class Recording:
    """What a recording holds; ``complete`` is False for a file cut short (e.g. kill -9)."""

    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)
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
    """Decode every message of a (possibly truncated) recording."""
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
                if channel.message_encoding == "json":
                    data = json.loads(record.data)
                else:
                    decoder = factory.decoder_for(channel.message_encoding, schema)
                    data = decoder(record.data) if decoder else record.data
                rec.messages.append(
                    RecordedMessage(channel.topic, record.log_time, schema.name, data)
                )
            elif type(record).__name__ == "Metadata":
                rec.metadata.update(record.metadata)  # type: ignore[attr-defined]
            elif type(record).__name__ == "Footer":
                rec.complete = True
    except (McapError, EOFError, ValueError, KeyError) as exc:
        rec.error = f"{type(exc).__name__}: {exc}"
    return rec
